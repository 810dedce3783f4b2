"""The candidates' matching error as a prior that yields to evidence (``learner.matching_prior = "evidence"``).

Eq. 3.17 subtracts gamma d(s) from every UCB score, at every rollout, however much the reward models have learned
there. The matching error is a prior on which option fits a context; where it is wrong (an object lying on its side,
whose width suits one grasp type that cannot lift it from above) a fixed penalty larger than the reward's range
keeps the wrong option chosen for ever, and the better one is never tried. With this setting the upper-level policy
sees every candidate's d scaled by the share of prior uncertainty that the reward models leave at the context:

    u_k = 1/n_k sum_i  var_k(s_i, omega_k(s_i)) / var0_k(s_i, omega_k(s_i))     in [0, 1], over option k's candidates
    w   = min_k u_k,      d'(s) = w d(s)

var_k, var0_k the posterior and prior variance of option k's context-parameter GP (Eq. 3.2b) at the candidate and
its policy's mean omega_k(s). Where no option has been tried (w = 1), the choice rests on d as in the thesis; once
some option is known at the context (its posterior narrow), the prior's weight falls with it and the learned reward
decides between the options, so an option the prior disfavours is tried wherever the favoured one is known to fail.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import numpy as np

from ..interfaces import LocalContext, LowerPolicy
from ..interfaces.components import Predictor

__all__ = ["evidence_weight", "tempered_candidates"]

PriorVariance = Callable[[int, np.ndarray, np.ndarray], np.ndarray]


def evidence_weight(
    candidates: Mapping[int, Sequence[LocalContext]],
    policies: Mapping[int, LowerPolicy],
    predict: Predictor,
    prior_variance: PriorVariance,
) -> float:
    """w in [0, 1] (module docstring): the least share of prior variance left over the options' candidates."""
    shares = []
    for k, cands in candidates.items():
        S = np.stack([np.asarray(c.s, float) for c in cands])
        W = policies[k].mean_action(S)
        _, var = predict(k, S, W)
        var0 = prior_variance(k, S, W)
        share = np.where(var0 > 0, np.asarray(var, float) / np.where(var0 > 0, var0, 1.0), 1.0)
        shares.append(float(np.mean(np.clip(share, 0.0, 1.0))))
    return min(shares) if shares else 1.0


def tempered_candidates(
    candidates: Mapping[int, Sequence[LocalContext]], weight: float
) -> dict[int, list[LocalContext]]:
    """The candidates with their matching error scaled by ``weight`` (the originals are not changed)."""
    return {k: [replace(c, matching_error=weight * c.matching_error) for c in cs] for k, cs in candidates.items()}
