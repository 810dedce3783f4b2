"""Tasks with a finite set of global contexts: results per context key, and options without candidates left out."""

import csv
import json

import numpy as np
import pytest

from prefgrasp_core.errors import NoCandidates
from prefgrasp_core.evaluation import ContextResult, summarise
from prefgrasp_core.runs.events import read_events

GOALS = [0.2, 0.5, 0.8]


def _finite(short, **task):
    return dict(short, task={"type": "toy", "goals": GOALS, **task}, evaluation={"every": 10, "contexts": 6})


def test_evaluations_report_per_context(tmp_path, short, run):
    run(_finite(short), tmp_path / "run")
    events = read_events(tmp_path / "run" / "events.jsonl")
    evaluations = [e for e in events if e["type"] == "evaluation"]
    assert len(evaluations) == 4  # at 0, 10, 20, 30
    for e in evaluations:
        per = e["per_context"]
        assert list(per) == ["s=0.200000", "s=0.500000", "s=0.800000"]
        assert all(m["tests"] == 2 for m in per.values())
        success = [m["success_rate"] for m in per.values()]
        assert sum(success) / 3 == pytest.approx(e["success_rate"])  # equal group sizes: the mean of the means
        correct = [m["correct_option_rate"] for m in per.values()]
        assert sum(correct) / 3 == pytest.approx(e["correct_option_rate"])
    with (tmp_path / "run" / "metrics_per_context.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 * 3
    assert {r["context"] for r in rows} == set(evaluations[0]["per_context"])
    assert [int(r["rollouts"]) for r in rows[::3]] == [0, 10, 20, 30]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["final"]["per_context"] == evaluations[-1]["per_context"]


def test_a_task_without_finite_contexts_logs_no_per_context(tmp_path, short, run):
    run(dict(short, rollouts=10), tmp_path / "run")
    events = read_events(tmp_path / "run" / "events.jsonl")
    assert all("per_context" not in e for e in events if e["type"] == "evaluation")
    assert not (tmp_path / "run" / "metrics_per_context.csv").exists()
    assert "per_context" not in json.loads((tmp_path / "run" / "summary.json").read_text())["final"]


def test_trials_aggregate_per_context(tmp_path, short, run):
    run(dict(_finite(short, without_candidates=[[0.8, 0]]), rollouts=10, trials=2), tmp_path / "run")
    agg = json.loads((tmp_path / "run" / "summary.json").read_text())["variants"]["default"]["final"]["per_context"]
    assert set(agg) == {"s=0.200000", "s=0.500000", "s=0.800000"}
    assert agg["s=0.800000"]["correct_option_rate"] == 1.0  # only option 1 has candidates there, and it is correct
    assert agg["s=0.800000"]["correct_option_rate_std"] == 0.0
    assert agg["s=0.200000"]["tests"] == 2


def test_options_without_candidates_are_left_out_and_logged(tmp_path, short, run):
    run(_finite(short, without_candidates=[[0.8, 0], [0.2, 1]]), tmp_path / "run")
    events = read_events(tmp_path / "run" / "events.jsonl")
    missing = [(e["context"], e["option"]) for e in events if e["type"] == "no_candidates"]
    assert missing == [("s=0.200000", 1), ("s=0.800000", 0)]  # once each, before learning (goals in order)
    first_rollout = next(i for i, e in enumerate(events) if e["type"] == "rollout" and e["phase"] == "learn")
    assert max(i for i, e in enumerate(events) if e["type"] == "no_candidates") < first_rollout
    chosen = [(e["context"], e["option"]) for e in events if e["type"] == "rollout"]
    assert ("s=0.800000", 0) not in chosen and ("s=0.200000", 1) not in chosen
    assert ("s=0.800000", 1) in chosen and ("s=0.200000", 0) in chosen
    for e in (e for e in events if e["type"] == "evaluation"):  # evaluation contexts: 0.2, 0.5, 0.8, 0.2, ...
        assert e["chosen_options"][0] == 0 and e["chosen_options"][2] == 1


def test_a_context_without_any_candidate_is_refused_before_learning(tmp_path, short, run):
    with pytest.raises(NoCandidates, match=r"s=0\.500000"):
        run(_finite(short, without_candidates=[[0.5, 0], [0.5, 1]]), tmp_path / "run")
    events = read_events(tmp_path / "run" / "events.jsonl")
    assert not [e for e in events if e["type"] == "rollout" and e["phase"] == "learn"]
    assert not [e for e in events if e["type"] in ("evaluation", "model_update", "policy_update")]


def test_summarise_groups_by_key_in_first_seen_order():
    results = [
        ContextResult(option=0, reward=1.0, regret=0.0, correct=True, success=True, key="b"),
        ContextResult(option=1, reward=float("nan"), regret=None, correct=False, success=False, key="a"),
        ContextResult(option=0, reward=3.0, regret=1.0, correct=True, success=False, key="b"),
    ]
    res = summarise(results, rollouts=5, queries=2, per_context=True)
    assert res.per_context == {
        "b": {"tests": 2, "success_rate": 0.5, "correct_option_rate": 1.0, "mean_reward": 2.0, "regret": 0.5},
        "a": {
            "tests": 1,
            "success_rate": 0.0,
            "correct_option_rate": 0.0,
            "mean_reward": res.per_context["a"]["mean_reward"],
            "regret": None,
        },
    }
    assert res.per_context["a"]["mean_reward"] != res.per_context["a"]["mean_reward"]  # NaN: no finite reward
    assert res.success_rate == pytest.approx(1 / 3) and res.mean_reward == 2.0
    assert summarise(results, rollouts=5, queries=2).per_context is None


def _initial_contexts_and_features(tmp_path, short, run, monkeypatch, learning, mode):
    """Run with the toy's learning contexts ``learning(task)``: {option: (initial contexts s, policy features)}."""
    from prefgrasp_core.testing.toy import ToyTask

    monkeypatch.setattr(ToyTask, "learning_contexts", learning)
    cfg = dict(_finite(short), learner={"policy_contexts": mode}, init={"type": "demonstrations"})
    run(cfg, tmp_path / "run")
    events = read_events(tmp_path / "run" / "events.jsonl")
    checkpoint = sorted((tmp_path / "run" / "checkpoints").glob("*.json"))[-1]
    policies = json.loads(checkpoint.read_text())["policies"]
    out = {}
    for k in (0, 1):
        initial = [e["s"][0] for e in events if e["type"] == "rollout" and e["phase"] == "init" and e["option"] == k]
        out[k] = (initial, policies[str(k)]["policy"]["features"])
    return out


@pytest.mark.parametrize("mode", ["initial", "task"])
def test_policy_features_come_from_the_presented_contexts_only(tmp_path, short, run, monkeypatch, mode):
    """``learner.policy_contexts = "task"``: each policy's context features (centres, scale) are built from the
    initial contexts and every candidate of the contexts presented while learning, never of evaluation-only
    ones (here the toy's goal 0.8 plays a held-out object: not a learning context)."""
    found = _initial_contexts_and_features(
        tmp_path, short, run, monkeypatch, lambda self: self.global_contexts()[:2], mode
    )
    for initial, features in found.values():
        contexts = initial + ([0.2, 0.5] if mode == "task" else [])
        assert features["scale"] == pytest.approx([np.std(contexts)])
        assert {c[0] for c in features["centres"]} <= set(contexts)


def test_policy_features_also_come_from_learning_contexts_that_are_not_checked(tmp_path, short, run, monkeypatch):
    """A learning context that is not one of the checked global contexts (a grasping object lying on its side at
    the nominal pose) still gives its candidates to the policy features of ``policy_contexts = "task"``."""
    found = _initial_contexts_and_features(
        tmp_path, short, run, monkeypatch, lambda self: [*self.global_contexts()[:1], self._context(0.35)], "task"
    )
    for initial, features in found.values():
        assert features["scale"] == pytest.approx([np.std(initial + [0.2, 0.35])])
