"""Helpers of the fault-injection tests: a tiny toy config, runs with the toy task registered, damaged copies."""

from __future__ import annotations

import copy
import json
import os
import shutil
import time
from pathlib import Path

from prefgrasp_core.experiment import resume_experiment, run_experiment
from prefgrasp_core.testing import toy

TINY = {
    "name": "faults",
    "seed": 3,
    "rollouts": 12,
    "task": {"type": "toy"},
    "init": {"type": "random", "rollouts": 4},
    "schedule": {"policy_update_every": 4, "model_update_every": 6},
    "active": {"criterion": "always"},
    "evaluation": {"every": 6, "contexts": 4},
    "checkpoint_every": 4,
}


def tiny_config(**changes) -> dict:
    return {**copy.deepcopy(TINY), **changes}


def run(cfg, out, **kw):
    return run_experiment(cfg, out=out, progress=False, plugins=[toy], **kw)


def resume(run_dir, **kw):
    return resume_experiment(run_dir, progress=False, plugins=[toy], **kw)


def lines_of(run_dir: Path) -> list[str]:
    return (run_dir / "events.jsonl").read_text().splitlines(keepends=True)


def results(run_dir: Path) -> tuple[list, dict]:
    """(every event without its clock, checksum and provenance, summary without provenance) — what "identical"
    compares: the provenance says whether the tree had uncommitted changes when the run started, which a file saved
    between two runs of a test changes."""
    from prefgrasp_core.runs.events import read_events

    dropped = {"time", "chk", "provenance"}
    events = [{k: v for k, v in e.items() if k not in dropped} for e in read_events(run_dir / "events.jsonl")]
    summary = json.loads((run_dir / "summary.json").read_text())
    summary.pop("provenance")
    return events, summary


def killed_copy(full: Path, dest: Path, keep: int) -> Path:
    """A copy of finished run ``full`` as a kill after its first ``keep`` event lines would leave it."""
    dest.mkdir()
    shutil.copy(full / "config.toml", dest / "config.toml")
    (dest / "events.jsonl").write_text("".join(lines_of(full)[:keep]))
    return dest


def sleeping_job(directory: str, i: int) -> int:
    """Write this worker's PID to ``directory/worker-<i>`` and sleep (until its parent's death ends it)."""
    Path(directory, f"worker-{i}").write_text(str(os.getpid()))
    time.sleep(120)
    return i
