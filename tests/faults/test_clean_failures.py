"""Operating-system errors and unreadable inputs end ``prefgrasp`` with one line saying what to do, and an exit
status per kind; a failure leaves a ``failed`` status that ``prefgrasp status`` tells from a kill."""

from __future__ import annotations

import errno
import json
import time

import pytest
from fault_helpers import TINY, tiny_config

from prefgrasp_core import cli
from prefgrasp_core.config import dump_toml
from prefgrasp_core.testing import toy


@pytest.fixture
def toy_cli(prefgrasp_use_registry, tmp_path):
    """``toy_cli(*args, **config changes)``: (exit status, stderr) of ``prefgrasp run CONFIG *args``."""
    prefgrasp_use_registry(toy)

    def call(*args, capsys=None, **changes):
        config = tmp_path / "tiny.toml"
        config.write_text(dump_toml(tiny_config(**changes)))
        return cli.main(["run", str(config), "--quiet", *args])

    return call


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


def test_out_pointing_at_a_file(toy_cli, tmp_path, capsys):
    (tmp_path / "a-file").write_text("")
    assert toy_cli("--out", str(tmp_path / "a-file")) == 8
    line = _one_line(capsys.readouterr().err)
    assert "a file is in the way of a directory" in line and "give a directory path" in line


def test_out_below_a_file(toy_cli, tmp_path, capsys):
    (tmp_path / "a-file").write_text("")
    assert toy_cli("--out", str(tmp_path / "a-file" / "run")) == 8
    assert "is a file, not a directory" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", None])
def test_a_binary_file_or_a_directory_as_the_config(tmp_path, capsys, content):
    path = tmp_path / "config.toml"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    assert cli.main(["run", str(path), "--out", str(tmp_path / "run")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert ("is a directory" if content is None else "is not a text file") in line and "TOML file" in line
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("code", "exit_status", "said"),
    [
        (errno.ENOSPC, 6, "disk full"),
        (errno.EACCES, 7, "permission denied"),
        (errno.EROFS, 7, "read-only file system"),
    ],
)
def test_an_os_error_mid_run_is_one_line_a_failed_status_and_resumable(
    toy_cli, tmp_path, capsys, monkeypatch, code, exit_status, said
):
    from prefgrasp_core.runs import events
    from prefgrasp_core.runs.status import describe_run

    original = events.EventLog.append
    count = {"n": 0}

    def append(self, type, sync=False, **fields):
        count["n"] += 1
        if count["n"] == 20:
            raise OSError(code, __import__("os").strerror(code), str(self.path))
        return original(self, type, sync=sync, **fields)

    monkeypatch.setattr(events.EventLog, "append", append)
    out = tmp_path / "run"
    assert toy_cli("--out", str(out)) == exit_status
    line = _one_line(capsys.readouterr().err)
    assert said in line and str(out / "events.jsonl") in line and f"`prefgrasp resume {out}`" in line
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "failed" and status["error"] in ("OSError", "PermissionError")
    assert describe_run(out)[0] == "failed"
    monkeypatch.setattr(events.EventLog, "append", original)
    assert cli.main(["resume", str(out), "--quiet"]) == 0
    assert json.loads((out / "status.json").read_text())["state"] == "finished"


def test_a_read_only_directory_at_the_start(toy_cli, tmp_path, capsys, monkeypatch):
    """(Simulated: the tests may run as root, who may write anywhere.)"""
    from prefgrasp_core.runs import lock

    def refuse(path, *args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system", str(path))

    monkeypatch.setattr(lock.os, "open", refuse)
    assert toy_cli("--out", str(tmp_path / "run")) == 7
    line = _one_line(capsys.readouterr().err)
    assert "read-only file system" in line and "writable file system" in line and "resume" not in line


@pytest.mark.parametrize(
    ("changes", "field"),
    [({"rollouts": 10**12}, "rollouts"), ({"evaluation": {"every": 5, "contexts": 10**9}}, "evaluation.contexts")],
)
def test_a_size_that_cannot_fit_is_refused_before_the_run_starts(toy_cli, tmp_path, capsys, changes, field):
    t0 = time.perf_counter()
    assert toy_cli("--out", str(tmp_path / "run"), **changes) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"error: {field} = ") and "is too large" in line and f"lower {field}" in line
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "run").exists()


def test_the_memory_estimate_lets_ordinary_runs_through():
    from prefgrasp_core.config import parse_config
    from prefgrasp_core.runs.sizes import check_run_size, estimated_bytes

    cfg = parse_config({**TINY, "rollouts": 2000, "init": {"type": "random", "rollouts": 50}})
    assert estimated_bytes(cfg)["rollouts"] == 2 * 8 * 2050**2
    check_run_size(cfg, available=2 * 8 * 2050**2 + 256 * 4)
    with pytest.raises(Exception, match="rollouts = 2000 is too large"):
        check_run_size(cfg, available=2 * 8 * 2050**2)


def test_status_tells_running_finished_failed_and_killed_apart(tmp_path, capsys):
    from prefgrasp_core.runs.lock import RUN_LOCK, DirectoryLock
    from prefgrasp_core.runs.status import describe_run, write_status

    d = tmp_path / "run"
    d.mkdir()
    (d / "config.toml").write_text("")
    with DirectoryLock(d, RUN_LOCK):
        write_status(d, "running")
        assert describe_run(d)[0] == "running"
    assert describe_run(d)[0] == "killed"  # "running" on record, but nobody holds the lock: kill -9
    assert "kill -9" in describe_run(d)[1][0] and "prefgrasp resume" in describe_run(d)[1][-1]
    write_status(d, "failed", error="ValueError", message="bad outcome")
    assert describe_run(d)[1][0].endswith("failed: ValueError: bad outcome")
    write_status(d, "finished")
    assert cli.main(["status", str(d)]) == 0 and capsys.readouterr().out.startswith(f"{d}: finished")
