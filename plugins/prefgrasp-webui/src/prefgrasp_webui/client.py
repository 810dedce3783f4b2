"""A small client of the web oracle's HTTP API (standard library only), for scripts and tests.

``WebOracleClient.from_run_dir(run_dir)`` waits for ``run_dir/webui.url`` and talks to that server;
``answer_all(client, choose)`` plays a scripted person who answers every question with ``choose(question)``, each
after the page's minimum viewing time.
"""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from prefgrasp_core.errors import PrefGraspError

from .oracle import URL_FILE

__all__ = ["WebOracleClient", "answer_all", "wait_for_url"]


def wait_for_url(run_dir: str | Path, timeout_s: float = 60.0, stop: Callable[[], bool] | None = None) -> str:
    """The URL in ``run_dir/webui.url`` once the server has written it."""
    path = Path(run_dir) / URL_FILE
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists():
            text = path.read_text().strip()
            if text:
                return text
        if stop is not None and stop():
            break
        time.sleep(0.02)
    raise PrefGraspError(f"no web oracle URL appeared in {path} within {timeout_s} s")


class WebOracleClient:
    def __init__(self, url: str):
        parts = urlsplit(url)
        self.base = f"{parts.scheme}://{parts.netloc}"
        self.token = (parse_qs(parts.query).get("token") or [""])[0]

    @classmethod
    def from_run_dir(cls, run_dir: str | Path, timeout_s: float = 60.0, stop=None) -> WebOracleClient:
        return cls(wait_for_url(run_dir, timeout_s, stop))

    def request(
        self,
        method: str,
        path: str,
        body: Any = None,
        headers: dict[str, str] | None = None,
        raw: bytes | None = None,
        timeout: float = 40.0,
    ) -> tuple[int, Any]:
        """(HTTP status, decoded JSON or text) of one request; HTTP errors are returned, not raised."""
        data = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
        req = urllib.request.Request(
            self.base + path, data=data, method=method, headers={"Content-Type": "application/json", **(headers or {})}
        )
        try:
            with urllib.request.urlopen(req, timeout=timeout) as res:
                status, payload, ctype = res.status, res.read(), res.headers.get("Content-Type", "")
        except urllib.error.HTTPError as err:
            status, payload, ctype = err.code, err.read(), err.headers.get("Content-Type", "")
        text = payload.decode("utf-8", errors="replace")
        return status, json.loads(text) if "json" in ctype and text else text

    def question(self, after: int | None = None, wait_s: float = 0.0, token: str | None = None) -> tuple[int, Any]:
        q = f"/api/question?token={self.token if token is None else token}&wait={wait_s}"
        if after is not None:
            q += f"&after={after}"
        return self.request("GET", q)

    def answer(self, qid: Any, answer: Any, token: str | None = None) -> tuple[int, Any]:
        """POST an answer; the token goes in the ``X-PrefGrasp-Token`` header (``token=False``: none)."""
        headers = {} if token is False else {"X-PrefGrasp-Token": self.token if token is None else token}
        return self.request("POST", "/api/answer", {"id": qid, "answer": answer}, headers=headers)

    def undo(self, qid: int) -> tuple[int, Any]:
        """Withdraw the answer to question ``qid`` (the last one given)."""
        return self.request("POST", "/api/undo", {"id": qid}, headers={"X-PrefGrasp-Token": self.token})


def answer_all(
    client: WebOracleClient, choose: Callable[[dict], str], stop: Callable[[], bool], seen: list[dict] | None = None
) -> list[dict]:
    """Answer every question until ``stop()`` is true or the oracle closes; returns the questions seen."""
    seen = [] if seen is None else seen
    last = None
    while not stop():
        try:
            status, data = client.question(after=last, wait_s=0.5)
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            if stop():
                break
            time.sleep(0.05)
            continue
        if status != 200 or data["status"] == "closed":
            break
        if data["status"] == "question" and data["question"]["id"] != last:
            q = data["question"]
            seen.append(q)
            time.sleep(float(data.get("min_view_s") or 0.0))  # as a person would: answers come after the question
            client.answer(q["id"], choose(q))
            last = q["id"]
    return seen
