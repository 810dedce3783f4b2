import json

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
