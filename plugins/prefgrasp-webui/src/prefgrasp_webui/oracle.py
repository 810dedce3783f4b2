"""Preference oracle ``web``: a person answers the learner's questions in a browser.

At the first question the oracle starts a local HTTP server (once per run; see :mod:`prefgrasp_webui.server`), bound
to ``127.0.0.1`` unless ``host`` says otherwise, and prints its URL with a random access token; the URL is also
written to ``RUN_DIR/webui.url`` (mode 0600, removed when the run ends; with variants or several trials also to the
trial's own directory, and ``RUN_DIR/webui.url`` names the latest started). The page shows the two rollouts side by
side as animations (a renderer per task, :mod:`prefgrasp_webui.renderers`), a progress panel read from the run's event
log and what the learner believes (its ranking of the stored rollouts, ``Query.learned``; the task's true reward only
with ``show_true_reward``). While nobody answers, :meth:`WebOracle.ask` blocks — the learner waits; it never guesses.
Ctrl-C stops the run; the open question is logged without an answer and ``prefgrasp resume RUN_DIR`` asks it again.
The port and token are kept in ``webui-server.json`` (mode 0600) in the trial's directory, and a resumed run serves
on the same port with the same token when it is free, so an open tab reconnects by itself.

The token comes from :mod:`secrets`, not from the run's seed: it is a credential, and it influences no result. With
``shuffle_sides`` (the default) the page shows the newer rollout (``Query.first``) on the right for about half of the
questions — a guard against a person's position bias — drawn from ``SeedSequence([seed, query id])``, so
reproducible; answers are always recorded as ``first``/``second`` of the query, whichever side it was shown on, and
the answer event records the order shown (``shown``, left to right) and how long the question was shown
(``shown_s``).

A best-of-k question (k > 2 rollouts, ``Query.items``) shows k panels side by side, each drawn by the task's renderer;
keys ``1`` .. ``k`` (or the panel's button) pick the best, which is recorded as its index in ``Query.items``
(``shuffle_sides`` shows the items in a random order, the recorded index is still the item's own).
"""

from __future__ import annotations

import json
import os
import secrets
import sys
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from pydantic import Field, field_validator

from prefgrasp_core.config import StrictModel, parse_config
from prefgrasp_core.errors import PrefGraspError
from prefgrasp_core.interfaces import PreferenceOracle, Query
from prefgrasp_core.runs.directory import run_root
from prefgrasp_core.runs.events import read_events

from .board import QuestionBoard
from .progress import RunProgress
from .renderers import Renderer, get_renderer, to_json_frames
from .server import WebServer, is_loopback
from .withdrawals import pending_withdrawals, record_withdrawal

__all__ = ["WebOracleConfig", "WebOracle", "URL_FILE", "SESSION_FILE"]

URL_FILE = "webui.url"
SESSION_FILE = "webui-server.json"
LEARNED_ROWS = 5


class WebOracleConfig(StrictModel):
    host: str = Field(
        "127.0.0.1",
        description="address to listen on; anything but loopback exposes the page to "
        "the network (anyone with the URL can answer)",
    )
    port: int = Field(0, ge=0, le=65535, description="0 picks a free port")
    open_browser: bool = Field(False, description="open the page in the default browser when the server starts")
    playback_speed: float = Field(1.0, gt=0, le=10, description="animation speed (1 = real time)")
    shuffle_sides: bool = Field(True, description="show the newer rollout on a random side (position bias)")
    min_view_s: float = Field(
        0.3,
        ge=0,
        le=5,
        description="s; an answer to a question shown for less than this is ignored (a key meant for the last one)",
    )
    show_true_reward: bool = Field(
        False,
        description="show the task's true reward (the evaluations' mean) in the page; off: a person sees what the "
        "learner believes, as a real robot would have no true reward",
    )

    @field_validator("host")
    @classmethod
    def _host(cls, v: str) -> str:
        v = v.strip()
        if not v or any(c in v for c in "/?#@ "):
            raise ValueError(f"host must be an address or host name, got {v!r}")
        return v


