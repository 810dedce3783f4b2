"""Built-in query schemes: which stored outcome the newest one is compared with.

* ``consecutive`` — the thesis: the previous (valid) rollout.
* ``best`` — the stored outcome with the highest predicted reward (the thesis's §4.3 suggestion).
* ``most-informative`` — the stored outcome whose comparison with the new one has the largest expected information
  gain (§4.3: "pair the new outcome with the most informative stored one"; comparing with a stored rollout means
  replaying it to the person).

Each reads only the learner's :class:`~prefgrasp_core.interfaces.QueryView`.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from ..config import StrictModel
from ..interfaces import QueryScheme

__all__ = ["ConsecutiveScheme", "BestScheme", "MostInformativeConfig", "MostInformativeScheme"]


class ConsecutiveScheme(QueryScheme):
    def __init__(self, config=None):
        self.config = config

    def partner(self, new, candidates, view, rng):
        return candidates[-1] if len(candidates) else None


class BestScheme(QueryScheme):
    def __init__(self, config=None):
        self.config = config

    def partner(self, new, candidates, view, rng):
        if not len(candidates):
            return None
        mean = view.outcome_reward(list(candidates))
        return candidates[int(np.argmax(mean))]


class MostInformativeConfig(StrictModel):
    pool: int = Field(30, ge=1, description="stored outcomes considered: the most recent `pool` ones")


class MostInformativeScheme(QueryScheme):
    def __init__(self, config: MostInformativeConfig | None = None):
        self.config = config or MostInformativeConfig()

    def partner(self, new, candidates, view, rng):
        if not len(candidates):
            return None
        pool = list(candidates)[-self.config.pool :]
        gains = [view.information_gain(new, j) for j in pool]
        return pool[int(np.argmax(gains))]
