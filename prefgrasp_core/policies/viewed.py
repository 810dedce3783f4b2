"""A lower-level policy that conditions on a task's view of the local context instead of s itself.

The thesis's policies take the local context s as the input of their context features (Eq. 3.12). Where s holds
coordinates that the motion parameters do not depend on -- a grasp's contacts in the world, with omega expressed
relative to the grasp (``task.omega_frame = "grasp"``) -- features of s measure those coordinates: at random object
poses every context is far from every centre, the features vanish and the policy's mean is one constant for all
objects. :meth:`~prefgrasp_core.interfaces.Task.policy_view` gives a map v: S (n, d_s) -> V (n, d_v) that keeps what
omega does depend on; this wrapper applies it on every call, so the learner, planner and evaluator keep passing s.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import InvalidData
from ..interfaces import LowerPolicy

__all__ = ["ViewedPolicy", "ContextView"]

ContextView = Callable[[np.ndarray], np.ndarray]


class ViewedPolicy(LowerPolicy):
    """``inner`` (a policy over views V (n, d_v)) seen as a policy over local contexts S (n, ``context_dim``)."""

    def __init__(self, inner: LowerPolicy, view: ContextView, context_dim: int):
        self.inner = inner
        self.view = view
        self.context_dim = int(context_dim)
        self.param_dim = inner.param_dim

    def viewed(self, S: np.ndarray) -> np.ndarray:
        V = np.asarray(self.view(S), dtype=float)
        if V.ndim != 2 or V.shape != (S.shape[0], self.inner.context_dim) or not np.all(np.isfinite(V)):
            raise InvalidData(
                f"the task's policy view maps contexts {S.shape} to {V.shape}; the policy expects finite rows of "
                f"{self.inner.context_dim}"
            )
        return V

    @property
    def context_scale(self) -> np.ndarray | None:
        return None  # the inner policy's scale is of the view, not of s

    def _sample(self, S: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.inner.sample(self.viewed(S), rng)

    def _mean_action(self, S: np.ndarray) -> np.ndarray:
        return self.inner.mean_action(self.viewed(S))

    def _update(self, S: np.ndarray, W: np.ndarray, R: np.ndarray) -> dict[str, Any]:
        return self.inner.update(self.viewed(S), W, R)

    def to_dict(self) -> dict[str, Any]:
        return {**self.inner.to_dict(), "viewed": True}
