"""The learner's own tests run on the test kit's toy task: no plugin has to be installed."""

import copy

import pytest

from prefgrasp_core.experiment import resume_experiment, run_experiment
from prefgrasp_core.testing import toy

SHORT = {
    "name": "toy-test",
    "seed": 3,
    "rollouts": 30,
    "task": {"type": "toy"},
    "init": {"type": "random", "rollouts": 8},
    "schedule": {"policy_update_every": 5, "model_update_every": 10},
    "active": {"criterion": "always"},
    "evaluation": {"every": 10, "contexts": 8},
}


@pytest.fixture
def short():
    """A short toy experiment: 8 initial rollouts per option, 30 learning rollouts, every pair asked."""
    return copy.deepcopy(SHORT)


@pytest.fixture
def run():
    """``run(config, out, **kw)``: run_experiment with the toy task registered in-process (also in workers)."""
    return lambda cfg, out, **kw: run_experiment(cfg, out=out, progress=False, plugins=[toy], **kw)


@pytest.fixture
def resume():
    return lambda run_dir, **kw: resume_experiment(run_dir, progress=False, plugins=[toy], **kw)
