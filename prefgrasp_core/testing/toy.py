"""A toy task with analytic dynamics, for testing the learner without any plugin installed.

Global context: a goal s ~ U(0, 1); the local context is the goal itself (d_s = 1). Options: throw from the left
base (b_0 = 0) or the right base (b_1 = 1). Motion omega in R^2 lands the ball at ``x = b_k + a . omega`` with
a = (1, 0.5). Outcome o = [miss x - s, effort |omega|^2]; true reward R = -miss^2 - c effort (c = ``effort_cost``).

The optimum is known in closed form: with Delta = s - b_k, the best motion is omega* = a Delta / (|a|^2 + c) and the
best reward of option k is ``-c Delta^2 / (|a|^2 + c)``, so the option whose base is nearer the goal is correct.

Switches for tests: ``infeasible_option`` makes one option's motions infeasible (all of them, or those with
omega_0 <= ``feasible_above``); ``invalid_every``/``invalid_offset`` make the outcome of rollouts with
``index % invalid_every == invalid_offset`` non-finite (an invalid rollout, as from a diverged simulation);
``goals`` makes the global contexts a finite set of goals (presented at random, evaluated in turn, reported per goal)
and ``without_candidates`` lists the (goal, option) pairs for which the task proposes no candidate.

The module is also a plugin: ``isolated_registry([toy])``, ``prefgrasp_use_registry(toy)`` or
``run_experiment(config, plugins=[toy])`` register the task as ``toy``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydantic import Field

from ..config import StrictModel
from ..hookspecs import hookimpl
from ..interfaces import GlobalContext, LocalContext, Query, Rollout, Task

__all__ = ["ToyConfig", "ToyTask", "BASES", "GAIN", "toy_query", "toy_rollout"]

BASES = (0.0, 1.0)
GAIN = np.array([1.0, 0.5])
CONTEXT_RANGE = (0.0, 1.0)


class ToyConfig(StrictModel):
    effort_cost: float = Field(0.5, gt=0, description="c: weight of the effort |omega|^2 in the true reward")
    init_std: float = Field(0.5, gt=0, description="std of the initial policies (mean 0)")
    success_miss: float = Field(0.1, gt=0, description="a rollout succeeds if it misses the goal by less")
    infeasible_option: int | None = Field(None, ge=0, description="the option whose motions may be infeasible")
    feasible_above: float | None = Field(
        None, description="that option's motions are feasible only with omega_0 above this; None: never"
    )
    invalid_every: int | None = Field(
        None, ge=1, description="rollouts with index % invalid_every == invalid_offset come back invalid"
    )
    invalid_offset: int = Field(0, ge=0)
    goals: list[float] | None = Field(None, min_length=1, description="a finite set of goals instead of U(0, 1)")
    without_candidates: list[tuple[float, int]] = Field(
        default_factory=list, description="(goal, option) pairs without candidates (goals of `goals`)"
    )


class ToyTask(Task):
    name = "toy"
    option_names = ("left", "right")
    context_dim = 1
    param_dim = 2
    outcome_dim = 2
    outcome_names = ("miss", "effort")

    def __init__(self, config: ToyConfig | None = None, registry=None):
        self.config = config or ToyConfig()

    @staticmethod
    def _context(s: float) -> GlobalContext:
        return GlobalContext(key=f"s={s:.6f}", features=np.array([s], dtype=float))

    def sample_global_context(self, rng):
        goals = self.config.goals
        if goals is not None:
            return self._context(goals[int(rng.integers(len(goals)))])
        return self._context(float(rng.uniform(*CONTEXT_RANGE)))

    def global_contexts(self):
        return None if self.config.goals is None else [self._context(s) for s in self.config.goals]

    def evaluation_contexts(self, n, rng):
        """n evenly spaced goals (cell midpoints of [0, 1]), or ``goals`` in turn; ``rng`` is not used."""
        goals = self.config.goals
        if goals is not None:
            return [self._context(goals[i % len(goals)]) for i in range(n)]
        lo, hi = CONTEXT_RANGE
        return [self._context(float(s)) for s in lo + (hi - lo) * (np.arange(n) + 0.5) / n]

    def _has_candidates(self, s: float, option: int) -> bool:
        return (s, option) not in {(float(g), int(k)) for g, k in self.config.without_candidates}

    def candidates(self, context, option, n, rng):
        if not self._has_candidates(float(context.features[0]), option):
            return []
        return [LocalContext(s=context.features.copy())]

    def initial_policy(self, option):
        return np.zeros(self.param_dim), np.eye(self.param_dim) * self.config.init_std**2

    def initial_contexts(self, option, n, rng, options: Sequence[int]):
        """Goals over the whole range for every option (of ``goals``: those with candidates for ``option``)."""
        if self.config.goals is not None:
            pool = [s for s in self.config.goals if self._has_candidates(s, option)]
            return [self._context(pool[int(rng.integers(len(pool)))]) for _ in range(n)]
        return [self._context(float(s)) for s in rng.uniform(*CONTEXT_RANGE, size=n)]

    def demonstrations(self, option):
        """Three half-way-to-optimal motions at goals in the option's half of the range."""
        out = []
        for s in (0.2, 0.3, 0.4) if option == 0 else (0.6, 0.7, 0.8):
            ctx = self._context(s)
            out.append((ctx, LocalContext(s=ctx.features.copy()), 0.5 * self.best_motion(option, s)))
        return out

    def best_motion(self, option: int, s: float) -> np.ndarray:
        """omega* = a Delta / (|a|^2 + c), Delta = s - b_k."""
        return GAIN * (s - BASES[option]) / (GAIN @ GAIN + self.config.effort_cost)

    def is_feasible(self, context, local, option, omega) -> bool:
        c = self.config
        if option != c.infeasible_option:
            return True
        return c.feasible_above is not None and bool(omega[0] > c.feasible_above)

    def _execute(self, index, context, local, option, omega, *, phase, record, seed):
        miss = BASES[option] + float(GAIN @ omega) - float(local.s[0])
        outcome = np.array([miss, float(omega @ omega)])
        c = self.config
        if c.invalid_every is not None and index >= 0 and index % c.invalid_every == c.invalid_offset:
            outcome[0] = np.nan
        return Rollout(
            index=index,
            option=option,
            context=context,
            local=local,
            omega=omega,
            outcome=outcome,
            phase=phase,
            success=bool(abs(miss) < c.success_miss),
        )

    def true_reward(self, rollout) -> float:
        miss, effort = rollout.outcome
        return float(-(miss**2) - self.config.effort_cost * effort)

    def best_rewards(self, context):
        delta = float(context.features[0]) - np.asarray(BASES)
        c = self.config.effort_cost
        return -c * delta**2 / (GAIN @ GAIN + c)


def toy_rollout(index: int, miss: float) -> Rollout:
    """A rollout of the toy task that missed the goal by ``miss`` with no effort (true reward ``-miss^2``)."""
    ctx = ToyTask._context(0.5)
    return Rollout(
        index=index,
        option=0,
        context=ctx,
        local=LocalContext(s=ctx.features.copy()),
        omega=np.zeros(ToyTask.param_dim),
        outcome=np.array([miss, 0.0]),
    )


def toy_query(query_id: int) -> Query:
    """Question ``query_id`` for oracle checks: a miss of 0.2 * id against a miss of 0.5."""
    return Query(id=query_id, first=toy_rollout(0, 0.2 * query_id), second=toy_rollout(1, 0.5))


@hookimpl
def prefgrasp_register_tasks(register):
    register("toy", ToyTask, config=ToyConfig, summary="analytic two-option toy task of the test kit")
