"""The question board: the one open question, shared by the learner's thread and the HTTP server's threads.

The learner posts a question and blocks in :meth:`QuestionBoard.wait_answer`; the browser reads it and posts an
answer. Rules for answers (the HTTP status the server sends):

* to the open question: recorded once, the learner wakes up (200 ``recorded``);
* the same answer again, to the open or an earlier question: not applied again (200 ``already answered``) —
  a double click or a retried request is harmless;
* a different answer to a question already answered (409 ``conflict``): the first answer stands;
* to a question id that is not open and was never answered — unknown, or from a page left open across a
  resume — refused (409 ``stale``): reload the page;
* to the open question, but not a valid answer to a question of its k rollouts (400 ``invalid``; see
  :func:`prefgrasp_core.interfaces.checked_answer`): nothing is recorded;
* to the open question less than ``min_view_s`` after it was first served to a page (409 ``too early``): a key
  pressed for the previous question cannot answer this one.

Undo (:meth:`QuestionBoard.retract`): the last answer, once, can be withdrawn (200 ``withdrawn``); the oracle hands
the withdrawn question ids to the learner (:meth:`QuestionBoard.take_retractions`), which logs a ``retraction``,
drops the answer, refits its model and asks the same rollouts again before its next question. Withdrawing any other
answer is refused (409 ``not last``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from prefgrasp_core.errors import InvalidPreference, PrefGraspError
from prefgrasp_core.interfaces import checked_answer

__all__ = ["QuestionBoard", "AnswerResult", "OracleClosed"]


class OracleClosed(PrefGraspError):
    """The web oracle was closed while a question was open (the run stopped); resume asks it again."""


@dataclass(frozen=True)
class AnswerResult:
    http_status: int
    status: str  # "recorded" | "already answered" | "conflict" | "stale" | "invalid" | "too early" | "withdrawn" ...
    message: str


class QuestionBoard:
    """Thread-safe: at most one open question; answers kept per question id."""

    def __init__(self):
        self._cond = threading.Condition()
        self._open_id: int | None = None
        self._payload: dict[str, Any] | None = None
        self._open_k = 2
        self._answers: dict[int, Any] = {}
        self._closed = False
        self._served_at: dict[int, float] = {}  # question id -> when a page first received it (monotonic s)
        self._retractions: list[int] = []  # withdrawn, not yet taken by the learner
        self._withdrawn: set[int] = set()
        self.last_answered: int | None = None  # the answer that undo would withdraw
        self.on_withdraw: Callable[[int], None] | None = None  # makes an undo durable before it is confirmed
        self.asked = 0

    @property
    def closed(self) -> bool:
        return self._closed

    def post(self, qid: int, payload: dict[str, Any], k: int = 2) -> None:
        """Open question ``qid`` about ``k`` rollouts (a new question with the id of an earlier one replaces the old
        answer)."""
        with self._cond:
            if self._closed:
                raise OracleClosed("the web oracle is closed; it cannot ask another question")
            self._answers.pop(qid, None)
            self._served_at.pop(qid, None)
            self._open_id, self._payload, self._open_k = qid, payload, int(k)
            self.asked += 1
            self._cond.notify_all()

    def wait_answer(self, qid: int, poll_s: float = 0.5) -> Any:
        """Block until question ``qid`` is answered (never guesses); raises :class:`OracleClosed` on close."""
        with self._cond:
            while qid not in self._answers:
                if self._closed:
                    raise OracleClosed(
                        f"the web oracle was closed while question {qid} was open; the question is logged without "
                        "an answer and `prefgrasp resume RUN_DIR` asks it again"
                    )
                self._cond.wait(poll_s)  # a timeout keeps Ctrl-C responsive
            if self._open_id == qid:
                self._open_id, self._payload = None, None
                self._cond.notify_all()
            return self._answers[qid]

    def current(self, after: int | None = None, wait_s: float = 0.0) -> tuple[str, dict[str, Any] | None]:
        """("question", payload) of the open question, ("waiting", None) or ("closed", None).

        With ``after`` set to the id the page already shows, waits up to ``wait_s`` seconds for a different question
        (long polling), so a page learns of a new question at once without polling fast.
        """
        with self._cond:

            def ready() -> bool:
                return self._closed or (self._open_id is not None and self._open_id != after)

            if wait_s > 0:
                self._cond.wait_for(ready, timeout=wait_s)
            if self._closed:
                return "closed", None
            if self._open_id is None:
                return "waiting", None
            self._served_at.setdefault(self._open_id, time.monotonic())
            return "question", self._payload

    def answer(self, qid: int, answer: Any, min_view_s: float = 0.0) -> AnswerResult:
        with self._cond:
            if qid in self._answers:
                first = self._answers[qid]
                if first == answer:
                    return AnswerResult(200, "already answered", f"question {qid} was already answered {first!r}")
                return AnswerResult(
                    409, "conflict", f"question {qid} was already answered {first!r}; that answer stands"
                )
            if self._open_id != qid:
                return AnswerResult(
                    409,
                    "stale",
                    f"question {qid} is not open (unknown, or from an earlier session of the run); reload the page",
                )
            now = time.monotonic()
            shown = now - self._served_at.setdefault(qid, now)  # never served to a page: not seen at all
            if shown < min_view_s:
                return AnswerResult(
                    409,
                    "too early",
                    f"question {qid} was shown {1000 * shown:.0f} ms ago; answers within {1000 * min_view_s:.0f} ms "
                    "are ignored (a key meant for the previous question)",
                )
            try:
                answer = checked_answer(answer, self._open_k, "the page")
            except InvalidPreference as exc:
                return AnswerResult(400, "invalid", str(exc))
            self._answers[qid] = answer
            self.last_answered = qid
            self._cond.notify_all()
            return AnswerResult(200, "recorded", f"question {qid}: {answer!r} recorded")

    def retract(self, qid: int) -> AnswerResult:
        """Withdraw the answer to ``qid`` if it is the last answer given (see the module docstring)."""
        with self._cond:
            if self._closed:
                return AnswerResult(409, "closed", "the run has stopped; its answers can no longer be withdrawn")
            if qid in self._withdrawn:
                return AnswerResult(200, "already withdrawn", f"the answer to question {qid} was already withdrawn")
            if qid != self.last_answered:
                return AnswerResult(
                    409, "not last", f"only the last answer can be withdrawn (question {self.last_answered}), not {qid}"
                )
            if self.on_withdraw is not None:
                try:
                    self.on_withdraw(qid)
                except OSError as exc:
                    return AnswerResult(
                        503, "not recorded", f"the undo could not be written to disk ({exc}); try again"
                    )
            self._withdrawn.add(qid)
            self._retractions.append(qid)
            self.last_answered = None
            self._cond.notify_all()
            return AnswerResult(
                200, "withdrawn", f"the answer to question {qid} is withdrawn; its rollouts will be shown again"
            )

    def restore_withdrawn(self, qids: list[int]) -> None:
        """Undos of an earlier process of the run that the learner had not taken yet (handed over next)."""
        with self._cond:
            for qid in qids:
                if qid not in self._withdrawn:
                    self._withdrawn.add(qid)
                    self._retractions.append(qid)

    def take_retractions(self) -> list[int]:
        """The question ids withdrawn since the last call (the learner applies them)."""
        with self._cond:
            out, self._retractions = self._retractions, []
            return out

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
