"""Preference oracle ``web``: a person answers the learner's questions in a browser.

At the first question the oracle starts a local HTTP server (once per run; see :mod:`prefgrasp_webui.server`), bound
to ``127.0.0.1`` unless ``host`` says otherwise, and prints its URL with a random access token; the URL is also
written to ``RUN_DIR/webui.url`` (mode 0600, removed when the run ends). The page shows the two rollouts side by side
as animations (a renderer per task, :mod:`prefgrasp_webui.renderers`) and a progress panel read from the run's event
log. While nobody answers, :meth:`WebOracle.ask` blocks — the learner waits; it never guesses. Ctrl-C stops the run;
the open question is logged without an answer and ``prefgrasp resume RUN_DIR`` asks it again (with a new URL).

The token comes from :mod:`secrets`, not from the run's seed: it is a credential, and it influences no result. With
``shuffle_sides`` the page shows the newer rollout (``Query.first``) on the right for about half of the questions —
a guard against a person's position bias — drawn from ``SeedSequence([seed, query id])``, so reproducible; answers
are always recorded as ``first``/``second`` of the query, whichever side it was shown on.

A best-of-k question (k > 2 rollouts, ``Query.items``) shows k panels side by side, each drawn by the task's renderer;
keys ``1`` .. ``k`` (or the panel's button) pick the best, which is recorded as its index in ``Query.items``
(``shuffle_sides`` shows the items in a random order, the recorded index is still the item's own).
"""

from __future__ import annotations

import os
import secrets
import sys
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from pydantic import Field, field_validator

from prefgrasp_core.config import StrictModel
from prefgrasp_core.interfaces import PreferenceOracle, Query

from .board import QuestionBoard
from .progress import RunProgress
from .renderers import Renderer, get_renderer, to_json_frames
from .server import WebServer, is_loopback

__all__ = ["WebOracleConfig", "WebOracle", "URL_FILE"]

URL_FILE = "webui.url"


class WebOracleConfig(StrictModel):
    host: str = Field(
        "127.0.0.1",
        description="address to listen on; anything but loopback exposes the page to "
        "the network (anyone with the URL can answer)",
    )
    port: int = Field(0, ge=0, le=65535, description="0 picks a free port")
    open_browser: bool = Field(False, description="open the page in the default browser when the server starts")
    playback_speed: float = Field(1.0, gt=0, le=10, description="animation speed (1 = real time)")
    shuffle_sides: bool = Field(False, description="show the newer rollout on a random side (position bias)")

    @field_validator("host")
    @classmethod
    def _host(cls, v: str) -> str:
        v = v.strip()
        if not v or any(c in v for c in "/?#@ "):
            raise ValueError(f"host must be an address or host name, got {v!r}")
        return v


class WebOracle(PreferenceOracle):
    """Asks a person through a local web page; ``stream`` receives the printed URL (default stderr)."""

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
        self.progress = RunProgress(self.run_dir)
        self._stream = stream
        self._server: WebServer | None = None
        self._scene: dict[str, Any] | None = None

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
        title = f"prefgrasp · {getattr(self.task, 'name', 'task')}"
        drawers = {self.renderer.drawer: self.renderer.drawer_source()}
        self._server = WebServer(
            self.board, secrets.token_urlsafe(24), drawers, title, self.progress.snapshot, host=cfg.host, port=cfg.port
        ).start()
        url = self._server.url
        self._say(f"prefgrasp: answer the preference questions at {url}")
        if not is_loopback(cfg.host):
            self._say(
                f"prefgrasp: warning: listening on {cfg.host}, not only on this machine; anyone who can reach "
                "it and has the URL can answer"
            )
        if self.run_dir is not None:
            self._write_url_file(url)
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

    def _write_url_file(self, url: str) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        path = self.run_dir / URL_FILE
        tmp = path.with_suffix(".url.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(url + "\n")
        os.replace(tmp, path)

    def close(self) -> None:
        self.board.close()
        if self._server is not None:
            self._server.close()
            self._server = None
            if self.run_dir is not None:
                (self.run_dir / URL_FILE).unlink(missing_ok=True)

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

    def _ask(self, query: Query):
        self.start()
        self.board.post(int(query.id), self.question_payload(query), k=query.k)
        answer = self.board.wait_answer(int(query.id))
        self.progress.note_answer(answer)
        return answer
