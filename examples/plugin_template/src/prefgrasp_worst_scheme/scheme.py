"""Query scheme ``worst``: compare the newest outcome with the stored one the outcome model currently rates lowest.

Select it in an experiment config with ``query = {type = "worst", pool = 30}``.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from prefgrasp_core import QueryScheme
from prefgrasp_core.config import StrictModel
from prefgrasp_core.interfaces import QueryView

__all__ = ["WorstConfig", "WorstScheme"]


class WorstConfig(StrictModel):
    """Validated when the experiment config is loaded: unknown keys and out-of-range values are refused."""

    pool: int = Field(30, ge=1, description="stored outcomes considered: the most recent `pool` ones")


class WorstScheme(QueryScheme):
    """Factory convention of query schemes: ``factory(config)``; ``config`` is a WorstConfig or None."""

    def __init__(self, config: WorstConfig | None = None):
        self.config = config or WorstConfig()

    def partner(self, new, candidates, view: QueryView, rng: np.random.Generator):
        """``view`` is a read-only look at the stored items (their options, predicted rewards, information gain)."""
        if not len(candidates):
            return None
        pool = list(candidates)[-self.config.pool :]
        return pool[int(np.argmin(view.outcome_reward(pool)))]
