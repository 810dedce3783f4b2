"""'Equal' answers reach the outcome model when it models them (outcome_model.ties = "model")."""

import json


def _events(run_dir, kind):
    return [e for e in map(json.loads, (run_dir / "events.jsonl").read_text().splitlines()) if e["type"] == kind]


def test_the_learner_passes_its_ties_to_the_outcome_model_only_when_they_are_modelled(short, run, tmp_path):
    short["oracle"] = {"type": "synthetic", "tie_band": 0.6}
    fits = {}
    for ties in ("model", "drop"):
        short["outcome_model"] = {"type": "gp-preference", "ties": ties}
        out = tmp_path / ties
        run(short, out)
        answers = [e["answer"] for e in _events(out, "answer")]
        assert 0 < answers.count("equal") < len(answers)
        fits[ties] = _events(out, "model_update")[-1]
        assert fits[ties]["ties"] == answers.count("equal")  # recorded either way
    assert fits["model"]["fit"]["n_ties"] == fits["model"]["ties"] and fits["model"]["fit"]["tie_band"] == 0.5
    assert "n_ties" not in fits["drop"]["fit"] and "tie_band" not in fits["drop"]["fit"]
