"""Undo of an answer: a retraction event in the log, the answer's pairs dropped and refitted, the same rollouts asked
again; on resume the retraction is replayed from the log at the same point."""

import json

import numpy as np
import withdrawing_oracle
from learner_test_helpers import toy_learner
from test_learner_runs import _event_keys, _kill_mid_run

from prefgrasp_core.experiment import resume_experiment, run_experiment
from prefgrasp_core.runs.events import read_events
from prefgrasp_core.testing import toy


def test_a_withdrawn_answer_is_logged_dropped_and_asked_again(tmp_path, short):
    cfg = dict(short, oracle={"type": "withdrawing"})
    full = tmp_path / "full"
    run_experiment(cfg, out=full, progress=False, plugins=[toy, withdrawing_oracle])
    events = read_events(full / "events.jsonl")
    retractions = [e for e in events if e["type"] == "retraction"]
    assert [e["query"] for e in retractions] == list(withdrawing_oracle.WITHDRAW)
    queries = {e["query"]: e for e in events if e["type"] == "query"}
    answers = {e["query"]: e["answer"] for e in events if e["type"] == "answer"}
    for r in retractions:
        again = next(q for q in queries.values() if q.get("reask_of") == r["query"])
        old = queries[r["query"]]
        assert (again["first"], again["second"]) == (old["first"], old["second"])
        assert answers[again["query"]] == "skip" and r["answer"] == answers[r["query"]]
        seq = [e["seq"] for e in events]
        assert r["seq"] < again["seq"] and seq.index(r["seq"]) == seq.index(again["seq"]) - 1  # asked right after
    summary = json.loads((full / "summary.json").read_text())
    asked = len(queries)
    skipped = sum(a == "skip" for a in answers.values())
    # withdrawn answers count as no answer, and neither do the skipped re-asks
    assert summary["final"]["queries"] == asked - skipped - len(retractions)

    killed = tmp_path / "killed"
    _kill_mid_run(full, killed)
    resume_experiment(killed, progress=False, plugins=[toy, withdrawing_oracle])
    assert _event_keys(killed / "events.jsonl") == _event_keys(full / "events.jsonl")
    assert json.loads((killed / "summary.json").read_text()) == summary


def test_a_retraction_removes_exactly_that_answers_pairs_and_refits(tmp_path, short):
    learner = toy_learner(tmp_path, dict(short, rollouts=0))
    learner.initialise()
    pairs_before = list(learner.data.pairs)
    last = learner.n_queries - 1
    items, answer, _, added, _ = learner._answer_effects[last]
    assert added and all(p in pairs_before for p in added)
    f_before = np.asarray(learner.estimation.outcome_reward(list(items)))
    learner._pending_retractions.append(last)
    learner.oracle = type("Skip", (), {"ask": lambda self, q: "skip", "retractions": lambda self: []})()
    learner.apply_retractions()
    remaining = list(pairs_before)
    for p in added:
        remaining.remove(p)
    assert learner.data.pairs == remaining
    assert learner.n_withdrawn == 1 and learner.n_queries == last + 2  # the re-ask was asked (and skipped)
    f_after = np.asarray(learner.estimation.outcome_reward(list(items)))
    assert not np.allclose(f_before, f_after)  # the model was refitted without the withdrawn answer
    kinds = [e["type"] for e in read_events(tmp_path / "events.jsonl")][-3:]
    assert kinds == ["retraction", "query", "answer"]
