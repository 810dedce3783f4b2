"""Numerical guards: outcome scales that break the kernel, hyperparameters at their bounds and answers that carry
no information are said in the log and on screen (or refused)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from fault_helpers import run, tiny_config

from prefgrasp_core.errors import InvalidData
from prefgrasp_core.learner.guards import Guards
from prefgrasp_core.runs.events import EventLog, read_events
from prefgrasp_core.testing import toy


def _warnings(run_dir):
    path = run_dir / "warnings.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def _scaled_outcomes(monkeypatch, change):
    original = toy.ToyTask._execute

    def execute(self, index, *args, **kwargs):
        rollout = original(self, index, *args, **kwargs)
        rollout.outcome = change(index, rollout.outcome.copy())
        return rollout

    monkeypatch.setattr(toy.ToyTask, "_execute", execute)


def test_outcomes_scaled_by_1e200_are_refused_before_any_fit(tmp_path, monkeypatch):
    _scaled_outcomes(monkeypatch, lambda i, o: o * 1e200)
    with pytest.raises(
        InvalidData, match=r"outcome feature \d of rollout 0 is [-.\d]+e\+\d+: beyond ±1e\+150 its square"
    ):
        run(tiny_config(), tmp_path / "run")
    assert read_events(tmp_path / "run" / "events.jsonl")[-1]["type"] == "failed"


def test_one_outlier_is_said_in_the_log_and_on_screen(tmp_path, monkeypatch, capsys):
    def outlier(i, o):
        if i == 3:
            o[1] = 1e6
        return o

    _scaled_outcomes(monkeypatch, outlier)
    run(tiny_config(), tmp_path / "run")
    said = [w for w in _warnings(tmp_path / "run") if w["key"] == "outlier:1"]
    assert len(said) == 1 and "outcome feature 1 of rollout 3 is 1e+06" in said[0]["message"]
    assert "warning" not in {e["type"] for e in read_events(tmp_path / "run" / "events.jsonl")}
    assert "squashes every other outcome together" in said[0]["message"]
    assert "warning: outcome feature 1 of rollout 3" in capsys.readouterr().err


def test_an_oracle_that_always_says_equal_is_said_to_teach_nothing(tmp_path, capsys):
    run(tiny_config(oracle={"type": "synthetic", "tie_band": 1e9}), tmp_path / "run")
    said = [w for w in _warnings(tmp_path / "run") if w["key"] == "answers"]
    assert len(said) == 1 and said[0]["message"].startswith("nothing is being learned: every answer was 'equal'")
    assert "nothing is being learned" in capsys.readouterr().err


def test_always_the_same_side_and_too_few_answers(tmp_path):
    guards = Guards(EventLog(tmp_path / "e.jsonl"), tmp_path)
    guards.check_answers(["first"] * 9)  # too few to tell
    guards.check_answers(["first", "second"] * 10)
    assert _warnings(tmp_path) == []
    guards.check_answers(["first"] * 10)
    guards.check_answers(["first"] * 11)  # said once
    guards.log.close()
    assert [w["message"].split(" (")[0] for w in _warnings(tmp_path)] == [
        "nothing is being learned: every answer was 'first'"
    ]


def test_a_hyperparameter_at_its_bound(tmp_path):
    kernel = SimpleNamespace(
        theta=np.log([1.0, 10.0]), bounds=np.log([[0.1, 10.0], [0.1, 10.0]]), hyperparameter_names=["l0", "sf2"]
    )
    guards = Guards(EventLog(tmp_path / "e.jsonl"), tmp_path)
    model = SimpleNamespace(model=SimpleNamespace(kernel_=kernel))
    guards.check_bounds(model, pairs=29)  # few comparisons: a bound is no news
    assert _warnings(tmp_path) == []
    guards.check_bounds(model, pairs=30)
    guards.log.close()
    (w,) = _warnings(tmp_path)
    assert w["key"] == "bound:outcome model:sf2:upper" and "sf2 = 10 sits at the upper bound" in w["message"]


def test_a_two_mode_feature_is_no_outlier(tmp_path, capsys):
    """A grasp lifts the object 15 cm or not at all: most vertical displacements are ~0 (median absolute deviation
    ~0), a third are 0.15 — no outlier; one value a million times the spread still is."""
    guards = Guards(EventLog(tmp_path / "events.jsonl"), tmp_path)
    rng = np.random.default_rng(0)
    lifted = np.where(rng.random(40) < 0.3, 0.15, 0.0) + rng.normal(0, 1e-7, 40)
    X = np.column_stack([rng.normal(0, 0.01, 40), lifted])
    guards.check_outcomes(X, list(range(40)))
    assert _warnings(tmp_path) == []
    X[7, 1] = 1e5
    guards.check_outcomes(X, list(range(40)))
    assert [w["key"] for w in _warnings(tmp_path)] == ["outlier:1"]
