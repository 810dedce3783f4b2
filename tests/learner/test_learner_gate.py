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
