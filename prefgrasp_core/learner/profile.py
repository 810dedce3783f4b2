"""Where the time of a learning step goes: every part of :meth:`HierarchicalLearner.step`, timed for benchmarks.

:func:`profile_steps` wraps the methods of one learner instance (and of its components) with timers; a learner that
is not profiled runs no timing code beyond the few clock reads of its own ``timing`` record. A call made inside
another timed call counts towards the outer one only (the gate's information gain is the gate's, a refit inside a
model update is the update's), and whatever no part claims is ``other``: the parts of a step add up to its wall time.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

__all__ = ["PARTS", "LEARNER_PARTS", "StepProfile", "profile_steps"]

#: every part of a step, in the order of Algorithm 1
PARTS = (
    "plan",  # the global context drawn, the upper-level choice (s*, k*), omega sampled until feasible
    "rollout",  # the task's execution of the rollout and its true reward (the simulator, not the learner)
    "store",  # the rollout stored as an item: its features, the candidate generator's observation
    "query",  # the query scheme choosing what to compare the new rollout with
    "gate",  # the decision to ask (Eq. 3.7's expected information gain and the limits)
    "oracle",  # waiting for the answer (a person, or the synthetic oracle)
    "refit",  # the preference model's MAP refit after an answer
    "update",  # policy updates (every n rollouts of an option) and reward-model refits (every m rollouts)
    "log",  # event-log writes not made inside another part
    "evaluate",  # the scheduled learning-free evaluation (a measurement, not learning)
    "other",  # the rest of the step's wall time
)
#: the parts that are the learner's own cost: not the simulator, not the oracle, not the evaluation
LEARNER_PARTS = ("plan", "store", "query", "gate", "refit", "update", "log", "other")


class StepProfile:
    """Seconds per part of each profiled step: ``steps[i]`` is ``{part: seconds}`` of learning rollout ``i + 1``
    (wall clock); ``cpu_steps[i]`` the same in the CPU time of the learner's thread, which on a shared machine leaves
    out the waits for a core. With one BLAS thread (as in the benchmarks) BLAS runs in that thread; the CPU of other
    threads (a BLAS pool spinning while the oracle waits, a server) is not the step's and is not counted."""

    def __init__(self) -> None:
        self.steps: list[dict[str, float]] = []
        self.cpu_steps: list[dict[str, float]] = []
        self._current: dict[str, float] | None = None
        self._cpu: dict[str, float] = {}
        self._depth = 0

    def learner_cost(self, step: dict[str, float]) -> float:
        """The learner's own seconds in one step (:data:`LEARNER_PARTS`)."""
        return sum(step[p] for p in LEARNER_PARTS)

    def _timed(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            if self._current is None or self._depth:  # outside a step, or inside another timed part
                return fn(*args, **kwargs)
            self._depth += 1
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self._current[part] += time.perf_counter() - t0
                self._cpu[part] += time.thread_time() - c0
                self._depth -= 1

        return timed

    def _timed_step(self, step: Callable[[], Any]) -> Callable[[], Any]:
        @functools.wraps(step)
        def timed_step():
            self._current, self._cpu = dict.fromkeys(PARTS, 0.0), dict.fromkeys(PARTS, 0.0)
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return step()
            finally:
                total, cpu_total = time.perf_counter() - t0, time.thread_time() - c0
                parts, self._current = self._current, None
                for record, whole, out in ((parts, total, self.steps), (self._cpu, cpu_total, self.cpu_steps)):
                    record["other"] = max(whole - sum(record.values()), 0.0)
                    record["total"] = whole
                    out.append(record)

        return timed_step


def _wrap(profile: StepProfile, obj: Any, names: tuple[str, ...], part: str) -> None:
    for name in names:
        setattr(obj, name, profile._timed(part, getattr(obj, name)))


def profile_steps(learner) -> StepProfile:
    """Time every part of each later ``learner.step()`` (see :data:`PARTS`); returns the profile that fills up.

    Wraps the learner instance's bound methods and its components' (task, planner, query scheme, gate, oracle,
    estimation, candidate generator, event log): call it after construction, before the steps to time.
    """
    profile = StepProfile()
    _wrap(profile, learner.task, ("sample_global_context",), "plan")
    _wrap(profile, learner.planner, ("choose", "feasible_omega"), "plan")
    _wrap(profile, learner.task, ("execute", "true_reward"), "rollout")
    _wrap(profile, learner.estimation, ("item_features",), "store")
    _wrap(profile, learner.generator, ("observe",), "store")
    _wrap(profile, learner.query_scheme, ("question",), "query")
    _wrap(profile, learner.gate, ("decide",), "gate")
    _wrap(profile, learner.oracle, ("ask",), "oracle")
    _wrap(profile, learner.estimation, ("refit_preferences",), "refit")
    _wrap(profile, learner, ("_update_policy", "_update_models"), "update")
    _wrap(profile, learner.log, ("append",), "log")
    _wrap(profile, learner, ("evaluate",), "evaluate")
    learner.step = profile._timed_step(learner.step)
    return profile
