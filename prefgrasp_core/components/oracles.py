"""Built-in preference oracle: the synthetic oracle of thesis §4.

u > v iff R(u) + eps_u > R(v) + eps_v, eps ~ N(0, noise^2). The noise of query ``q`` is drawn from its own stream
``SeedSequence([seed, q])``, so an answer depends only on the run's seed and the query's number, never on how many
answers came before: a resumed run that takes earlier answers from its event log asks the same later questions and
gets the same answers as an uninterrupted run. With ``tie_band`` > 0 the oracle answers "equal" when the noisy
utilities differ by less than the band, ``|(R1 + eps1) - (R2 + eps2)| < tie_band`` (the ordinal-probit tie model of
the outcome model with ``delta = tie_band``); with the default 0 it never answers "equal". It never skips. The band
draws nothing, so the per-query noise streams are the same with or without it.

A best-of-k question (k > 2 items) is answered with the index of the largest noisy utility R(item_i) + eps_i, one
draw per item from the same per-query stream (for k = 2 the two draws of a pairwise question); it has no "equal".
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from ..config import StrictModel
from ..interfaces import PreferenceOracle, Query

__all__ = ["SyntheticOracleConfig", "SyntheticOracle"]


class SyntheticOracleConfig(StrictModel):
    noise: float = Field(1.0, ge=0, description="std of the Gaussian noise on each side of a comparison")
    tie_band: float = Field(
        0.0,
        ge=0,
        description="answer 'equal' when the noisy rewards differ by less than this (reward units); 0: never",
    )


class SyntheticOracle(PreferenceOracle):
    durable_answers = False  # recomputed exactly from (seed, query number); flushed, not fsynced

    def __init__(self, task, config: SyntheticOracleConfig | None = None, seed: int = 0, run_dir=None):
        self.task = task
        self.config = config or SyntheticOracleConfig()
        self.seed = int(seed)

    def noise_for(self, query_id: int, k: int = 2) -> np.ndarray:
        """The noise (k,) of question ``query_id``, one draw per item."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, int(query_id)]))
        return self.config.noise * rng.standard_normal(k)

    def _ask(self, query: Query):
        eps = self.noise_for(query.id, query.k)
        if query.k == 2:
            r1 = self.task.true_reward(query.first) + eps[0]
            r2 = self.task.true_reward(query.second) + eps[1]
            if abs(r1 - r2) < self.config.tie_band:
                return "equal"
            return "first" if r1 > r2 else "second"
        noisy = [self.task.true_reward(item) + eps[i] for i, item in enumerate(query.items)]
        return int(np.argmax(noisy))
