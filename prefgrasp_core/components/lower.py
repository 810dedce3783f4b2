"""Built-in lower-level policy: contextual REPS with RBF context features and CECER (Eq. 2.21–2.23, 3.12–3.16)."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from ..config import StrictModel
from ..interfaces import LowerPolicy
from ..policies.creps import ContextualREPS
from ..policies.features import RBFContextFeatures

__all__ = ["CREPSConfig", "CREPSPolicy"]


class CREPSConfig(StrictModel):
    """Settings of the contextual-REPS lower policy. Their defaults live here only: the numerics
    (:class:`~prefgrasp_core.policies.creps.ContextualREPS`, :class:`~prefgrasp_core.policies.features.RBFContextFeatures`)
    have none for them, and :class:`CREPSPolicy` passes every one explicitly."""  # noqa: E501  (the schema's description)

    epsilon: float = Field(1.0, gt=0, description="KL bound of the REPS update (Eq. 2.18)")
    cecer_alpha: float | None = Field(0.02, ge=0, description="CECER entropy reduction per effective sample; None: off")
    n_centres: int = Field(4, ge=1, description="M random context centres of the RBF features (Eq. 3.12)")
    bandwidth: float = Field(1.0, gt=0, description="RBF bandwidth in units of the context's standard deviation")
    variance: float = Field(1.0, gt=0)
    ridge: float = Field(1e-6, ge=0)
    free_bias: bool = Field(
        False,
        description="leave the bias weight out of the ridge, so that far from the RBF "
        "centres the mean tends to the fitted intercept, not towards 0",
    )
    mean_prior: float = Field(
        0.0,
        ge=0,
        description="pseudo-samples of a prior on the new policy mean centred on "
        "the current one (0: Eq. 3.14 as printed)",
    )
    init_cov_scale: float = Field(1.0, gt=0, description="multiplies the task's initial policy covariance")


class CREPSPolicy(LowerPolicy):
    """pi^k(omega | s) = N(phi(s)^T w, Sigma), updated by contextual REPS."""

    def __init__(
        self,
        mean: np.ndarray,
        cov: np.ndarray,
        init_contexts: np.ndarray,
        config: CREPSConfig,
        rng: np.random.Generator,
    ):
        self.config = config
        self.context_dim = init_contexts.shape[1]
        self.param_dim = mean.shape[0]
        features = RBFContextFeatures.from_contexts(
            init_contexts,
            n_centres=config.n_centres,
            bandwidth=config.bandwidth,
            rng=rng,
            variance=config.variance,
            bias=True,
        )
        self.reps = ContextualREPS(
            mean,
            cov * config.init_cov_scale,
            features,
            epsilon=config.epsilon,
            cecer_alpha=config.cecer_alpha,
            ridge=config.ridge,
            mean_prior=config.mean_prior,
            free_bias=config.free_bias,
        )

    def _sample(self, S, rng):
        return self.reps.sample(S, rng)

    def _mean_action(self, S):
        return self.reps.mean_action(S)

    def _update(self, S, W, R) -> dict[str, Any]:
        info = self.reps.update(S, W, R)
        return {
            k: (float(v) if isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool) else v)
            for k, v in vars(info).items()
        }

    @property
    def context_scale(self) -> np.ndarray:
        """(d_s,) the RBF features' per-dimension context scale (fixed from the initial contexts)."""
        return np.asarray(self.reps.features.scale, float)

    def entropy(self) -> float:
        return float(self.reps.entropy())

    def to_dict(self) -> dict[str, Any]:
        return {"type": "creps", "config": self.config.model_dump(), "policy": self.reps.to_dict()}
