"""Built-in upper-level policy: expected contextual GP-UCB (Eq. 3.9–3.11) with the matching-error term (Eq. 3.17).

score(s, k) = 1/M sum_j [mu_R(s, omega_j) + sqrt(beta_k) sigma_R(s, omega_j)] - gamma * d(s),  omega_j ~ pi^k(.|s)

Exploration schedules ``beta``:

* ``"thesis"`` (default): beta_k = 2 log N / N_k (thesis §3.2.1; N all rollouts so far, N_k those of option k; an
  option never tried scores +inf).
* ``"local"``: the same UCB1-style bonus computed in the neighbourhood of the context (an extension), so that an
  option is not starved in one region of the context space while it is well explored overall:

      N_k(s) = c + sum_{i in H_k} exp(-1/2 ||(s - s_i) / (h sigma)||^2),   N(s) = sum_k N_k(s),
      beta_k(s) = 2 log max(N(s), 1) / N_k(s),

  H_k the learning rollouts of option k chosen by this policy, sigma (ds,) the standard deviation of their
  contexts, h = ``local_bandwidth``, c = ``prior_count`` pseudo-rollouts per option. For h -> inf the counts are
  global again (the thesis's schedule over the learning rollouts, with c in place of the initial rollouts).
  Why: the thesis's beta_k shrinks with option k's *total* count, so once k is well explored in one region its bonus
  is small everywhere; where another option got there first, k's policy never improves (no samples of k there), its
  predicted reward stays low, and k is never chosen there again (observed on the ball-throwing task: the left arm
  starved on the goals behind a hill that it throws to best).
* a number: a fixed beta >= 0.

Without exploration (evaluation) beta = 0, which is Eq. 3.8. Deviation from Eq. 3.17: the thesis writes
``+ gamma d_ICP`` with gamma > 0, which would *reward* a large matching error; we subtract it, so gamma >= 0 prefers
well-matched candidates as the text intends.

State: with ``beta = "local"`` the policy records the (option, context) of each exploratory selection, which
Algorithm 1 always executes; a run that is resumed replays the learner from the start and so rebuilds it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np
from pydantic import Field

from ..config import StrictModel
from ..errors import InvalidData
from ..interfaces import Selection, UpperPolicy

__all__ = ["GPUCBConfig", "GPUCB", "ucb_beta", "local_counts", "local_ucb_beta"]


class GPUCBConfig(StrictModel):
    samples: int = Field(20, ge=1, description="M samples of omega per candidate (Eq. 3.11)")
    beta: Literal["thesis", "local"] | float = Field(
        "thesis",
        description="'thesis': 2 log N / N_k; 'local': 2 log N(s) / N_k(s) with counts around s; or a fixed beta >= 0",
    )
    local_bandwidth: float = Field(
        0.25, gt=0, description="h of beta = 'local', in standard deviations of the contexts of the learning rollouts"
    )
    prior_count: float = Field(1.0, gt=0, description="c of beta = 'local': pseudo-rollouts of every option")
    gamma: float = Field(0.0, ge=0, description="weight of the matching error d (Eq. 3.17)")


def ucb_beta(n_total: int, n_option: int) -> float:
    """beta = 2 log N / N_k; +inf for an option without rollouts."""
    if n_option <= 0:
        return float("inf")
    return 2.0 * np.log(max(n_total, 1)) / n_option


def local_counts(
    S: np.ndarray, history_s: np.ndarray, history_k: np.ndarray, options, bandwidth: float, prior_count: float
) -> dict[int, np.ndarray]:
    """Kernel-weighted rollout counts N_k(s) (n,) per option at contexts S (n, ds) (module docstring).

    ``history_s`` (h, ds) and ``history_k`` (h,) are the contexts and options of past rollouts; the kernel's length
    scale per dimension is ``bandwidth`` times their standard deviation (1 where they do not vary).
    """
    S = np.atleast_2d(np.asarray(S, dtype=float))
    counts = {int(k): np.full(S.shape[0], float(prior_count)) for k in options}
    if len(history_k) == 0:
        return counts
    H = np.asarray(history_s, dtype=float).reshape(len(history_k), -1)
    if H.shape[1] != S.shape[1]:
        raise InvalidData(f"contexts have {S.shape[1]} dimensions but the rollout history has {H.shape[1]}")
    spread = H.std(axis=0)
    scale = bandwidth * np.where(spread > 1e-12 * np.maximum(1.0, np.abs(H.mean(axis=0))), spread, 1.0)
    d2 = np.sum(((S[:, None, :] - H[None, :, :]) / scale) ** 2, axis=2)
    weights = np.exp(-0.5 * d2)
    ks = np.asarray(history_k)
    for k in counts:
        counts[k] += weights[:, ks == k].sum(axis=1)
    return counts


def local_ucb_beta(counts: Mapping[int, np.ndarray], option: int) -> np.ndarray:
    """beta_k(s) = 2 log max(N(s), 1) / N_k(s) from the local counts of :func:`local_counts`."""
    total = np.sum([c for c in counts.values()], axis=0)
    return 2.0 * np.log(np.maximum(total, 1.0)) / counts[option]


class GPUCB(UpperPolicy):
    def __init__(self, config: GPUCBConfig | None = None):
        self.config = config or GPUCBConfig()
        if isinstance(self.config.beta, float) and self.config.beta < 0:
            raise ValueError("beta must be >= 0")
        self._history_s: list[np.ndarray] = []  # contexts of the exploratory selections (beta = "local")
        self._history_k: list[int] = []

    def _betas(self, k: int, S: np.ndarray, counts, explore: bool) -> np.ndarray:
        """beta (n,) of option k at its candidate contexts S (n, ds)."""
        beta = self.config.beta
        if not explore:
            return np.zeros(len(S))
        if beta in ("thesis", "local") and counts.get(k, 0) <= 0:
            return np.full(len(S), np.inf)  # never tried: +inf, as in the thesis's schedule
        if beta == "thesis":
            return np.full(len(S), ucb_beta(int(sum(counts.values())), counts[k]))
        if beta == "local":
            options = set(counts) | {k}
            local = local_counts(
                S,
                np.array(self._history_s),
                np.array(self._history_k, dtype=int),
                options,
                self.config.local_bandwidth,
                self.config.prior_count,
            )
            return local_ucb_beta(local, k)
        return np.full(len(S), float(beta))

    def _select(self, candidates, predict, sample, counts, rng, explore) -> Selection:
        scores: dict[int, np.ndarray] = {}
        best: tuple[float, int | None, int | None] = (-np.inf, None, None)
        M = self.config.samples
        for k in sorted(candidates):
            cands = candidates[k]
            S = np.stack([c.s for c in cands])
            d = np.array([c.matching_error for c in cands])
            beta = self._betas(k, S, counts, explore)
            score = np.full(len(cands), np.inf)
            finite = np.isfinite(beta)
            if np.any(finite):
                S_fin = S[finite]
                S_rep = np.repeat(S_fin, M, axis=0)
                W = sample(k, S_rep, M, rng)
                mu, var = predict(k, S_rep, W)
                ucb = mu + np.sqrt(np.repeat(beta[finite], M)) * np.sqrt(np.maximum(var, 0.0))
                score[finite] = ucb.reshape(len(S_fin), M).mean(axis=1)
            score = score - self.config.gamma * d
            scores[k] = score
            i = int(np.argmax(score))
            if score[i] > best[0] or best[1] is None:
                best = (score[i], k, i)
        _, best_k, best_i = best
        assert best_k is not None and best_i is not None  # select() passes at least one candidate per option
        if explore and self.config.beta == "local":
            self._history_s.append(np.asarray(candidates[best_k][best_i].s, dtype=float))
            self._history_k.append(int(best_k))
        return Selection(option=best_k, candidate=best_i, scores=scores)
