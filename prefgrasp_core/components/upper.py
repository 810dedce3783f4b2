"""Built-in upper-level policy: expected contextual GP-UCB (Eq. 3.9–3.11) with the matching-error term (Eq. 3.17).

score(s, k) = 1/M sum_j [mu_R(s, omega_j) + sqrt(beta_k) sigma_R(s, omega_j)] - gamma * d(s),  omega_j ~ pi^k(.|s)

beta_k = 2 log N / N_k (thesis §3.2.1; N all rollouts so far, N_k those of option k; an option never tried scores
+inf). Deviation from Eq. 3.17: the thesis writes ``+ gamma d_ICP`` with gamma > 0, which would *reward* a large
matching error; we subtract it, so gamma >= 0 prefers well-matched candidates as the text intends.
Without exploration (evaluation) beta = 0, which is Eq. 3.8.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ..config import StrictModel
from ..interfaces import Selection, UpperPolicy

__all__ = ["GPUCBConfig", "GPUCB", "ucb_beta"]


class GPUCBConfig(StrictModel):
    samples: int = Field(20, ge=1, description="M samples of omega per candidate (Eq. 3.11)")
    beta: Literal["thesis"] | float = Field("thesis", description="'thesis': 2 log N / N_k; or a fixed beta >= 0")
    gamma: float = Field(0.0, ge=0, description="weight of the matching error d (Eq. 3.17)")


def ucb_beta(n_total: int, n_option: int) -> float:
    """beta = 2 log N / N_k; +inf for an option without rollouts."""
    if n_option <= 0:
        return float("inf")
    return 2.0 * np.log(max(n_total, 1)) / n_option


class GPUCB(UpperPolicy):
    def __init__(self, config: GPUCBConfig | None = None):
        self.config = config or GPUCBConfig()
        if isinstance(self.config.beta, float) and self.config.beta < 0:
            raise ValueError("beta must be >= 0")

    def _select(self, candidates, predict, sample, counts, rng, explore) -> Selection:
        n_total = int(sum(counts.values()))
        scores: dict[int, np.ndarray] = {}
        best = (-np.inf, None, None)
        for k in sorted(candidates):
            cands = candidates[k]
            S = np.stack([c.s for c in cands])
            d = np.array([c.matching_error for c in cands])
            M = self.config.samples
            if explore:
                beta = ucb_beta(n_total, counts.get(k, 0)) if self.config.beta == "thesis" else float(self.config.beta)
            else:
                beta = 0.0
            if np.isinf(beta):
                score = np.full(len(cands), np.inf)
            else:
                S_rep = np.repeat(S, M, axis=0)
                W = sample(k, S_rep, M, rng)
                mu, var = predict(k, S_rep, W)
                ucb = mu + np.sqrt(beta) * np.sqrt(np.maximum(var, 0.0))
                score = ucb.reshape(len(cands), M).mean(axis=1)
            score = score - self.config.gamma * d
            scores[k] = score
            i = int(np.argmax(score))
            if score[i] > best[0] or best[1] is None:
                best = (score[i], k, i)
        return Selection(option=best[1], candidate=best[2], scores=scores)
