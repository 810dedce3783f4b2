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


def test_the_shipped_query_gate_asks_during_learning_and_counts_the_phases_apart(tmp_path, registry):
    """With the config's default gate (no [active] table), questions are asked about learning rollouts too, and the
    initial questions (every consecutive pair of initial rollouts) are counted apart from them."""
    cfg = {k: v for k, v in SHORT.items() if k != "active"} | {
        "rollouts": 20,
        "evaluation": {"every": 10, "contexts": 5},
    }
    run_experiment(cfg, out=tmp_path / "run", progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["init_queries"] == 2 * 25 - 1  # every consecutive pair of the 50 interleaved initial rollouts
    assert summary["learning_queries"] >= 1
    assert summary["init_queries"] + summary["learning_queries"] == summary["queries"]
    assert [c["learning_queries"] for c in summary["curve"]][0] == 0
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert rows[0].split(",")[:3] == ["rollouts", "queries", "learning_queries"]
    assert rows[-1].split(",")[2] == str(summary["learning_queries"])
