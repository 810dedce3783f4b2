"""Chained line checksums of the event log, and the scan that checks a log before it is replayed.

Line ``n`` of ``events.jsonl`` is the event's JSON with one more key, last: ``"chk"``, the first 16 hex digits of
``sha256(chk of line n-1 + the line without its chk)`` (line 1 chains to ""). A line whose text was edited no
longer matches its own checksum; a line deleted, duplicated or moved breaks the chain at the next line, and its
``seq`` (the event's 0-based line number) says which of the three happened. The log stays one readable JSON object
per line; the checksum covers the exact bytes written, so it does not depend on how JSON is re-serialised.

Logs written before checksums existed (no ``chk`` on their first lines) are accepted, unverified, with a warning:
their rollouts and queries are still checked against the re-run by the replay (:mod:`.replay`), and refusing them
would strand every run interrupted before an upgrade. Once a line carries a checksum every later line must.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from pathlib import Path
from typing import Any

from ..errors import RunLogDamaged

__all__ = ["seal", "scan_log", "LogScan", "CHECKSUM_KEY"]

CHECKSUM_KEY = "chk"
_SUFFIX = re.compile(rb', "chk": "([0-9a-f]{16})"\}$')


def _digest(chain: str, body: bytes) -> str:
    return hashlib.sha256(chain.encode() + body).hexdigest()[:16]


def seal(chain: str, body: str) -> tuple[str, str]:
    """(the line to write, the new chain value) for the JSON object ``body`` written after a line whose chain
    value is ``chain``."""
    chk = _digest(chain, body.encode())
    return f'{body[:-1]}, "{CHECKSUM_KEY}": "{chk}"}}', chk


@dataclasses.dataclass
class LogScan:
    """A checked log: its events, the chain value after each, the byte offset where each line starts, how many
    leading lines are unverified (no checksum), the end of the last good line and, if the last line was torn or
    garbage, what was wrong with it."""

    events: list[dict[str, Any]]
    chains: list[str]
    starts: list[int]
    unverified: int = 0
    good_bytes: int = 0
    size: int = 0
    tail: str | None = None

    @classmethod
    def empty(cls) -> LogScan:
        return cls([], [], [])

    @property
    def chain(self) -> str:
        return self.chains[-1] if self.chains else ""

    def without_last(self) -> LogScan:
        """The scan with the last event cut off (its line is where the file is truncated to)."""
        return dataclasses.replace(
            self,
            events=self.events[:-1],
            chains=self.chains[:-1],
            starts=self.starts[:-1],
            unverified=min(self.unverified, len(self.events) - 1),
            good_bytes=self.starts[-1],
            tail=self.tail,
        )


def _damaged(path: Path, n: int, what: str) -> RunLogDamaged:
    keep = (
        f"keep only the {n - 1} intact lines before it (`head -n {n - 1} {path} > {path}.kept && mv {path}.kept "
        f"{path}`; what came after is produced, or asked, again)"
        if n > 1
        else "start the run again"
    )
    return RunLogDamaged(
        f"{path}, line {n}: {what}; the event log was changed after it was written. Restore it from a backup, or "
        f"{keep}, then `prefgrasp resume {path.parent}`"
    )


def scan_log(path: str | Path) -> LogScan:
    """Check every line of an event log (:class:`~prefgrasp_core.errors.RunLogDamaged` naming the first bad line
    and what to do); a torn last line (no newline) or a last line that is not a JSON object is reported in
    ``tail``, not raised: that is what a kill or a crash mid-write leaves."""
    path = Path(path)
    if not path.exists():
        return LogScan.empty()
    data = path.read_bytes()
    scan = LogScan([], [], [], size=len(data))
    chain = ""
    sealed = False
    pos = 0
    lines = data.split(b"\n")
    for i, raw in enumerate(lines):
        n = i + 1
        last = i == len(lines) - 1 or (i == len(lines) - 2 and not lines[-1])
        if i == len(lines) - 1:  # the text after the last newline: empty, or a line torn by a kill mid-write
            if raw:
                scan.tail = f"line {n} is incomplete ({len(raw)} bytes without a newline: the run was killed mid-write)"
            break
        try:
            event = json.loads(raw)
            if not isinstance(event, dict):
                raise ValueError("not an object")
        except ValueError:
            if last:
                scan.tail = f"line {n} is not a JSON event (left by a crash mid-write)"
                break
            raise _damaged(path, n, "not a JSON event") from None
        want = len(scan.events)
        seq = event.get("seq")
        if seq != want:
            if isinstance(seq, int) and seq < want:
                what = f"it repeats event {seq} (a duplicated or moved line)"
            elif isinstance(seq, int):
                what = f"event {want} is missing before it (a deleted or moved line; this line is event {seq})"
            else:
                what = "it has no sequence number"
            raise _damaged(path, n, what)
        match = _SUFFIX.search(raw)
        if match is None:
            if sealed or CHECKSUM_KEY in event:
                raise _damaged(path, n, "its checksum is missing or malformed")
            chain = _digest(chain, raw)  # an unverified line of an older log: later lines chain over it
            scan.unverified = n
        else:
            sealed = True
            body = raw[: match.start()] + b"}"
            if _digest(chain, body) != match.group(1).decode():
                raise _damaged(path, n, "its checksum does not match (the line was edited)")
            chain = match.group(1).decode()
            del event[CHECKSUM_KEY]
        scan.events.append(event)
        scan.chains.append(chain)
        scan.starts.append(pos)
        pos += len(raw) + 1
        scan.good_bytes = pos
    return scan
