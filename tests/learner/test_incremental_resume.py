"""``learner.incremental`` on the toy task: reproducible from one seed, and a killed run resumes identically."""

from __future__ import annotations

import json

import pytest
from test_learner_runs import _event_keys, _kill_mid_run


# the second: hyperparameters re-optimised on the growth schedule, on subsets (see _scalable)
@pytest.mark.parametrize(
    "learner", [{"incremental": True}, {"incremental": True, "refit_growth": 0.5, "refit_subset": 16}]
)
def test_an_incremental_run_reproduces_and_resumes_identically(tmp_path, short, run, resume, learner):
    # the threshold gate decides from the information gain: the gate's extended state is exercised too
    cfg = dict(short, learner=learner, active={"criterion": "laplace-kl", "threshold": 0.01})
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


def _scalable(short):
    """``short`` with the settings for many rollouts: hyperparameters re-optimised once the items grew by half,
    on at most 16 comparisons and 16 points (fewer than the run has, so the subsets are used)."""
    return dict(short, learner={"incremental": True, "refit_growth": 0.5, "refit_subset": 16})


def test_hyperparameters_are_optimised_on_the_growth_schedule(tmp_path, short, run):
    out = tmp_path / "run"
    run(_scalable(short), out)
    updates = [
        e for e in map(json.loads, (out / "events.jsonl").read_text().splitlines()) if e["type"] == "model_update"
    ]
    last, expected = 0, []
    for e in updates:
        due = last == 0 or e["items"] >= 1.5 * last
        expected.append(due)
        last = e["items"] if due else last
    assert [e["optimised"] for e in updates] == expected
    assert True in expected[1:] and False in expected  # both kinds of update happened after the first
    assert any(e["fit"].get("evidence_pairs") == 16 for e in updates if e["optimised"])
    run(short, tmp_path / "thesis")  # the thesis's schedule logs no flag
    events = map(json.loads, (tmp_path / "thesis" / "events.jsonl").read_text().splitlines())
    assert all("optimised" not in e for e in events if e["type"] == "model_update")
