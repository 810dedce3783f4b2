"""Damage to a run's event log or config: found with its line number (or field) and what to do, or cut off and
resumed identically."""

from __future__ import annotations

import json
import re

import pytest
from fault_helpers import killed_copy, lines_of, results, resume, run, tiny_config

from prefgrasp_core.errors import RunDirectoryError, RunLogDamaged
from prefgrasp_core.runs.events import EventLog, read_events


def _answer_line(lines: list[str]) -> int:
    return next(i for i, line in enumerate(lines) if '"type": "answer"' in line)


def _write(run_dir, lines):
    (run_dir / "events.jsonl").write_text("".join(lines))
    (run_dir / "summary.json").unlink(missing_ok=True)


def test_an_edited_answer_that_is_still_valid_json_is_found(copy_of):
    d = copy_of()
    lines = lines_of(d)
    i = _answer_line(lines)
    answer = json.loads(lines[i])["answer"]
    other = "second" if answer != "second" else "first"
    lines[i] = lines[i].replace(f'"answer": "{answer}"', f'"answer": "{other}"')
    _write(d, lines)
    with pytest.raises(RunLogDamaged, match=rf"line {i + 1}: its checksum does not match \(the line was edited\)"):
        resume(d)


@pytest.mark.parametrize(
    ("damage", "found"),
    [
        ("delete", r"line {n}: event {seq} is missing before it \(a deleted or moved line"),
        ("duplicate", r"line {n}: it repeats event {prev}"),
        ("swap", r"line {n}: event {seq} is missing before it"),
    ],
)
def test_a_deleted_duplicated_or_reordered_line_is_found_with_its_number(copy_of, damage, found):
    d = copy_of()
    lines = lines_of(d)
    i = _answer_line(lines)
    if damage == "delete":
        del lines[i]
    elif damage == "duplicate":
        lines.insert(i, lines[i])
        i += 1
    else:
        lines[i], lines[i + 1] = lines[i + 1], lines[i]
    _write(d, lines)
    pattern = found.format(n=i + 1, seq=i, prev=i - 1)
    with pytest.raises(RunLogDamaged, match=pattern) as caught:
        resume(d)
    assert f"head -n {i} " in str(caught.value) and "prefgrasp resume" in str(caught.value)  # what to do


def test_a_line_stripped_of_its_checksum_after_checked_ones_is_found(copy_of):
    d = copy_of()
    lines = lines_of(d)
    lines[5] = re.sub(r', "chk": "[0-9a-f]{16}"\}', "}", lines[5])
    _write(d, lines)
    with pytest.raises(RunLogDamaged, match="line 6: its checksum is missing"):
        read_events(d / "events.jsonl")


def test_a_garbage_last_line_is_cut_off_and_a_second_kill_after_it_still_resumes(finished, tmp_path):
    keep = len(lines_of(finished)) // 2
    d = killed_copy(finished, tmp_path / "garbage", keep)
    with (d / "events.jsonl").open("a") as fh:
        fh.write("\x00\x00garbage left by a crash\n")
    log = EventLog(d / "events.jsonl", resume=True)  # what a resume does first: the garbage is cut off ...
    log.close()
    assert (d / "events.jsonl").read_text() == "".join(lines_of(finished)[:keep])
    with (d / "events.jsonl").open("a") as fh:  # ... so that a resume killed after appending leaves no bad middle
        fh.write(lines_of(finished)[keep] + '{"seq": 99, "ty')
    resume(d)
    assert results(d) == results(finished)


def test_an_old_log_without_checksums_resumes_unverified_with_a_warning(finished, tmp_path, capsys):
    keep = len(lines_of(finished)) // 2
    d = killed_copy(finished, tmp_path / "old", keep)
    old = [re.sub(r', "chk": "[0-9a-f]{16}"\}', "}", line) for line in lines_of(d)]
    old = [line.replace(', "resolved": ', ', "dropped": ') for line in old]  # an older start event
    (d / "events.jsonl").write_text("".join(old))
    resume(d)
    assert f"lines 1-{keep} carry no checksums" in capsys.readouterr().err
    assert results(d)[1] == results(finished)[1]
    assert [e["type"] for e in read_events(d / "events.jsonl")] == [e["type"] for e in results(finished)[0]]
    assert '"chk"' in lines_of(d)[-1]  # what the resume wrote is checked from now on


