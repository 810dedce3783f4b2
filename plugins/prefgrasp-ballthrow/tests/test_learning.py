"""End to end: the hierarchical learner learns the ball-throwing task.

The learner's mechanics (resume, workers, infeasible motions, invalid rollouts, candidate generators) are tested on
the test kit's toy task in the core's tests/learner.
"""

import json

import pytest

import prefgrasp_ballthrow.plugin as ballthrow_plugin
from prefgrasp_core.experiment import run_experiment

SHORT = {
    "name": "bt-test",
    "seed": 3,
    "rollouts": 100,
    "task": {"type": "ballthrow"},
    "init": {"type": "random", "rollouts": 25},
    "schedule": {"policy_update_every": 5, "model_update_every": 50},
    "active": {"criterion": "always"},
    "evaluation": {"every": 50, "contexts": 20},
}


@pytest.fixture
def registry(prefgrasp_use_registry):
    return prefgrasp_use_registry(ballthrow_plugin)


def test_short_run_picks_the_correct_option_more_often_than_chance(tmp_path, registry):
    agg = run_experiment(SHORT, out=tmp_path / "run", progress=False)["default"]
    final, start = agg["final"], agg["curve"][0]
    assert final["correct_option_rate"] >= 0.75  # chance is 0.5
    assert final["mean_reward"] > start["mean_reward"] + 0.3 and final["regret"] < start["regret"]
    assert agg["queries"] > 0
    files = {p.name for p in (tmp_path / "run").iterdir()}
    assert {"config.toml", "events.jsonl", "metrics.csv", "summary.json", "checkpoints", "figures"} <= files
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["task"] == "ballthrow" and summary["rollouts"] == 100
    assert [c["rollouts"] for c in summary["curve"]] == [0, 50, 100]
