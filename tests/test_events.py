import json

import numpy as np
import pytest

from prefgrasp_core.errors import RunDirectoryError
from prefgrasp_core.runs.events import EventLog, read_events


def test_append_and_read(tmp_path):
    log = EventLog(tmp_path / "events.jsonl")
    log.append("a", x=1.5)
    log.append("answer", query=0, answer="first", sync=True)
    log.close()
    ev = read_events(tmp_path / "events.jsonl")
    assert [e["type"] for e in ev] == ["a", "answer"] and ev[0]["x"] == 1.5 and ev[1]["seq"] == 1


def test_torn_last_line_is_dropped_and_truncated(tmp_path):
    p = tmp_path / "events.jsonl"
    log = EventLog(p)
    log.append("a")
    log.append("b")
    log.close()
    with p.open("a") as fh:
        fh.write('{"seq": 2, "type": "rollo')
    assert [e["type"] for e in read_events(p)] == ["a", "b"]
    log = EventLog(p, resume=True)
    assert log.replaying
    log.append("a")
    log.append("b")
    assert not log.replaying
    log.append("c")
    log.close()
    assert [e["type"] for e in read_events(p)] == ["a", "b", "c"]
    assert all(json.loads(line) for line in p.read_text().splitlines())


def test_replay_divergence_is_refused(tmp_path):
    p = tmp_path / "events.jsonl"
    log = EventLog(p)
    log.append("rollout", index=0)
    log.close()
    log = EventLog(p, resume=True)
    with pytest.raises(RunDirectoryError):
        log.append("query")


def test_new_log_refuses_existing_file(tmp_path):
    p = tmp_path / "events.jsonl"
    EventLog(p).append("a")
    with pytest.raises(RunDirectoryError, match="resume"):
        EventLog(p)


def test_corrupt_middle_line(tmp_path):
    p = tmp_path / "events.jsonl"
    p.write_text('{"seq": 0, "type": "a"}\nnot json\n{"seq": 2, "type": "b"}\n')
    with pytest.raises(RunDirectoryError, match="line 2"):
        read_events(p)


def test_non_finite_values_are_strict_json(tmp_path):
    log = EventLog(tmp_path / "e.jsonl")
    log.append("rollout", outcome=[float("nan"), 1.0])
    log.close()
    assert read_events(tmp_path / "e.jsonl")[0]["outcome"] == ["nan", 1.0]


def _context():
    from prefgrasp_core.interfaces import GlobalContext, LocalContext

    return GlobalContext(key="g", features=np.array([0.5])), LocalContext(s=np.array([0.5]))


def test_replay_takes_logged_rollouts_and_answers(tmp_path):
    from prefgrasp_core.runs.replay import logged_answer, logged_rollout

    p = tmp_path / "events.jsonl"
    log = EventLog(p)
    log.append(
        "rollout",
        index=0,
        phase="learn",
        option=1,
        omega=np.array([0.25, -1.0]),
        outcome=np.array([np.nan, 2.0]),
        valid=False,
        true_reward=None,
        success=False,
        info={"a": 1},
    )
    log.append("answer", query=0, answer="second")
    log.close()
    log = EventLog(p, resume=True)
    ctx, local = _context()
    r = logged_rollout(log, 0, ctx, local, 1, np.array([0.25, -1.0]), "learn")
    assert r.index == 0 and r.option == 1 and not r.valid and np.isnan(r.outcome[0]) and r.outcome[1] == 2.0
    assert r.info == {"a": 1} and r.context is ctx and r.local is local
    assert logged_rollout(log, 1, ctx, local, 1, np.zeros(2), "learn") is None
    assert logged_answer(log, 0) == "second" and logged_answer(log, 1) is None
    for option, omega, phase in [(0, [0.25, -1.0], "learn"), (1, [0.25, -0.9], "learn"), (1, [0.25, -1.0], "init")]:
        with pytest.raises(RunDirectoryError, match="cannot be resumed"):
            logged_rollout(log, 0, ctx, local, option, np.array(omega), phase)
    log.close()


def test_plain_info():
    from prefgrasp_core.runs.serialize import plain_info

    info = {"a": np.float64(1.5), "b": np.arange(2), "c": (np.int64(3), np.bool_(True)), "f": len, 4: {"x": None}}
    out = plain_info(info)
    assert out == {"a": 1.5, "b": [0, 1], "c": [3, True], "4": {"x": None}}
    assert type(out["a"]) is float and type(out["c"][0]) is int
