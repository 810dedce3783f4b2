"""Conformance of the ball-throwing task and its simulator, through the core's test kit."""

import numpy as np

from prefgrasp_ballthrow.task import BallThrowConfig, BallThrowSimulator, BallThrowTask
from prefgrasp_core.testing import SimulatorChecks, TaskChecks


class TestBallThrowTask(TaskChecks):
    def make_task(self):
        return BallThrowTask(BallThrowConfig())


class TestBallThrowSimulator(SimulatorChecks):
    def make_simulator(self):
        return BallThrowSimulator()

    def make_setup(self):
        mean, _ = BallThrowTask().initial_policy(0)
        return (0, 4.0), mean


def test_initial_policies_throw_towards_the_goals():
    task = BallThrowTask()
    rng = np.random.default_rng(0)
    for k, (_lo, _hi) in enumerate([(2, 6), (6, 10)]):
        mean, cov = task.initial_policy(k)
        W = rng.multivariate_normal(mean, cov, size=50)
        hits = [task.simulator.execute((k, 6.0), w)["hit"][0] for w in W]
        assert 0.0 < np.median(hits) < 12.0  # random initial throws land between the bases


def test_initial_contexts_split_the_range():
    task = BallThrowTask()
    rng = np.random.default_rng(0)
    left = [c.features[0] for c in task.initial_contexts(0, 50, rng, [0, 1])]
    right = [c.features[0] for c in task.initial_contexts(1, 50, rng, [0, 1])]
    alone = [c.features[0] for c in task.initial_contexts(0, 200, rng, [0])]
    assert max(left) <= 6 <= min(right) and min(alone) < 4 and max(alone) > 8


def test_correct_options_count_a_tie_within_the_optimum_accuracy_as_both():
    task = BallThrowTask(BallThrowConfig())
    strict = BallThrowTask(BallThrowConfig(tie_tolerance=0.0))
    best = {2.16: [3.654, -1.127], 6.32: [1.200, 1.192], 6.64: [0.682, 1.216]}
    for t in (task, strict):
        t._best = {s: np.array(b) for s, b in best.items()}  # the cached optimum at three test goals
    ctx = {s: task._context(s) for s in best}
    assert task.correct_options(ctx[2.16]) == {0} and task.correct_options(ctx[6.64]) == {1}
    assert task.correct_options(ctx[6.32]) == {0, 1}  # 0.008 apart: below the optimum's accuracy
    assert strict.correct_options(ctx[6.32]) == {0}
