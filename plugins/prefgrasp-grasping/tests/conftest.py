"""Session fixtures of the grasping tests: the default task and its 36 demonstration rollouts (run once)."""

import pytest

from grasping_test_helpers import make_task


@pytest.fixture(scope="session")
def task():
    return make_task()


@pytest.fixture(scope="session")
def demo_rollouts(task):
    """{option: its 12 demonstration rollouts}, numbered 0..35 over the types in order."""
    out, index = {}, 0
    for k in range(task.n_options):
        out[k] = []
        for c, s, w in task.demonstrations(k):
            out[k].append(task.execute(index, c, s, k, w, phase="init"))
            index += 1
    return out
