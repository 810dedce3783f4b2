"""Small stand-ins that conformance checks hand to task-agnostic components (candidate generators, oracles)."""

from __future__ import annotations

import numpy as np

from ..interfaces import GlobalContext, LocalContext, Query, Rollout

__all__ = ["ToyTask", "toy_query", "toy_rollout"]


class ToyTask:
    """Just enough of a task: two options, a 1-d context, candidates around it, reward = first outcome feature."""

    name = "toy"
    n_options = 2
    option_names = ("left", "right")
    context_dim = 1
    param_dim = 1
    outcome_dim = 1
    outcome_names = ("value",)

    def sample_global_context(self, rng: np.random.Generator) -> GlobalContext:
        return GlobalContext(key="c", features=np.array([float(rng.uniform(0, 1))]))

    def candidates(self, context: GlobalContext, option: int, n: int, rng: np.random.Generator) -> list[LocalContext]:
        return [LocalContext(s=context.features + 0.1 * rng.standard_normal(1)) for _ in range(n)]

    def true_reward(self, rollout: Rollout) -> float:
        return float(rollout.outcome[0])


def toy_rollout(index: int, value: float) -> Rollout:
    ctx = GlobalContext(key="c", features=np.zeros(1))
    return Rollout(index=index, option=0, context=ctx, local=LocalContext(s=np.zeros(1)), omega=np.zeros(1),
                   outcome=np.array([value]))


def toy_query(query_id: int) -> Query:
    """Question ``query_id``: a rollout of reward 0.2 * id against one of reward 0.5."""
    return Query(id=query_id, first=toy_rollout(0, 0.2 * query_id), second=toy_rollout(1, 0.5))
