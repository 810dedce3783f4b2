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
    for k, (lo, hi) in enumerate([(2, 6), (6, 10)]):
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
