"""The query gate in calibrated units: mutual information in bits, at most 1 per pairwise question."""

import json
import math

import numpy as np


def _gate_events(run_dir):
    events = [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()]
    phase = {e["index"]: e["phase"] for e in events if e["type"] == "rollout"}
    return [e for e in events if e["type"] in ("query", "no_query") and e.get("info_gain") is not None], phase


def test_mutual_information_gate_is_in_bits_and_its_threshold_sets_how_often_it_asks(short, run, tmp_path):
    asked = {}
    # the thresholds were set for the plain evidence: with the default lengthscale prior the toy task's 30 learning
    # rollouts all carry less than 0.02 bits, and neither threshold asks
    short.setdefault("outcome_model", {})["lengthscale_prior"] = "none"
    for threshold in (0.02, 0.2):
        short["active"] = {"criterion": "mutual-information", "threshold": threshold}
        out = tmp_path / f"t{threshold}"
        run(short, out)
        gates, _ = _gate_events(out)
        gains = np.array([e["info_gain"] for e in gates])
        assert len(gains) > 0 and np.all((gains >= 0) & (gains <= 1)), "bits of one binary answer lie in [0, 1]"
        asked_now = [e for e in gates if e["type"] == "query"]
        assert all(e["info_gain"] > threshold for e in asked_now)
        assert all(e["info_gain"] <= threshold for e in gates if e["type"] == "no_query")
        asked[threshold] = json.loads((out / "summary.json").read_text())["learning_queries"]
    assert asked[0.02] > asked[0.2]


def test_mutual_information_is_the_bald_value_over_ln_2(short, run, tmp_path):
    short["active"] = {"criterion": "mutual-information", "threshold": 0.0}
    run(short, tmp_path / "bits")
    short["active"] = {"criterion": "bald", "threshold": 0.0}
    run(short, tmp_path / "nats")
    bits = [e["info_gain"] for e in _gate_events(tmp_path / "bits")[0]]
    nats = [e["info_gain"] for e in _gate_events(tmp_path / "nats")[0]]
    assert len(bits) == len(nats) > 0
    np.testing.assert_allclose(np.array(bits) * math.log(2), nats, rtol=1e-12)


def test_evaluations_report_how_the_reward_model_ranks_the_rollouts_it_has_seen(short, run, tmp_path):
    run(short, tmp_path / "c")
    events = [json.loads(line) for line in (tmp_path / "c" / "events.jsonl").read_text().splitlines()]
    evals = [e for e in events if e["type"] == "evaluation"]
    values = [e["reward_model_concordance"] for e in evals] + [e["recent_reward_model_concordance"] for e in evals]
    assert evals and all(0.0 <= v <= 1.0 for v in values)
    assert evals[-1]["reward_model_concordance"] > 0.6, "answered comparisons rank rollouts better than a coin"
    header = (tmp_path / "c" / "metrics.csv").read_text().splitlines()[0]
    assert "reward_model_concordance" in header.split(",")


# ------------------------------------------------------------------------------------------ optional limits --
def _learning_gate_events(run_dir):
    """(query and no_query events about learning rollouts, in order; rollout index of each event's new item)."""
    events = [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()]
    phase = {e["index"]: e["phase"] for e in events if e["type"] == "rollout"}
    item_rollout, out = [], []
    for e in events:
        if e["type"] == "rollout" and e["valid"]:
            item_rollout.append(e["index"])
        elif e["type"] == "query" and phase[e["first"]] == "learn":
            out.append((e, e["first"]))
        elif e["type"] == "no_query" and phase[item_rollout[e["item"]]] == "learn":
            out.append((e, item_rollout[e["item"]]))
    return out


def _learning_questions(run_dir):
    return json.loads((run_dir / "summary.json").read_text())["learning_queries"]


def test_max_rollouts_between_keeps_asking_when_the_threshold_never_does(short, run, tmp_path):
    short["active"] = {"criterion": "mutual-information", "threshold": 0.999}
    run(short, tmp_path / "plain")
    assert _learning_questions(tmp_path / "plain") == 0
    short["active"]["max_rollouts_between"] = 4
    run(short, tmp_path / "alive")
    gates = _learning_gate_events(tmp_path / "alive")
    asked = [index for e, index in gates if e["type"] == "query"]
    assert _learning_questions(tmp_path / "alive") >= short["rollouts"] // 4
    assert all(e["reason"] == "max_gap" and e["info_gain"] <= 0.999 for e, _ in gates if e["type"] == "query")
    assert {e["reason"] for e, _ in gates if e["type"] == "no_query"} == {"below_threshold"}
    first_learning = short["init"]["rollouts"] * 2
    assert np.all(np.diff([first_learning - 1, *asked]) == 4)  # one question in every 4 rollouts, not more


def test_min_rollouts_between_spaces_the_questions(short, run, tmp_path):
    run(short, tmp_path / "plain")  # criterion "always": every learning rollout is asked about
    assert _learning_questions(tmp_path / "plain") == short["rollouts"]
    short["active"] = {"criterion": "always", "min_rollouts_between": 4}
    run(short, tmp_path / "spaced")
    gates = _learning_gate_events(tmp_path / "spaced")
    asked = [index for e, index in gates if e["type"] == "query"]
    assert np.all(np.diff(asked) >= 4) and len(asked) == short["rollouts"] // 4
    assert {e["reason"] for e, _ in gates if e["type"] == "no_query"} == {"min_gap"}
    assert {e["reason"] for e, _ in gates if e["type"] == "query"} == {"always"}


def test_budget_caps_the_learning_phase_questions(short, run, tmp_path):
    for budget in (0, 5):
        short["active"] = {"criterion": "always", "budget": budget}
        out = tmp_path / f"b{budget}"
        run(short, out)
        gates = _learning_gate_events(out)
        assert _learning_questions(out) == budget
        assert [e["type"] for e, _ in gates] == ["query"] * budget + ["no_query"] * (short["rollouts"] - budget)
        assert {e["reason"] for e, _ in gates[budget:]} == {"budget"}
        summary = json.loads((out / "summary.json").read_text())
        assert summary["init_queries"] == 2 * short["init"]["rollouts"] - 1  # the initial questions are not limited


def test_budget_beats_a_forced_question(short, run, tmp_path):
    short["active"] = {"criterion": "mutual-information", "threshold": 0.999, "max_rollouts_between": 2, "budget": 3}
    run(short, tmp_path / "run")
    assert _learning_questions(tmp_path / "run") == 3


def test_stop_when_stable_stops_asking_and_forced_questions_keep_checking(short, run, tmp_path):
    short["rollouts"] = 40
    stable = {"window": 5, "tau": 0.6, "checks": 2}
    short["active"] = {"criterion": "always", "stop_when_stable": stable}
    run(short, tmp_path / "stable")
    gates = _learning_gate_events(tmp_path / "stable")
    kinds = [e["type"] for e, _ in gates]
    asked = _learning_questions(tmp_path / "stable")
    assert stable["checks"] + 1 <= asked < short["rollouts"]  # a window, then `checks` stable checks at least
    assert kinds == ["query"] * asked + ["no_query"] * (short["rollouts"] - asked)  # for good, without a max gap
    assert {e["reason"] for e, _ in gates[asked:]} == {"stable"}
    short["active"]["max_rollouts_between"] = 3
    run(short, tmp_path / "alive")
    gates = _learning_gate_events(tmp_path / "alive")
    reasons = [e["reason"] for e, _ in gates]
    assert "stable" in reasons and "max_gap" in reasons
    assert _learning_questions(tmp_path / "alive") > asked
