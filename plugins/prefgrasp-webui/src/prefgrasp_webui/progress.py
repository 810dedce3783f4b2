"""What the progress panel shows, read from the run's own event log (``events.jsonl``).

The learner writes every rollout, answer and evaluation to the log before it asks the next question, so the log is
the one source of truth, also after a resume; the oracle needs no extra channel from the learner. The file is read
incrementally (only complete lines, from where the last read stopped).
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["RunProgress"]


def _finite(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


class RunProgress:
    """Counts rollouts, questions (answered, skipped, equal, withdrawn) and the evaluation curve of one trial
    directory; ``totals`` (set by the oracle) are the planned initial and learning rollouts and the name of the
    initial phase ("demonstrations" or "initial rollouts")."""

    def __init__(self, run_dir: str | Path | None):
        self.path = Path(run_dir) / "events.jsonl" if run_dir is not None else None
        self._lock = threading.Lock()
        self._offset = 0
        self.init_rollouts = 0
        self.learning_rollouts = 0
        self.answered = 0
        self.skipped = 0
        self.equal = 0
        self.curve: list[tuple[int, float | None]] = []
        self._newest_phase = "init"  # of the newest rollout logged
        self._asked_about: dict[int, str] = {}  # question id -> phase of the newest rollout when it was asked
        self.answered_by_phase = {"init": 0, "learn": 0}
        self._latest_phase = "init"  # of the newest question (the open one, if any)
        self.withdrawn = 0
        self.logged_answers: set[int] = set()
        self.totals: dict[str, Any] = {}
        self.finished = False  # the log has the run's "end" event

    def _consume(self, event: dict[str, Any]) -> None:
        kind = event.get("type")
        if kind == "rollout":
            self._newest_phase = str(event.get("phase"))
            if event.get("phase") == "init":
                self.init_rollouts += 1
            elif event.get("phase") == "learn":
                self.learning_rollouts += 1
        elif kind == "query":
            # the learner asks right after storing the newest rollout; a question may show older ones only
            self._latest_phase = self._newest_phase
            self._asked_about[int(event.get("query", -1))] = self._latest_phase
        elif kind == "retraction":
            phase = self._asked_about.get(int(event.get("query", -1)), "init")
            self.answered_by_phase[phase if phase in self.answered_by_phase else "init"] -= 1
            self.answered -= 1
            self.withdrawn += 1
            self.skipped -= event.get("answer") == "skip"
            self.equal -= event.get("answer") == "equal"
        elif kind == "answer":
            self.logged_answers.add(int(event.get("query", -1)))
            phase = self._asked_about.get(int(event.get("query", -1)), "init")
            self.answered_by_phase[phase if phase in self.answered_by_phase else "init"] += 1
            self.answered += 1
            self.skipped += event.get("answer") == "skip"
            self.equal += event.get("answer") == "equal"
        elif kind == "end":
            self.finished = True
        elif kind == "evaluation":
            self.curve.append((int(event.get("rollouts", 0)), _finite(event.get("mean_reward"))))

    def _read_new(self) -> None:
        if self.path is None or not self.path.exists():
            return
        with self.path.open("rb") as fh:
            fh.seek(self._offset)
            data = fh.read()
        end = data.rfind(b"\n") + 1  # a line still being written is left for the next read
        for line in data[:end].split(b"\n"):
            if line.strip():
                try:
                    self._consume(json.loads(line))
                except json.JSONDecodeError:
                    continue
        self._offset += end

    def wait_logged(self, qid: int, timeout_s: float) -> bool:
        """Block until the run's log holds the answer to question ``qid``, then fsync the log (so the answer is on
        disk whatever the writer does next); True when done, False after ``timeout_s``. Without a log file: True."""
        if self.path is None or not self.path.exists():  # no run writes a log here: nothing to wait for
            return True
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                self._read_new()
                found = qid in self.logged_answers
            if found:
                fd = os.open(self.path, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)

    def note_answer(self, answer: Any) -> None:
        """Count an answer when there is no event log to read it from (an oracle used outside a run)."""
        if self.path is None:
            with self._lock:
                self._consume({"type": "answer", "answer": answer})

    def snapshot(self, open_question: bool = False) -> dict[str, Any]:
        """JSON for the page: ``questions`` counts the open one too, and so do ``init_questions`` (about the initial
        rollouts, asked every time) and ``learning_questions`` (the ones the query gate chose to ask);
        ``curve`` is [[rollouts, mean reward], ...]; ``phase`` is "demonstrations", "initial rollouts" or
        "learning"; ``*_total`` are the planned counts (None when unknown)."""
        with self._lock:
            self._read_new()
            by_phase = dict(self.answered_by_phase)
            if open_question:
                by_phase[self._latest_phase if self._latest_phase in by_phase else "init"] += 1
            return {
                "init_questions": by_phase["init"],
                "learning_questions": by_phase["learn"],
                "init_rollouts": self.init_rollouts,
                "learning_rollouts": self.learning_rollouts,
                "questions": self.answered + self.withdrawn + int(open_question),
                "answered": self.answered - self.skipped,
                "skipped": self.skipped,
                "equal": self.equal,
                "curve": [list(p) for p in self.curve],
                "withdrawn": self.withdrawn,
                "finished": self.finished or self.path is None,
                "phase": self.totals.get("init_name", "initial rollouts")
                if self._newest_phase == "init"
                else "learning",
                "init_total": self.totals.get("init"),
                "learning_total": self.totals.get("learn"),
                "source": "events" if self.path is not None else "none",
            }
