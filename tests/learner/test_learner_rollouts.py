"""What the learner does with infeasible motions, invalid rollouts and the candidate generator (toy task)."""

import json

from prefgrasp_core.runs.events import read_events
from prefgrasp_core.testing import toy


def _rollouts(path, **match):
    return [e for e in read_events(path) if e["type"] == "rollout" and all(e[k] == v for k, v in match.items())]


def test_invalid_rollouts_are_logged_and_kept_out(tmp_path, short, run):
    cfg = dict(
        short,
        rollouts=14,
        task={"type": "toy", "invalid_every": 7, "invalid_offset": 3},
        evaluation={"every": 14, "contexts": 4},
    )
    run(cfg, tmp_path / "r")
    events = read_events(tmp_path / "r" / "events.jsonl")
    invalid = _rollouts(tmp_path / "r" / "events.jsonl", valid=False)
    assert invalid and all(e["outcome"][0] == "nan" and e["index"] % 7 == 3 for e in invalid)
    bad = {e["index"] for e in invalid}
    queries = [e for e in events if e["type"] == "query"]
    assert queries and all(q["first"] not in bad and q["second"] not in bad for q in queries)
    last_update = max(i for i, e in enumerate(events) if e["type"] == "model_update")
    valid_before = sum(1 for e in events[:last_update] if e["type"] == "rollout" and e["valid"])
    assert events[last_update]["items"] == valid_before  # the models hold the valid rollouts only
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["invalid_rollouts"] == len(invalid)


def test_infeasible_motions_are_resampled_and_never_executed(tmp_path, short, run, monkeypatch):
    executed = []
    original = toy.ToyTask._execute

    def record(self, index, *args, **kwargs):
        executed.append(index)
        return original(self, index, *args, **kwargs)

    monkeypatch.setattr(toy.ToyTask, "_execute", record)
    # the right option may only move with omega_0 > 3 (six standard deviations of its policy): refused throughout
    cfg = dict(
        short,
        rollouts=6,
        task={"type": "toy", "infeasible_option": 1, "feasible_above": 3.0},
        init={"type": "random", "rollouts": 4},
        evaluation={"every": 6, "contexts": 4},
    )
    run(cfg, tmp_path / "r")
    events = read_events(tmp_path / "r" / "events.jsonl")
    right = _rollouts(tmp_path / "r" / "events.jsonl", option=1)
    assert right and all(not e["valid"] and "not executed" in e["info"]["error"] for e in right)
    assert not {e["index"] for e in right} & set(executed)
    assert {e["index"] for e in _rollouts(tmp_path / "r" / "events.jsonl", option=0)} <= set(executed)
    infeasible = [e for e in events if e["type"] == "infeasible"]
    assert infeasible and all(e["option"] == 1 and e["attempts"] == MAX_RESAMPLE for e in infeasible)


MAX_RESAMPLE = 50  # the schedule's default max_resample


def test_candidates_without_a_feasible_motion_are_not_chosen(tmp_path, short, run):
    """§3.3.2 at the upper level: an option whose policy has no feasible motion for a context is left out of the
    choice (its initial rollouts, which are not chosen, still come back infeasible and invalid)."""
    cfg = dict(
        short,
        rollouts=10,
        task={"type": "toy", "infeasible_option": 1},
        init={"type": "random", "rollouts": 4},
        evaluation={"every": 10, "contexts": 6},
    )
    agg = run(cfg, tmp_path / "r")["default"]
    events = read_events(tmp_path / "r" / "events.jsonl")
    learn = _rollouts(tmp_path / "r" / "events.jsonl", phase="learn")
    assert len(learn) == 10 and all(e["option"] == 0 and e["valid"] for e in learn)
    assert all(set(e["chosen_options"]) == {0} for e in events if e["type"] == "evaluation")
    assert agg["final"]["correct_option_rate"] <= 0.5  # the goals nearer the right base are now missed
    unscreened = dict(cfg, schedule=dict(cfg["schedule"], screen_candidates=False))
    run(unscreened, tmp_path / "u")
    learn_u = _rollouts(tmp_path / "u" / "events.jsonl", phase="learn")
    assert any(e["option"] == 1 and not e["valid"] for e in learn_u)


def test_candidate_generator_observes_every_valid_rollout_in_order(tmp_path, short, run, monkeypatch):
    from prefgrasp_core.components.candidates import TaskCandidates

    seen = []
    monkeypatch.setattr(
        TaskCandidates, "observe", lambda self, task, rollout: seen.append(rollout.index), raising=False
    )
    cfg = dict(
        short,
        rollouts=8,
        task={"type": "toy", "invalid_every": 5, "invalid_offset": 2},
        init={"type": "random", "rollouts": 4},
        evaluation={"every": 8, "contexts": 4},
    )
    run(cfg, tmp_path / "r")
    valid = [e["index"] for e in _rollouts(tmp_path / "r" / "events.jsonl", valid=True)]
    assert seen == valid and len(valid) == 16 - 3  # indices 2, 7 and 12 are invalid
