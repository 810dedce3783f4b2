"""The append-only event log ``events.jsonl``, replayed for ``prefgrasp resume`` (:mod:`.replay`).

Every event is one JSON line with a sequence number ``seq``, a ``type`` and a wall-clock ``time``. Lines are
flushed as written; an event written with ``sync=True`` (every preference answer) is also fsynced before the call
returns, so an answer is on disk before the next question is asked.

Resume is event-sourced: the learner is re-run from the start with the same seed, and every rollout outcome and
every answer already in the log is *taken from the log* instead of being executed or asked again. Events the replay
emits with a ``seq`` already on disk are checked against the log (same type) and not written twice. Why replay
instead of restoring a snapshot: the learner's state includes warm-started Newton solutions, optimiser restarts and
several random streams; re-deriving it from the log reproduces an uninterrupted run bit for bit, while the expensive
data — rollouts and human answers — are never produced twice. A truncated last line (a kill mid-write) is dropped.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from ..errors import RunDirectoryError
from .serialize import to_jsonable

__all__ = ["EventLog", "read_events"]


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """All complete events of a log; a torn final line is ignored."""
    path = Path(path)
    if not path.exists():
        return []
    events = []
    with path.open("rb") as fh:
        lines = fh.read().split(b"\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError:
            if i >= len(lines) - 2:  # the last (possibly unterminated) line: a kill mid-write
                break
            raise RunDirectoryError(f"{path}: line {i + 1} is not valid JSON; the event log is corrupt") from None
    return events


class EventLog:
    """Append-only JSON-lines log with replay of an existing prefix."""

    def __init__(self, path: str | Path, resume: bool = False):
        self.path = Path(path)
        self.logged: list[dict[str, Any]] = read_events(self.path) if resume else []
        if not resume and self.path.exists() and self.path.stat().st_size > 0:
            raise RunDirectoryError(f"{self.path} already exists; use `prefgrasp resume {self.path.parent}`")
        if resume:
            self._truncate_torn_tail()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("a", encoding="utf-8")
        self.seq = 0
        self.rollouts = {e["index"]: e for e in self.logged if e.get("type") == "rollout"}
        self.answers = {e["query"]: e for e in self.logged if e.get("type") == "answer"}

    def _truncate_torn_tail(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        good = len(data) if data.endswith(b"\n") or not data else data.rfind(b"\n") + 1
        if good != len(data):
            with self.path.open("r+b") as fh:
                fh.truncate(good)

    @property
    def replaying(self) -> bool:
        return self.seq < len(self.logged)

    def append(self, type: str, sync: bool = False, **fields: Any) -> dict[str, Any]:
        event = {"seq": self.seq, "type": type, **to_jsonable(fields)}
        if self.seq < len(self.logged):
            old = self.logged[self.seq]
            if old.get("type") != type:
                raise RunDirectoryError(
                    f"{self.path}: event {self.seq} is {old.get('type')!r} in the log but the resumed run produced "
                    f"{type!r}; the run cannot be resumed with this code or config"
                )
            self.seq += 1
            return old
        event["time"] = time.time()
        self._fh.write(json.dumps(event, allow_nan=False) + "\n")
        self._fh.flush()
        if sync:
            os.fsync(self._fh.fileno())
        self.seq += 1
        return event

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
