"""A context-parameter model (Eq. 3.1–3.2) that regresses on a task's view of the local context instead of s itself.

The thesis's per-option GPs take x = (s, omega). Where s holds coordinates that the reward does not depend on -- a
grasp's contacts in the world, with omega relative to the grasp (``task.omega_frame = "grasp"``) -- what is learnt at
one object pose says nothing at another: every new pose is far from all data in s, the predictive variance is the
prior's again, and an option known to fail on an object at ten poses is as promising at the eleventh as at the first.
With ``learner.reward_view = true`` the models regress on x = (v(s), omega), v the task's
:meth:`~prefgrasp_core.interfaces.Task.policy_view` (the map the lower-level policies condition on); this wrapper
applies it on every call, so the estimation strategies, planner and evaluator keep passing (s, omega).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InvalidData
from ..interfaces import RegressionRewardModel
from ..policies.viewed import ContextView
from ..validation import as_matrix

__all__ = ["ViewedRegression"]


class ViewedRegression(RegressionRewardModel):
    """``inner`` (a model over X_v = (v(s), omega) (n, d_v + d_omega)) seen as a model over X = (s, omega)
    (n, ``context_dim`` + d_omega)."""

    def __init__(self, inner: RegressionRewardModel, view: ContextView, context_dim: int, view_dim: int):
        self.inner = inner
        self.view = view
        self.context_dim = int(context_dim)
        self.view_dim = int(view_dim)
        self.input_dim = self.context_dim + inner.input_dim - self.view_dim

    # the learner's settings reach the model that fits
    @property
    def incremental(self) -> bool:
        return self.inner.incremental

    @incremental.setter
    def incremental(self, value: bool) -> None:
        self.inner.incremental = value

    @property
    def evidence_subset(self) -> int | None:
        return self.inner.evidence_subset

    @evidence_subset.setter
    def evidence_subset(self, value: int | None) -> None:
        self.inner.evidence_subset = value

    def viewed(self, X: np.ndarray) -> np.ndarray:
        """(n, context_dim + d_omega) -> (n, view_dim + d_omega)."""
        S = X[:, : self.context_dim]
        V = np.asarray(self.view(S), dtype=float)
        if V.shape != (S.shape[0], self.view_dim) or not np.all(np.isfinite(V)):
            raise InvalidData(
                f"the task's context view maps contexts {S.shape} to {V.shape}; the reward model expects finite rows "
                f"of {self.view_dim}"
            )
        return np.hstack([V, X[:, self.context_dim :]])

    def _fit(self, X: np.ndarray, y: np.ndarray, rng: np.random.Generator | None, optimize: bool) -> None:
        self.inner.fit(self.viewed(X), y, rng=rng, optimize=optimize)

    def _predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.inner.predict(self.viewed(X))

    def predict_mean(self, X: Any) -> np.ndarray:
        return self.inner.predict_mean(self.viewed(as_matrix(X, "X", self.input_dim)))

    def _prior_variance(self, X: np.ndarray) -> np.ndarray:
        return self.inner.prior_variance(self.viewed(X))

    def to_dict(self) -> dict[str, Any]:
        return {**self.inner.to_dict(), "viewed": True}