def test_a_finished_run_whose_log_was_damaged_is_not_reported_finished(copy_of):
    d = copy_of()
    lines = lines_of(d)
    (d / "events.jsonl").write_text("".join(lines[:-1]))  # the end event gone; summary.json stays
    with pytest.raises(RunLogDamaged, match="does not end with the trial's 'end' event"):
        resume(d)
    lines.insert(3, lines[3])
    (d / "events.jsonl").write_text("".join(lines))
    with pytest.raises(RunLogDamaged, match="line 5: it repeats event 3"):
        resume(d)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("contexts = 4", "contexts = 5"), "evaluation.contexts"),
        (("rollouts = 12", "rollouts = 14"), "rollouts"),
        (('criterion = "always"', 'criterion = "laplace-kl"'), "active.criterion"),
        (('[task]\ntype = "toy"', '[task]\ntype = "toy"\neffort_cost = 0.25'), "task.effort_cost"),  # was default
    ],
)
def test_a_changed_config_field_is_refused_by_name(finished, tmp_path, edit, field):
    d = killed_copy(finished, tmp_path / "edited", len(lines_of(finished)) // 2)
    config = (d / "config.toml").read_text()
    assert edit[0] in config
    (d / "config.toml").write_text(config.replace(*edit))
    with pytest.raises(RunLogDamaged, match=rf"config changed since the run started \({re.escape(field)}: ") as caught:
        resume(d)
    assert f"--allow-change {field}" in str(caught.value) and "cannot be resumed" in str(caught.value)


def test_allow_change_rollouts_extends_a_finished_run_like_a_longer_run(copy_of, tmp_path):
    d = copy_of()
    config = (d / "config.toml").read_text()
    (d / "config.toml").write_text(config.replace("rollouts = 12", "rollouts = 18"))
    resume(d, allow_change=["rollouts"])
    longer = tmp_path / "longer"
    run(tiny_config(rollouts=18), longer)
    (extended, summary), (expected, expected_summary) = results(d), results(longer)
    assert extended[1:] == expected[1:] and summary == expected_summary  # the start event keeps the old config
    resume(d)  # accepted once, recorded: a later resume is not refused
    (d / "config.toml").write_text(config.replace("rollouts = 12", "rollouts = 21"))
    resume(d, allow_change=["rollouts"])  # 18 -> 21: its last evaluation is at 21, not at 6 x 4
    (d / "config.toml").write_text(config.replace("rollouts = 12", "rollouts = 24"))
    with pytest.raises(RunDirectoryError, match="multiple of evaluation.every"):  # so 21 -> 24 would not replay
        resume(d, allow_change=["rollouts"])


def test_a_failed_attempt_is_recorded_then_resumed_from_before_it(finished, tmp_path, monkeypatch):
    from prefgrasp_core.runs.status import describe_run
    from prefgrasp_core.testing import toy

    calls = {"n": 0}
    original = toy.ToyTask.execute

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 15:
            raise RuntimeError("the simulator crashed")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(toy.ToyTask, "execute", failing)
    d = tmp_path / "failing"
    with pytest.raises(RuntimeError, match="the simulator crashed"):
        run(tiny_config(), d)
    last = read_events(d / "events.jsonl")[-1]
    assert last["type"] == "failed" and last["message"] == "the simulator crashed"
    status = json.loads((d / "status.json").read_text())
    assert status["state"] == "failed" and status["message"] == "the simulator crashed"
    state, report = describe_run(d)
    assert state == "failed" and "RuntimeError: the simulator crashed" in report[0]
    monkeypatch.setattr(toy.ToyTask, "execute", original)
    resume(d)
    assert results(d) == results(finished)
    assert json.loads((d / "status.json").read_text())["state"] == "finished"
