"""End to end: the hierarchical learner on the ball-throwing task, and resume after a kill."""

import json
import shutil

import numpy as np
import pytest

import prefgrasp_ballthrow.plugin as ballthrow_plugin
from prefgrasp_core.experiment import run_experiment, resume_experiment
from prefgrasp_core.runs.events import read_events

SHORT = {
    "name": "bt-test", "seed": 3, "rollouts": 100,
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


def test_seed_reproduces_and_resume_after_kill_matches(tmp_path, registry):
    cfg = dict(SHORT, rollouts=30, init={"type": "random", "rollouts": 10},
               schedule={"policy_update_every": 5, "model_update_every": 10}, evaluation={"every": 10, "contexts": 8})
    full = tmp_path / "full"
    run_experiment(cfg, out=full, progress=False)
    events = read_events(full / "events.jsonl")
    assert any(e["type"] == "answer" for e in events)

    # a run killed mid-way: keep the events up to the middle of the log, with a torn last line
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(full / "config.toml", killed / "config.toml")
    lines = (full / "events.jsonl").read_text().splitlines(keepends=True)
    answers = [i for i, line in enumerate(lines) if '"type": "answer"' in line]
    cut = answers[len(answers) // 2] + 1
    (killed / "events.jsonl").write_text("".join(lines[:cut]) + lines[cut][: len(lines[cut]) // 2])
    resume_experiment(killed, progress=False)

    a = json.loads((full / "summary.json").read_text())
    b = json.loads((killed / "summary.json").read_text())
    assert a == b
    ev_full = [(e["type"], e.get("index"), e.get("query"), e.get("answer")) for e in read_events(full / "events.jsonl")]
    ev_res = [(e["type"], e.get("index"), e.get("query"), e.get("answer")) for e in read_events(killed / "events.jsonl")]
    assert ev_full == ev_res  # nothing lost, nothing written twice

    again = tmp_path / "again"
    run_experiment(cfg, out=again, progress=False)
    assert json.loads((again / "summary.json").read_text()) == a


def test_invalid_rollouts_are_logged_and_kept_out(tmp_path, registry, monkeypatch):
    from prefgrasp_ballthrow import task as task_module

    original = task_module.BallThrowTask._execute

    def sometimes_nan(self, index, *args, **kwargs):
        r = original(self, index, *args, **kwargs)
        if index % 7 == 3:
            r.outcome = np.array([np.nan, 1.0])
        return r

    monkeypatch.setattr(task_module.BallThrowTask, "_execute", sometimes_nan)
    cfg = dict(SHORT, rollouts=14, init={"type": "random", "rollouts": 8}, evaluation={"every": 14, "contexts": 4})
    run_experiment(cfg, out=tmp_path / "r", progress=False)
    events = read_events(tmp_path / "r" / "events.jsonl")
    invalid = [e for e in events if e["type"] == "rollout" and not e["valid"]]
    assert invalid and all(e["outcome"][0] == "nan" for e in invalid)
    bad = {e["index"] for e in invalid}
    for q in (e for e in events if e["type"] == "query"):
        assert q["first"] not in bad and q["second"] not in bad
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["invalid_rollouts"] == len(invalid)


def test_results_do_not_depend_on_the_number_of_workers(tmp_path, registry):
    cfg = dict(SHORT, rollouts=10, trials=2, init={"type": "random", "rollouts": 6},
               evaluation={"every": 10, "contexts": 4},
               variants={"ours": {}, "lambda": {"active": {"criterion": "laplace-kl", "threshold": 0.3}}})
    one = run_experiment(cfg, out=tmp_path / "one", workers=1, progress=False)
    two = run_experiment(cfg, out=tmp_path / "two", workers=2, progress=False)
    assert one == two
    for variant in ("ours", "lambda"):
        for trial in (0, 1):
            a = json.loads((tmp_path / "one" / "variants" / variant / f"trial-{trial}" / "summary.json").read_text())
            b = json.loads((tmp_path / "two" / "variants" / variant / f"trial-{trial}" / "summary.json").read_text())
            assert a == b
    t0 = json.loads((tmp_path / "one" / "variants" / "ours" / "trial-0" / "summary.json").read_text())
    t1 = json.loads((tmp_path / "one" / "variants" / "ours" / "trial-1" / "summary.json").read_text())
    assert t0["curve"] != t1["curve"]  # independent trials get independent streams
    assert (tmp_path / "one" / "figures" / "learning_curves.png").exists()
    assert (tmp_path / "one" / "figures" / "table.md").exists()


def test_infeasible_motions_are_resampled_and_never_executed(tmp_path, registry, monkeypatch):
    from prefgrasp_ballthrow import task as task_module

    executed = []
    original = task_module.BallThrowTask._execute

    def record(self, index, *args, **kwargs):
        executed.append(index)
        return original(self, index, *args, **kwargs)

    # the right arm may only throw with a positive first joint velocity: most of its samples are refused
    monkeypatch.setattr(task_module.BallThrowTask, "is_feasible",
                        lambda self, ctx, local, k, omega: k == 0 or omega[3] > 100.0)
    monkeypatch.setattr(task_module.BallThrowTask, "_execute", record)
    cfg = dict(SHORT, rollouts=6, init={"type": "random", "rollouts": 4}, evaluation={"every": 6, "contexts": 4})
    run_experiment(cfg, out=tmp_path / "r", progress=False)
    events = read_events(tmp_path / "r" / "events.jsonl")
    right = [e for e in events if e["type"] == "rollout" and e["option"] == 1]
    assert right and all(not e["valid"] and "not executed" in e["info"]["error"] for e in right)
    assert not {e["index"] for e in right} & set(executed)
    assert any(e["type"] == "infeasible" for e in events)


def test_candidate_generator_observes_every_valid_rollout_in_order(tmp_path, registry, monkeypatch):
    from prefgrasp_core.components.candidates import TaskCandidates

    seen = []
    monkeypatch.setattr(TaskCandidates, "observe", lambda self, task, rollout: seen.append(rollout.index),
                        raising=False)
    cfg = dict(SHORT, rollouts=8, init={"type": "random", "rollouts": 4}, evaluation={"every": 8, "contexts": 4})
    run_experiment(cfg, out=tmp_path / "r", progress=False)
    events = read_events(tmp_path / "r" / "events.jsonl")
    valid = [e["index"] for e in events if e["type"] == "rollout" and e["valid"]]
    assert seen == valid and len(valid) == 16


def test_candidates_without_a_feasible_motion_are_not_chosen(tmp_path, registry, monkeypatch):
    """§3.3.2 at the upper level: an option whose policy has no feasible motion for a context is left out of the choice
    (its initial rollouts, which are not chosen, still come back infeasible and invalid)."""
    from prefgrasp_ballthrow import task as task_module

    monkeypatch.setattr(task_module.BallThrowTask, "is_feasible", lambda self, ctx, local, k, omega: k == 0)
    cfg = dict(SHORT, rollouts=10, init={"type": "random", "rollouts": 4}, evaluation={"every": 10, "contexts": 6})
    agg = run_experiment(cfg, out=tmp_path / "r", progress=False)["default"]
    events = read_events(tmp_path / "r" / "events.jsonl")
    learn = [e for e in events if e["type"] == "rollout" and e["phase"] == "learn"]
    assert len(learn) == 10 and all(e["option"] == 0 and e["valid"] for e in learn)
    assert all(set(e["chosen_options"]) == {0} for e in events if e["type"] == "evaluation")
    assert agg["final"]["correct_option_rate"] < 1.0  # the goals behind the right base are now missed
    unscreened = dict(cfg, schedule=dict(cfg["schedule"], screen_candidates=False))
    run_experiment(unscreened, out=tmp_path / "u", progress=False)
    learn_u = [e for e in read_events(tmp_path / "u" / "events.jsonl") if e["type"] == "rollout" and e["phase"] == "learn"]
    assert any(e["option"] == 1 and not e["valid"] for e in learn_u)
