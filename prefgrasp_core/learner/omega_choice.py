"""Motion parameters chosen by the reward model among policy draws (``learner.omega_choice = "ucb"``).

Algorithm 1 executes one draw omega ~ pi^k(omega | s). With this setting a learning rollout draws M of them from the
policy widened about its mean,

    omega_j = mu(s) + c (omega~_j - mu(s)),    omega~_j ~ pi^k(. | s),    j = 1..M,

keeps the feasible ones (§3.3.2) and executes the one with the highest upper confidence bound of the option's
context-parameter GP (Eq. 3.2), mu_R(s, omega_j) + sqrt(beta) sigma_R(s, omega_j). The policy still learns from the
executed rollouts by REPS (Eq. 2.21-2.23); what changes is where it explores: towards motions that the reward model,
from every context it has seen (with ``learner.reward_view``, every object pose), rates well or knows little about.
Where the draws' scores tie (no data), the choice is the first feasible draw.
"""

from __future__ import annotations

import numpy as np

from ..interfaces import LowerPolicy
from ..interfaces.components import Predictor

__all__ = ["ucb_omega"]


def ucb_omega(
    policy: LowerPolicy,
    predict: Predictor,
    option: int,
    s: np.ndarray,
    feasible,
    rng: np.random.Generator,
    samples: int,
    widen: float,
    beta: float,
) -> np.ndarray | None:
    """The chosen omega (d_omega,) at local context ``s`` (d_s,); None if no draw is feasible (``feasible(omega)``)."""
    S = np.repeat(np.asarray(s, float)[None], samples, axis=0)
    mean = policy.mean_action(S[:1])
    W = mean + widen * (policy.sample(S, rng) - mean)
    ok = [j for j in range(samples) if feasible(W[j])]
    if not ok:
        return None
    mu, var = predict(option, S[ok], W[ok])
    score = np.asarray(mu, float) + np.sqrt(beta) * np.sqrt(np.maximum(np.asarray(var, float), 0.0))
    return W[ok][int(np.argmax(score))]
