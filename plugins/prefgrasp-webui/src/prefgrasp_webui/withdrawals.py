"""Withdrawn answers on disk: an undo is written (and fsynced) to ``RUN_DIR/withdrawn.jsonl`` before the page is
told it worked, so that a run stopped before the learner logged the ``retraction`` still withdraws the answer
when it is resumed (the learner takes it, logs it and asks the rollouts again, as without the stop)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from prefgrasp_core.runs.events import read_events

__all__ = ["WITHDRAWN_FILE", "record_withdrawal", "pending_withdrawals"]

WITHDRAWN_FILE = "withdrawn.jsonl"


def record_withdrawal(run_dir: Path, query_id: int) -> None:
    """Append ``query_id`` to the run's withdrawals, durably."""
    with (Path(run_dir) / WITHDRAWN_FILE).open("a", encoding="utf-8") as fh:
        fh.write(json.dumps({"query": int(query_id)}) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def pending_withdrawals(run_dir: Path) -> list[int]:
    """Question ids withdrawn on the page whose answer is logged but whose ``retraction`` is not (in the order
    withdrawn). A torn last line (a stop while writing it) is no withdrawal: the page had not been told."""
    path = Path(run_dir) / WITHDRAWN_FILE
    if not path.exists():
        return []
    withdrawn: list[int] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            withdrawn.append(int(json.loads(line)["query"]))
        except (ValueError, KeyError, TypeError):
            continue
    log = Path(run_dir) / "events.jsonl"
    events = read_events(log) if log.exists() else []
    answered = {int(e["query"]) for e in events if e.get("type") == "answer"}
    retracted = {int(e["query"]) for e in events if e.get("type") == "retraction"}
    return [q for q in dict.fromkeys(withdrawn) if q in answered and q not in retracted]
