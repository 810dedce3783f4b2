"""``learner.incremental`` on the toy task: reproducible from one seed, and a killed run resumes identically."""

from __future__ import annotations

import json

from test_learner_runs import _event_keys, _kill_mid_run


def test_an_incremental_run_reproduces_and_resumes_identically(tmp_path, short, run, resume):
    # the threshold gate decides from the information gain: the gate's extended state is exercised too
    cfg = dict(short, learner={"incremental": True}, active={"criterion": "laplace-kl", "threshold": 0.01})
    full = tmp_path / "full"
    run(cfg, full)
    events = [json.loads(line) for line in (full / "events.jsonl").read_text().splitlines()]
    assert {"query", "no_query"} <= {e["type"] for e in events}  # the gate both asked and declined
    killed = tmp_path / "killed"
    _kill_mid_run(full, killed)
    resume(killed)
    summary = json.loads((full / "summary.json").read_text())
    assert json.loads((killed / "summary.json").read_text()) == summary
    assert _event_keys(killed / "events.jsonl") == _event_keys(full / "events.jsonl")
    run(cfg, tmp_path / "again")
    assert json.loads((tmp_path / "again" / "summary.json").read_text()) == summary