class WebOracle(PreferenceOracle):
    """Asks a person through a local web page; ``stream`` receives the printed URL (default stderr)."""

    wants_learner_view = True

    def __init__(
        self,
        task,
        config: WebOracleConfig | None = None,
        seed: int = 0,
        run_dir=None,
        *,
        stream: TextIO | None = None,
        renderer: Renderer | None = None,
    ):
        self.task = task
        self.config = config or WebOracleConfig()
        self.seed = int(seed)
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.renderer = renderer or get_renderer(getattr(task, "name", ""))
        self.board = QuestionBoard()
        if self.run_dir is not None:
            run = self.run_dir
            self.board.on_withdraw = lambda qid: record_withdrawal(run, qid)
            self.board.restore_withdrawn(pending_withdrawals(run))
        self.progress = RunProgress(self.run_dir)
        self._stream = stream
        self._server: WebServer | None = None
        self._scene: dict[str, Any] | None = None
        self._learned: dict[str, Any] | None = None
        self._url_written = ""
        self._shown: dict[int, list[Any]] = {}  # question id -> roles left to right
        self._asked_at: dict[int, float] = {}
        self._assets: dict[str, tuple[bytes, str] | None] = {}
        prepare = getattr(self.renderer, "prepare", None)
        if prepare is not None:
            prepare(task)

    # --------------------------------------------------------------------------------------------- server --
    @property
    def url(self) -> str | None:
        return self._server.url if self._server is not None else None

    def start(self) -> str:
        """Start the server if it is not running; returns the page's URL (with the token)."""
        if self._server is not None:
            return self._server.url
        cfg = self.config
        self._scene = to_json_frames(self.renderer.scene(self.task))
        self.progress.totals = self._totals()
        title = f"prefgrasp · {getattr(self.task, 'name', 'task')}"
        drawers = {self.renderer.drawer: self.renderer.drawer_source()}
        token, port = self._previous_session()
        kw = dict(
            learned=self._learned_panel,
            assets=self._asset,
            persisted=self.progress.wait_logged,
            min_view_s=cfg.min_view_s,
        )
        try:
            server = WebServer(
                self.board, token, drawers, title, self._progress_panel, host=cfg.host, port=port or cfg.port, **kw
            )
        except OSError:
            if not port:
                raise
            self._say(f"prefgrasp: port {port} of the earlier session is taken; open tabs must load the new URL")
            server = WebServer(
                self.board, token, drawers, title, self._progress_panel, host=cfg.host, port=cfg.port, **kw
            )
        self._server = server.start()
        url = self._url_written = self._server.url
        self._say(f"prefgrasp: answer the preference questions at {url}")
        if not is_loopback(cfg.host):
            self._say(
                f"prefgrasp: warning: listening on {cfg.host}, not only on this machine; anyone who can reach "
                "it and has the URL can answer"
            )
        if self.run_dir is not None:
            for directory in dict.fromkeys([self.run_dir, run_root(self.run_dir)]):
                self._write_private(directory / URL_FILE, url + "\n")
            session = {"host": cfg.host, "port": self._server.port, "token": self._server.token}
            self._write_private(self.run_dir / SESSION_FILE, json.dumps(session) + "\n")
        if cfg.open_browser:
            import webbrowser

            webbrowser.open(url)
        return url

    def _say(self, text: str) -> None:
        """Print above the run's progress bar (tqdm), not into it."""
        stream = self._stream or sys.stderr
        try:
            from tqdm import tqdm

            tqdm.write(text, file=stream)
            stream.flush()
        except ImportError:
            print(text, file=stream, flush=True)

    @staticmethod
    def _write_private(path: Path, text: str) -> None:
        """Write ``text`` to ``path`` readable by the owner only (mode 0600), atomically."""
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)

    def _previous_session(self) -> tuple[str, int]:
        """(token, port) of this trial's earlier server (a resumed run), else a new token and port 0."""
        path = self.run_dir / SESSION_FILE if self.run_dir is not None else None
        if path is not None and path.exists():
            try:
                old = json.loads(path.read_text())
                if (
                    old.get("host") == self.config.host
                    and isinstance(old.get("token"), str)
                    and len(old["token"]) >= 24
                ):
                    return old["token"], int(old["port"]) if not self.config.port else 0
            except (ValueError, TypeError, KeyError):
                pass
        return secrets.token_urlsafe(24), 0

    def _totals(self) -> dict[str, Any]:
        """Planned initial and learning rollouts, from the run's config in the event log's ``start`` event."""
        if self.run_dir is None:
            return {}
        start = next((e for e in read_events(self.run_dir / "events.jsonl") if e.get("type") == "start"), None)
        if start is None:
            return {}
        try:
            cfg = parse_config(start.get("config") or {})
        except PrefGraspError:
            return {}
        options = cfg.options if cfg.options is not None else list(range(self.task.n_options))
        if cfg.init.type == "demonstrations":
            init, name = sum(len(self.task.demonstrations(k)) for k in options), "demonstrations"
        else:
            init, name = cfg.init.rollouts * len(options), "initial rollouts"
        return {"init": init, "learn": cfg.rollouts, "init_name": name}

    def _progress_panel(self, open_question: bool) -> dict[str, Any]:
        p = self.progress.snapshot(open_question)
        if not self.config.show_true_reward:
            p["curve"] = None  # the task's true reward: hidden from a person by default
        return p

    def _learned_panel(self) -> dict[str, Any] | None:
        return self._learned

    def _asset(self, name: str) -> tuple[bytes, str] | None:
        if name not in self._assets:
            fn = getattr(self.renderer, "asset", None)
            self._assets[name] = fn(self.task, name) if fn is not None else None
        return self._assets[name]

    def retractions(self) -> list[int]:
        return self.board.take_retractions()

    def answer_details(self, query_id: int) -> dict[str, Any]:
        """What the answer event records besides the answer: the order shown (roles left to right) and how long
        the question was open (s)."""
        out: dict[str, Any] = {}
        if query_id in self._shown:
            out["shown"] = self._shown.pop(query_id)
        if query_id in self._asked_at:
            out["shown_s"] = round(time.monotonic() - self._asked_at.pop(query_id), 3)
        return out

    def close(self) -> None:
        self.board.close()
        if self._server is not None:
            self._server.close()
            self._server = None
            if self.run_dir is not None:
                for directory in dict.fromkeys([self.run_dir, run_root(self.run_dir)]):
                    path = directory / URL_FILE
                    try:  # another oracle of the run (a resumed one, a second trial) may remove it meanwhile
                        ours = path.read_text().strip() == self._url_written
                    except FileNotFoundError:
                        continue
                    if ours:
                        path.unlink(missing_ok=True)

    # -------------------------------------------------------------------------------------------- asking --
    def swapped(self, query_id: int) -> bool:
        """True when question ``query_id`` shows ``Query.first`` on the right."""
        if not self.config.shuffle_sides:
            return False
        return bool(np.random.default_rng(np.random.SeedSequence([self.seed, int(query_id)])).random() < 0.5)

    def order(self, query: Query) -> list[int]:
        """Positions in ``query.items`` from left to right: as asked, or shuffled with ``shuffle_sides``."""
        if query.k == 2:
            return [1, 0] if self.swapped(query.id) else [0, 1]
        if not self.config.shuffle_sides:
            return list(range(query.k))
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, int(query.id)]))
        return [int(i) for i in rng.permutation(query.k)]

    def question_payload(self, query: Query) -> dict[str, Any]:
        """The JSON the page draws: the k sides (left to right) with their role — the answer that picks that side:
        ``first``/``second`` for a pairwise question, the item's index for k > 2 — captions and frames."""
        roles: list[Any] = ["first", "second"] if query.k == 2 else list(range(query.k))
        sides = [(roles[i], query.items[i]) for i in self.order(query)]
        if self._scene is None:
            self._scene = to_json_frames(self.renderer.scene(self.task))
        return {
            "id": int(query.id),
            "task": getattr(self.task, "name", ""),
            "drawer": self.renderer.drawer,
            "question": self.renderer.question
            if query.k == 2
            else f"{self.renderer.question} Pick the best of {query.k}.",
            "info_gain": float(query.info_gain)
            if query.info_gain is not None and np.isfinite(query.info_gain)
            else None,
            "k": query.k,
            "reask_of": query.reask_of,
            "playback_speed": self.config.playback_speed,
            "scene": self._scene,
            "sides": [
                {
                    "role": role,
                    "rollout": int(r.index),
                    "option": int(r.option),
                    "caption": self.renderer.describe(self.task, r),
                    "frames": to_json_frames(self.renderer.rollout(self.task, r)),
                }
                for role, r in sides
            ],
        }

    def learned_panel(self, query: Query) -> dict[str, Any] | None:
        """The "what the robot has learned" panel from ``query.learned`` (the learner's own ranking): the best
        stored rollouts by its estimated reward and the best one for each context (e.g. each object)."""
        if not query.learned:
            return None

        def row(r, est):
            return {"rollout": int(r.index), "estimate": float(est), "caption": self.renderer.describe(self.task, r)}

        best: dict[str, Any] = {}
        if getattr(self.task, "global_contexts", lambda: None)() is not None:  # a finite set (objects), not a continuum
            for r, est in query.learned:
                best.setdefault(str(r.context.key), row(r, est))
        return to_json_frames(
            {
                "ranking": [row(r, e) for r, e in query.learned[:LEARNED_ROWS]],
                "best_by_context": best,
                "stored": len(query.learned),
            }
        )

    def _ask(self, query: Query):
        self.start()
        qid = int(query.id)
        payload = self.question_payload(query)
        self._learned = self.learned_panel(query)
        self._shown[qid] = [side["role"] for side in payload["sides"]]
        self._asked_at[qid] = time.monotonic()
        self.board.post(qid, payload, k=query.k)
        answer = self.board.wait_answer(qid)
        self.progress.note_answer(answer)
        return answer
