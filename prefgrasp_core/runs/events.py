"""The append-only event log ``events.jsonl``, replayed for ``prefgrasp resume`` (:mod:`.replay`).

Every event is one JSON line with a sequence number ``seq`` (its 0-based line number), a ``type``, a wall-clock
``time`` and, last, a checksum ``chk`` chained to the line before (:mod:`.checksums`): a line edited, deleted,
duplicated or reordered after it was written is found, with its line number, before anything is replayed. Lines are
flushed as written; an event written with ``sync=True`` (every preference answer) is also fsynced before the call
returns, so an answer is on disk before the next question is asked.

Resume is event-sourced: the learner is re-run from the start with the same seed, and every rollout outcome and
every answer already in the log is *taken from the log* instead of being executed or asked again. Events the replay
emits with a ``seq`` already on disk are checked against the log (same type) and not written twice. Why replay
instead of restoring a snapshot: the learner's state includes warm-started Newton solutions, optimiser restarts and
several random streams; re-deriving it from the log reproduces an uninterrupted run bit for bit, while the expensive
data — rollouts and human answers — are never produced twice.

A torn last line (a kill mid-write: no newline) or a last line that is not JSON (garbage left by a crash) is cut off
before anything is appended, so that a later resume never finds it in the middle. A trailing ``failed`` event (the
record of an attempt that ended in an error) is cut off too: the resumed run continues from before it.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import RunDirectoryError
from .checksums import LogScan, scan_log, seal
from .serialize import to_jsonable

__all__ = ["EventLog", "read_events", "scan_log"]


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """All complete events of a log, checked (:func:`~.checksums.scan_log`); a torn or garbage last line is
    ignored, any other damage raises :class:`~prefgrasp_core.errors.RunLogDamaged`."""
    return scan_log(path).events


def _warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


class EventLog:
    """Append-only, checksummed JSON-lines log with replay of an existing prefix."""

    def __init__(self, path: str | Path, resume: bool = False):
        self.path = Path(path)
        if not resume and self.path.exists() and self.path.stat().st_size > 0:
            raise RunDirectoryError(f"{self.path} already exists; use `prefgrasp resume {self.path.parent}`")
        scan = scan_log(self.path) if resume else LogScan.empty()
        self.previous_failure: dict[str, Any] | None = None
        if resume:
            scan = self._cut_tail(scan)
        self.logged: list[dict[str, Any]] = scan.events
        self._chain = scan.chain
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("a", encoding="utf-8")
        self.seq = 0
        self.rollouts = {e["index"]: e for e in self.logged if e.get("type") == "rollout"}
        self.answers = {e["query"]: e for e in self.logged if e.get("type") == "answer"}

    def _cut_tail(self, scan: LogScan) -> LogScan:
        """Cut off a torn or garbage last line and a trailing ``failed`` event before anything is appended."""
        if scan.unverified:
            _warn(
                f"{self.path}: lines 1-{scan.unverified} carry no checksums (written before prefgrasp checked its "
                "logs); they are replayed unverified"
            )
        if scan.events and scan.events[-1].get("type") == "failed":
            self.previous_failure = scan.events[-1]
            scan = scan.without_last()
        if scan.tail is not None or scan.size != scan.good_bytes:
            if scan.tail is not None:
                _warn(f"{self.path}: {scan.tail}; cut off before resuming")
            with self.path.open("r+b") as fh:
                fh.truncate(scan.good_bytes)
                fh.flush()
                os.fsync(fh.fileno())
        return scan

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
        line, self._chain = seal(self._chain, json.dumps(event, allow_nan=False))
        self._fh.write(line + "\n")
        self._fh.flush()
        if sync:
            os.fsync(self._fh.fileno())
        self.seq += 1
        return event

    def record_failure(self, exc: BaseException) -> None:
        """Append a ``failed`` event (the exception's type and text) at the end of the file, fsynced: what tells a
        crash from a kill. Best effort — a log that cannot be written (disk full) keeps the original error."""
        if self._fh.closed:
            return
        self.seq = max(self.seq, len(self.logged))  # a failure during replay is recorded after the logged events
        self.logged = self.logged[: self.seq]
        try:
            self.append("failed", sync=True, error=type(exc).__name__, message=str(exc))
        except (OSError, ValueError):
            pass

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
