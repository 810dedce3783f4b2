"""One writer per run: a second run or resume of a live directory is refused at once, naming the holder; workers
end with their parent; a worker left running keeps its trial locked."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from fault_helpers import results, resume, run, tiny_config

from prefgrasp_core.cli import main
from prefgrasp_core.errors import RunDirectoryError, RunLocked
from prefgrasp_core.runs.checksums import scan_log
from prefgrasp_core.runs.lock import RUN_LOCK, TRIAL_LOCK, DirectoryLock

HERE = Path(__file__).resolve().parent


def _holder(directory: Path, name: str) -> subprocess.Popen:
    """Another process that holds lock ``name`` of ``directory`` until it is killed."""
    code = textwrap.dedent(f"""
        import sys, time
        from prefgrasp_core.runs.lock import DirectoryLock
        DirectoryLock({str(directory)!r}, {name!r}).acquire()
        print("locked", flush=True)
        time.sleep(120)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
    return proc


def test_a_lock_is_exclusive_and_names_its_holder(tmp_path):
    with DirectoryLock(tmp_path, RUN_LOCK):
        with pytest.raises(RunLocked, match=rf"process {os.getpid()}.* is writing this run; wait for it"):
            DirectoryLock(tmp_path, RUN_LOCK).acquire()
    DirectoryLock(tmp_path, RUN_LOCK).acquire().release()  # free again once released


def test_a_second_run_into_a_live_directory_is_refused_naming_the_pid(tmp_path):
    out = tmp_path / "run"
    holder = _holder(out, RUN_LOCK)
    try:
        t0 = time.perf_counter()
        with pytest.raises(RunLocked, match=rf"process {holder.pid}"):
            run(tiny_config(), out)
        assert time.perf_counter() - t0 < 1.0
    finally:
        holder.kill()
        holder.wait()
    assert [p.name for p in out.iterdir()] == [RUN_LOCK]  # nothing was written
    run(tiny_config(rollouts=2, evaluation={"every": 2, "contexts": 2}), out)  # the lock died with its holder
    with pytest.raises(RunDirectoryError, match="is not empty"):  # a finished run is not run into again
        run(tiny_config(), out)


def test_resume_of_a_live_run_is_refused_within_a_second_and_the_run_is_not_disturbed(tmp_path, capsys):
    out = tmp_path / "live"
    cfg = tiny_config(rollouts=40)
    code = textwrap.dedent(f"""
        import sys; sys.path.insert(0, {str(HERE)!r})
        from fault_helpers import run
        run({cfg!r}, {str(out)!r})
    """)
    live = subprocess.Popen([sys.executable, "-c", code])
    try:
        deadline = time.time() + 120
        while not (out / "events.jsonl").exists() or (out / "events.jsonl").stat().st_size < 2000:
            assert time.time() < deadline and live.poll() is None, "the run did not start"
            time.sleep(0.05)
        before = (out / "events.jsonl").stat().st_size
        t0 = time.perf_counter()
        code_ = main(["resume", str(out), "--quiet"])
        took = time.perf_counter() - t0
        err = capsys.readouterr().err
        assert code_ == 3 and took < 1.0, (code_, took)
        assert f"process {live.pid}" in err and "is in use" in err and len(err.strip().splitlines()) == 1
        assert main(["status", str(out)]) == 0
        assert f"running (process {live.pid}" in capsys.readouterr().out
    finally:
        assert live.wait(timeout=300) == 0
    assert (out / "events.jsonl").stat().st_size > before
    events = scan_log(out / "events.jsonl").events  # whole, each event once
    assert [e["seq"] for e in events] == list(range(len(events))) and events[-1]["type"] == "end"
    reference = tmp_path / "reference"
    run(cfg, reference)
    assert results(out) == results(reference)


def test_a_worker_left_running_keeps_its_trial_locked(tmp_path):
    """A worker of a killed parent that was still writing its trial: the resume is refused, naming the worker."""
    out = tmp_path / "run"
    cfg = tiny_config(trials=2, rollouts=4, evaluation={"every": 2, "contexts": 2})
    run(cfg, out)
    trial = out / "variants" / "default" / "trial-1"
    (trial / "summary.json").unlink()
    holder = _holder(trial, TRIAL_LOCK)
    try:
        with pytest.raises(RunLocked, match=rf"process {holder.pid}.* is writing this trial"):
            resume(out)
    finally:
        holder.kill()
        holder.wait()


def test_workers_end_with_their_parent(tmp_path):
    """kill -9 of the process that owns the pool: its workers die with it (no one is left writing a trial)."""
    code = textwrap.dedent(f"""
        import sys; sys.path.insert(0, {str(HERE)!r})
        from fault_helpers import sleeping_job
        from prefgrasp_core.components.executors import LocalExecutor
        if __name__ == "__main__":
            LocalExecutor().map(sleeping_job, [({str(tmp_path)!r}, 0), ({str(tmp_path)!r}, 1)], workers=2)
    """)
    script = tmp_path / "parent.py"
    script.write_text(code)
    parent = subprocess.Popen([sys.executable, str(script)])
    deadline = time.time() + 120
    while len(list(tmp_path.glob("worker-*"))) < 2:
        assert time.time() < deadline and parent.poll() is None, "the workers did not start"
        time.sleep(0.05)
    pids = [int(p.read_text()) for p in tmp_path.glob("worker-*")]
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 5
    alive = pids
    while alive and time.time() < deadline:
        alive = [pid for pid in pids if _alive(pid)]
        time.sleep(0.05)
    assert not alive, f"workers {alive} outlived their parent"


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"
