"""The timing of a learning step: the learner's own record (timing.json) and the benchmark's part-by-part profile."""

import time

import pytest
from learner_test_helpers import toy_learner

from prefgrasp_core.learner.profile import LEARNER_PARTS, PARTS, profile_steps

WAIT_S = 0.02


def _slow_oracle(learner):
    """The oracle takes WAIT_S a question, as a person would take longer: time that is not the learner's."""
    ask = learner.oracle.ask

    def slow_ask(query):
        time.sleep(WAIT_S)
        return ask(query)

    learner.oracle.ask = slow_ask


@pytest.fixture
def learner(tmp_path, short):
    learner = toy_learner(tmp_path, dict(short, rollouts=12))
    _slow_oracle(learner)
    learner.initialise()
    return learner


def test_the_timing_record_keeps_the_oracle_apart_and_nothing_negative(learner):
    walls = []
    for _ in range(12):
        t0 = time.perf_counter()
        learner.step()
        walls.append(time.perf_counter() - t0)
    asked = [row for row in learner.timing if row["oracle_s"] > 0]
    assert len(asked) >= 10  # criterion "always": a question after (almost) every rollout
    assert all(row["oracle_s"] >= WAIT_S for row in asked)
    keys = ("plan_s", "rollout_s", "oracle_s", "update_s", "eval_s")
    for row, wall in zip(learner.timing, walls, strict=True):
        assert min(row[k] for k in keys) >= 0, row
        assert sum(row[k] for k in keys) <= wall  # disjoint spans of the step: the wait is counted once


def test_the_profile_times_every_part_and_adds_up_to_the_step(learner):
    profile = profile_steps(learner)
    t0 = time.perf_counter()
    for _ in range(12):
        learner.step()
    wall = time.perf_counter() - t0
    assert len(profile.steps) == 12
    for step in profile.steps:
        assert set(step) == {*PARTS, "total"} and min(step.values()) >= 0
        assert sum(step[p] for p in PARTS) == pytest.approx(step["total"], rel=1e-9, abs=1e-9)
    total = {p: sum(s[p] for s in profile.steps) for p in [*PARTS, "total"]}
    assert total["total"] <= wall
    for part in ("plan", "rollout", "store", "query", "gate", "refit", "update", "log", "evaluate"):
        assert total[part] > 0, part  # 12 steps ask 12 questions, update policies and refit at 10, evaluate at 10
    assert total["oracle"] >= 10 * WAIT_S
    assert profile.learner_cost(profile.steps[0]) == pytest.approx(sum(profile.steps[0][p] for p in LEARNER_PARTS))
    assert total["other"] < 0.5 * total["total"]  # the parts name where the time goes
    assert len(profile.cpu_steps) == 12
    for step, cpu in zip(profile.steps, profile.cpu_steps, strict=True):
        assert set(cpu) == set(step) and min(cpu.values()) >= 0
        assert sum(cpu[p] for p in PARTS) == pytest.approx(cpu["total"], rel=1e-9, abs=1e-9)
    assert sum(s["oracle"] for s in profile.cpu_steps) < total["oracle"]  # the oracle's wait sleeps: no CPU


def test_an_unprofiled_learner_runs_no_timing_wrappers(learner):
    assert not hasattr(learner.step, "__wrapped__") and not hasattr(learner.oracle.ask, "__wrapped__")
    profile_steps(learner)
    assert hasattr(learner.step, "__wrapped__") and hasattr(learner.gate.decide, "__wrapped__")
