"""``status.json`` of a run directory, and what ``prefgrasp status DIR`` reports from it.

``run`` and ``resume`` write ``{"state": "running", "pid", "command", "started"}`` once they hold the run's lock,
and ``finished``, ``failed`` (with the exception's type and text) or ``killed`` (interrupted) when they end. A run
killed with ``kill -9`` cannot write anything: it is the one whose status still says ``running`` while nobody holds
its lock (:mod:`.lock`) — so the four states are told apart without trusting a file that a dead process left.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import PrefGraspError, RunDirectoryError
from .checksums import scan_log
from .directory import write_json
from .lock import RUN_LOCK, is_locked, lock_holder

__all__ = ["STATUS_FILE", "write_status", "read_status", "describe_run", "STATES"]

STATUS_FILE = "status.json"
STATES = ("running", "finished", "failed", "killed")


def write_status(run_dir: Path, state: str, **fields: Any) -> None:
    """Record ``state`` (one of :data:`STATES`) of the run in ``run_dir`` (best effort on a failing disk: the
    caller's own error is the one to report)."""
    previous = _load(run_dir) or {}
    status = {
        "state": state,
        "pid": os.getpid(),
        "command": " ".join(sys.argv[:3]),
        "started": previous.get("started") if state != "running" else time.time(),
        "updated": time.time(),
        **fields,
    }
    try:
        write_json(run_dir / STATUS_FILE, status)
    except OSError:
        if state == "running":
            raise


def _load(run_dir: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((run_dir / STATUS_FILE).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def read_status(run_dir: str | Path) -> dict[str, Any]:
    """The run's status with ``state`` as it is now: a recorded ``running`` whose lock nobody holds is
    ``killed`` (``"how": "the process died without a word (kill -9, power loss)"``)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunDirectoryError(f"{run_dir} is not a directory; give the directory of a run")
    status = _load(run_dir)
    live = is_locked(run_dir, RUN_LOCK)
    if status is None:  # a run of an older prefgrasp, or one that never started
        if live:
            return {"state": "running", "holder": lock_holder(run_dir / RUN_LOCK)}
        if (run_dir / "summary.json").exists():
            return {"state": "finished"}
        if not (run_dir / "config.toml").exists():
            raise RunDirectoryError(f"{run_dir} has no config.toml; it is not a prefgrasp run directory")
        return {"state": "killed", "how": "no status.json (an older prefgrasp, or killed before it wrote one)"}
    if status.get("state") == "running" and not live:
        status = {**status, "state": "killed", "how": "the process died without a word (kill -9, power loss)"}
    return status


def _trial_lines(run_dir: Path) -> list[str]:
    lines = []
    for log in sorted(run_dir.rglob("events.jsonl")):
        name = str(log.parent.relative_to(run_dir)) if log.parent != run_dir else "trial"
        try:
            events = scan_log(log).events
        except PrefGraspError as exc:
            lines.append(f"  {name}: damaged: {exc}")
            continue
        rollouts = sum(e.get("type") == "rollout" and e.get("phase") == "learn" for e in events)
        answers = sum(e.get("type") == "answer" for e in events)
        last = events[-1]["type"] if events else "nothing logged"
        done = "finished" if last == "end" else f"last event {last!r}"
        failure = f": {events[-1].get('error')}: {events[-1].get('message')}" if last == "failed" else ""
        lines.append(f"  {name}: {rollouts} learning rollouts, {answers} answers, {done}{failure}")
    return lines


def describe_run(run_dir: str | Path) -> tuple[str, list[str]]:
    """(state, report lines) for ``prefgrasp status``."""
    run_dir = Path(run_dir)
    status = read_status(run_dir)
    state = status["state"]
    head = f"{run_dir}: {state}"
    if state == "running":
        head += f" ({status.get('holder') or lock_holder(run_dir / RUN_LOCK) or 'pid ' + str(status.get('pid'))})"
    elif state == "failed":
        head += f": {status.get('error')}: {status.get('message')}"
    elif state == "killed":
        head += f" ({status.get('how', 'interrupted')})"
    lines = [head, *_trial_lines(run_dir)]
    if state in ("failed", "killed"):
        lines.append(f"continue with `prefgrasp resume {run_dir}`")
    return state, lines
