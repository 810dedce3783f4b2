"""Preference oracle ``terminal``: a person answers each question with one key in the terminal.

The question is printed as text, the two rollouts side by side (option, the context in words, outcome features with
their units, what happened in words — the task's ``context_words`` and ``rollout_summary`` — and the path of a
picture of each rollout where the task draws one, e.g. a grasp rendered off-screen on the CPU), and one key
answers it: ``1`` (or ←) the left rollout — ``Query.first`` — is better, ``2`` (or →) the right one — ``Query.second``
— is better, ``e`` equal, ``s`` skip, ``r`` prints the question again. While a question is open the terminal is in
cbreak mode: keys arrive without Enter and are not echoed, and keys typed before the question was shown are discarded
(they cannot be an answer to it). A best-of-k question (k > 2 rollouts, ``Query.items``) shows the k rollouts as
columns and is answered with ``1`` .. ``k`` (that rollout is the best), ``e`` (all equally good) or ``s``. Ctrl-C
stops the run; ``prefgrasp resume RUN_DIR`` asks the unanswered question
again.

The oracle never guesses: when stdin is not an interactive terminal (a pipe, a batch job, CI) it raises
:class:`~prefgrasp_core.errors.PrefGraspError` at the first question and names the oracles that work there. The check
happens at the first question, not at construction, so that resuming a run whose answers are all logged needs no
terminal; rollouts done before the error are logged and reused on resume.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from pydantic import Field

from ..config import StrictModel
from ..errors import PrefGraspError
from ..interfaces import PreferenceOracle, Query, Rollout

__all__ = ["TerminalOracleConfig", "TerminalOracle", "KEYS", "keys_for", "format_question", "split_keys"]

#: key -> answer of a pairwise question; "r" (show again) is handled by the oracle itself.
KEYS = {"1": "first", "2": "second", "e": "equal", "s": "skip"}
_ARROWS = {"\x1b[D": "1", "\x1bOD": "1", "\x1b[C": "2", "\x1bOC": "2"}
_END_OF_INPUT = {"", "\x04"}  # EOF, Ctrl-D (cbreak mode delivers it as a character)
_PROMPT = "Which is better?  1/← = left   2/→ = right   e = equal   s = skip   r = show again"
MAX_K = 9  # one key per rollout


def keys_for(k: int) -> dict[str, Any]:
    """key -> answer for a question of ``k`` rollouts: :data:`KEYS` for k = 2, else ``"1"`` .. ``"k"`` -> the index
    0 .. k-1 of the best rollout, ``e`` equal, ``s`` skip."""
    if k == 2:
        return dict(KEYS)
    if not 2 < k <= MAX_K:
        raise PrefGraspError(f"the terminal oracle shows 2 .. {MAX_K} rollouts per question, got {k}")
    return {**{str(i + 1): i for i in range(k)}, "e": "equal", "s": "skip"}


def _prompt(k: int) -> str:
    if k == 2:
        return _PROMPT
    return f"Which is best?  1 … {k} = that rollout   e = all equally good   s = skip   r = show again"


class TerminalOracleConfig(StrictModel):
    precision: int = Field(3, ge=0, le=12, description="digits after the point for outcome features")
    bell: bool = Field(False, description="ring the terminal bell when a question is asked")
    pictures: bool = Field(
        True,
        description="show the path of a picture of each rollout where the task draws one (written to "
        "RUN_DIR/pictures; grasping: MuJoCo's off-screen CPU renderer, needs libOSMesa)",
    )


def _fmt(x: float, precision: int) -> str:
    return f"{x:.{precision}f}" if np.isfinite(x) else str(x)


def _vector(v: np.ndarray, precision: int) -> str:
    return ", ".join(_fmt(float(x), precision) for x in np.ravel(v))


def format_question(
    query: Query, task, precision: int = 3, width: int = 26, pictures: dict[int, str] | None = None
) -> str:
    """The question as a text table: one row per property, one column per rollout of ``query.items`` (for a pairwise
    question the left (first) and right (second) rollout), then each rollout in words and its picture
    (``pictures``: rollout index -> path or the reason there is none)."""
    names = tuple(getattr(task, "option_names", ()) or ())
    outcome_names = tuple(getattr(task, "outcome_names", ()) or ())
    units = tuple(getattr(task, "outcome_units", ()) or ())
    words = getattr(task, "context_words", None)
    summary = getattr(task, "rollout_summary", None)
    items = query.items

    def option(r: Rollout) -> str:
        return f"{names[r.option]} ({r.option})" if r.option < len(names) else str(r.option)

    heads = ("[1] LEFT", "[2] RIGHT") if query.k == 2 else tuple(f"[{i + 1}]" for i in range(query.k))
    rows = [
        ("", *heads),
        ("rollout", *(str(r.index) for r in items)),
        ("option", *(option(r) for r in items)),
        ("context", *(words(r.context) if words is not None else str(r.context.key) for r in items)),
    ]
    if any(not np.array_equal(r.local.s, r.context.features) for r in items):
        rows.append(("local context", *(_vector(r.local.s, precision) for r in items)))
    for j in range(max(r.outcome.size for r in items)):
        label = outcome_names[j] if j < len(outcome_names) else f"outcome[{j}]"
        if j < len(units) and units[j]:
            label += f" ({units[j]})"
        rows.append((label, *(_fmt(float(r.outcome[j]), precision) if j < r.outcome.size else "" for r in items)))
    label_w = max(len(r[0]) for r in rows) + 2
    col_w = max(width, max(len(c) for r in rows for c in r[1:]) + 2)
    rule = "─" * (label_w + query.k * col_w)
    title = f"Question {query.id}"
    if query.info_gain is not None:
        title += f"  (expected information gain {query.info_gain:.3g} nats)"
    body = [r[0].ljust(label_w) + "".join(c.ljust(col_w) for c in r[1:-1]) + r[-1] for r in rows]
    said = []
    for head, r in zip(heads, items):
        lines_r = list(summary(r)) if summary is not None else []
        if pictures is not None and r.index in pictures:
            lines_r.append(f"picture: {pictures[r.index]}")
        if lines_r:
            said.append(f"{head}  " + "\n      ".join(lines_r))
    lines = [rule, title] + body + ([""] + said if said else []) + [rule, _prompt(query.k)]
    return "\n".join(lines) + "\n"


def split_keys(chunk: str) -> list[str]:
    """Keys in a chunk read from the terminal: arrow escape sequences become "1"/"2", letters are lower-cased."""
    keys, i = [], 0
    while i < len(chunk):
        for seq, key in _ARROWS.items():
            if chunk.startswith(seq, i):
                keys.append(key)
                i += len(seq)
                break
        else:
            keys.append(chunk[i].lower())
            i += 1
    return keys


class TerminalOracle(PreferenceOracle):
    """Asks a person at the terminal. ``stdin``/``stdout``/``read_key`` default to the process's terminal."""

    def __init__(
        self,
        task,
        config: TerminalOracleConfig | None = None,
        seed: int = 0,
        run_dir=None,
        *,
        stdin: TextIO | None = None,
        stdout: TextIO | None = None,
        read_key: Callable[[], str] | None = None,
    ):
        self.task = task
        self.config = config or TerminalOracleConfig()
        self._in = stdin if stdin is not None else sys.stdin
        self._out = stdout if stdout is not None else sys.stdout
        self._read_key_fn = read_key
        self._pending: list[str] = []
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self._pictures: dict[int, str] = {}

    def _check_interactive(self) -> None:
        stream = self._in
        interactive = False
        try:
            interactive = stream is not None and not stream.closed and stream.isatty()
        except (AttributeError, ValueError, OSError):
            interactive = False
        if not interactive:
            raise PrefGraspError(
                "the terminal oracle needs an interactive terminal, but stdin is not one (a pipe, a batch job or "
                "CI?); it will not guess answers. Use oracle type 'web' (pip install prefgrasp-webui) to answer in a "
                "browser, or 'synthetic' for simulated answers."
            )

    def _ask(self, query: Query):
        if self._read_key_fn is not None:
            return self._dialogue(query)
        self._check_interactive()
        self.pictures_of(query)  # drawn before the keys count: a key typed while drawing is discarded
        with self._cbreak():
            return self._dialogue(query)

    def pictures_of(self, query: Query) -> dict[int, str] | None:
        """Rollout index -> the path of its picture (drawn once, under RUN_DIR/pictures) or why there is none."""
        if not self.config.pictures or getattr(self.task, "picture", None) is None:
            return None
        directory = (self.run_dir if self.run_dir is not None else Path(tempfile.gettempdir())) / "pictures"
        for r in query.items:
            if r.index not in self._pictures:
                path, why = self.task.picture(r, directory)
                self._pictures[r.index] = str(path) if path is not None else f"none ({why})"
        return {r.index: self._pictures[r.index] for r in query.items}

    def _show(self, query: Query) -> str:
        return format_question(query, self.task, self.config.precision, pictures=self.pictures_of(query))

    def _dialogue(self, query: Query):
        keys = keys_for(query.k)
        self._pending.clear()
        # the leading newline keeps the question off the line of a progress bar
        bell = "\a" if self.config.bell else ""
        self._write(bell + "\n" + self._show(query))
        while True:
            key = self._next_key()
            if key in _END_OF_INPUT:
                raise PrefGraspError(
                    f"the terminal closed while question {query.id} was open; it is logged without an answer and "
                    "`prefgrasp resume RUN_DIR` asks it again"
                )
            if key in keys:
                self._pending.clear()  # keys typed after the answer belong to no question yet
                answer = keys[key]
                self._write(f"→ {answer if isinstance(answer, str) else f'{answer + 1} is best'}\n")
                return answer
            if key == "r":
                self._write(self._show(query))
            elif key.strip():
                self._write(f"unknown key {key!r}. {_prompt(query.k)}\n")

    def _next_key(self) -> str:
        if not self._pending:
            chunk = self._read_key_fn() if self._read_key_fn is not None else self._read_terminal()
            if chunk in _END_OF_INPUT:
                return chunk
            self._pending = split_keys(chunk)
        return self._pending.pop(0) if self._pending else ""

    @contextmanager
    def _cbreak(self):
        """While a question is open: keys arrive unbuffered and unechoed; keys typed before it are dropped."""
        try:
            import termios
            import tty
        except ImportError:  # Windows: msvcrt reads single keys as they are
            yield
            return
        fd = self._in.fileno()
        old = termios.tcgetattr(fd)
        try:
            tty.setcbreak(fd, termios.TCSAFLUSH)  # TCSAFLUSH discards type-ahead: it cannot answer this question
            yield
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)

    def _read_terminal(self) -> str:
        """One read of whatever the person typed (in cbreak mode on POSIX: no Enter needed)."""
        try:
            import msvcrt
        except ImportError:
            return os.read(self._in.fileno(), 32).decode("utf-8", errors="ignore")
        return msvcrt.getwch()  # type: ignore[attr-defined,unused-ignore]  # Windows only; mypy checks as Linux

    def _write(self, text: str) -> None:
        self._out.write(text)
        self._out.flush()
