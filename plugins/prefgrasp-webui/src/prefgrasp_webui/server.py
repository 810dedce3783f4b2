"""The local HTTP server of the web oracle (standard library ``http.server``, one thread per request).

Routes (``TOKEN`` is the random access token in the printed URL):

=================================  =====================================================================
``GET /?token=TOKEN``              the page (403 without the right token)
``GET /api/question?token=TOKEN``  ``{"status": "question" | "waiting" | "closed", "question": {...} | null,
                                   "progress": {...}}``; ``&after=ID&wait=S`` long-polls up to S (<= 30) seconds
                                   for a question other than ID
``POST /api/answer``               JSON ``{"token", "id", "answer"}`` (token also as ``?token=`` or header
                                   ``X-PrefGrasp-Token``); answer is ``first | second | equal | skip``, for a
                                   question of k > 2 rollouts the index 0 .. k-1 of the best, ``equal`` or ``skip``
``GET /static/*``, ``/drawers/*``  the page's script, style and per-task drawers (no data, no token)
=================================  =====================================================================

``POST /api/answer`` answers: 200 ``recorded``; 200 ``already answered`` for the same answer sent again (applied
once); 409 ``conflict`` for a different answer to an answered question; 409 ``stale`` for a question id that is not
open; 403 for a missing or wrong token; 400 for a malformed body or an answer that does not fit the open question
(an index out of range, a word for a question of k > 2 rollouts); 413 for a body over 16 kB.

Every response is ``Cache-Control: no-store`` and ``Referrer-Policy: no-referrer`` (the token is in the URL); the page
runs under a content security policy that allows only this server's own scripts. Tokens are compared in constant time.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import socket
import threading
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlsplit

from prefgrasp_core.interfaces.types import ANSWERS

from .board import QuestionBoard

__all__ = ["WebServer", "is_loopback", "MAX_BODY", "MAX_WAIT_S"]

MAX_BODY = 16 * 1024
MAX_WAIT_S = 30.0
_STATIC = {"app.js": "application/javascript", "style.css": "text/css"}
_CSP = "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; img-src 'self' data:"


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _static(name: str) -> str:
    return resources.files("prefgrasp_webui").joinpath("static", name).read_text("utf-8")


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True


class WebServer:
    """Serves one :class:`QuestionBoard`. ``progress()`` returns the progress panel's JSON (called per request)."""

    def __init__(
        self,
        board: QuestionBoard,
        token: str,
        drawers: dict[str, str],
        title: str,
        progress: Callable[[bool], dict[str, Any]],
        host: str = "127.0.0.1",
        port: int = 0,
    ):
        self.board = board
        self.token = token
        self.drawers = dict(drawers)
        self.title = title
        self.progress = progress
        self.host = host
        server_cls = type("_Server6", (_Server,), {"address_family": socket.AF_INET6}) if ":" in host else _Server
        self._httpd = server_cls((host, port), self._handler())
        self.port = int(self._httpd.server_address[1])
        self._thread = threading.Thread(
            target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05}, name="prefgrasp-webui", daemon=True
        )
        self._page = _static("index.html")
        self._assets = {name: _static(name) for name in _STATIC}

    @property
    def url(self) -> str:
        host = self.host
        if host in ("0.0.0.0", "::"):
            host = "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/?token={self.token}"

    def start(self) -> WebServer:
        self._thread.start()
        return self

    def close(self) -> None:
        self.board.close()
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=5)

    def token_ok(self, token: Any) -> bool:
        return isinstance(token, str) and hmac.compare_digest(token.encode(), self.token.encode())

    def page(self, drawer: str) -> str:
        return self._page.replace("{{title}}", self.title.replace("<", "&lt;")).replace("{{drawer}}", drawer)

    def _handler(self):
        server = self

        class Handler(BaseHTTPRequestHandler):
            server_version = "prefgrasp-webui"
            sys_version = ""

            def log_message(self, format, *args):  # keep the learner's terminal clean
                pass

            # ------------------------------------------------------------------------------ helpers --
            def _send(self, status: int, body: bytes, ctype: str, extra: dict[str, str] | None = None) -> None:
                self.send_response(status)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.send_header("Referrer-Policy", "no-referrer")
                self.send_header("X-Content-Type-Options", "nosniff")
                self.send_header("X-Frame-Options", "DENY")
                for k, v in (extra or {}).items():
                    self.send_header(k, v)
                self.end_headers()
                if self.command != "HEAD":
                    self.wfile.write(body)

            def _json(self, status: int, data: dict[str, Any]) -> None:
                self._send(status, json.dumps(data, allow_nan=False).encode(), "application/json; charset=utf-8")

            def _error(self, status: int, message: str) -> None:
                self._json(status, {"status": "error", "error": message})

            def _query(self) -> tuple[str, dict[str, list[str]]]:
                parts = urlsplit(self.path)
                return parts.path, parse_qs(parts.query)

            def _forbidden(self) -> None:
                self._error(
                    HTTPStatus.FORBIDDEN,
                    "missing or wrong access token: open the URL the run printed (also in RUN_DIR/webui.url)",
                )

            # ------------------------------------------------------------------------------- routes --
            def do_GET(self):
                path, qs = self._query()
                token = (qs.get("token") or [None])[0]
                if path == "/":
                    if not server.token_ok(token):
                        return self._send(
                            HTTPStatus.FORBIDDEN,
                            b"<!doctype html><title>prefgrasp</title><p>Missing "
                            b"or wrong access token: open the URL the run printed (also in "
                            b"RUN_DIR/webui.url).",
                            "text/html; charset=utf-8",
                        )
                    drawer = next(iter(server.drawers))
                    return self._send(
                        HTTPStatus.OK,
                        server.page(drawer).encode(),
                        "text/html; charset=utf-8",
                        {"Content-Security-Policy": _CSP},
                    )
                if path.startswith("/static/") and path[len("/static/") :] in _STATIC:
                    name = path[len("/static/") :]
                    return self._send(HTTPStatus.OK, server._assets[name].encode(), _STATIC[name] + "; charset=utf-8")
                if path.startswith("/drawers/") and path.endswith(".js"):
                    name = path[len("/drawers/") : -3]
                    if name in server.drawers:
                        return self._send(
                            HTTPStatus.OK, server.drawers[name].encode(), "application/javascript; charset=utf-8"
                        )
                    return self._error(HTTPStatus.NOT_FOUND, f"no drawer {name!r}")
                if path == "/api/question":
                    if not server.token_ok(token):
                        return self._forbidden()
                    try:
                        after = int(qs["after"][0]) if qs.get("after") else None
                        wait = min(max(float(qs["wait"][0]), 0.0), MAX_WAIT_S) if qs.get("wait") else 0.0
                    except ValueError:
                        return self._error(HTTPStatus.BAD_REQUEST, "after must be an integer, wait a number")
                    status, payload = server.board.current(after=after, wait_s=wait)
                    return self._json(
                        HTTPStatus.OK,
                        {"status": status, "question": payload, "progress": server.progress(status == "question")},
                    )
                if path == "/favicon.ico":
                    return self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
                return self._error(HTTPStatus.NOT_FOUND, f"no such page {path!r}")

            do_HEAD = do_GET

            def do_POST(self):
                path, qs = self._query()
                if path != "/api/answer":
                    return self._error(HTTPStatus.NOT_FOUND, f"no such endpoint {path!r}")
                try:
                    length = int(self.headers.get("Content-Length") or 0)
                except ValueError:
                    length = -1
                if length < 0:
                    return self._error(HTTPStatus.BAD_REQUEST, "bad Content-Length")
                if length > MAX_BODY:
                    return self._error(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"body over {MAX_BODY} bytes")
                raw = self.rfile.read(length)
                try:
                    body = json.loads(raw or b"{}")
                except (json.JSONDecodeError, UnicodeDecodeError):
                    body = None
                token = (qs.get("token") or [None])[0] or self.headers.get("X-PrefGrasp-Token")
                if isinstance(body, dict) and token is None:
                    token = body.get("token")
                if not server.token_ok(token):
                    return self._forbidden()
                if not isinstance(body, dict):
                    return self._error(HTTPStatus.BAD_REQUEST, 'the body must be JSON {"token", "id", "answer"}')
                qid, answer = body.get("id"), body.get("answer")
                if isinstance(qid, bool) or not isinstance(qid, int):
                    return self._error(HTTPStatus.BAD_REQUEST, f"id must be the question's integer id, got {qid!r}")
                index = isinstance(answer, int) and not isinstance(answer, bool) and answer >= 0
                if not index and answer not in ANSWERS:
                    return self._error(
                        HTTPStatus.BAD_REQUEST,
                        f"answer must be one of {list(ANSWERS)} or the index of the best rollout, got {answer!r}",
                    )
                result = server.board.answer(qid, answer)
                if result.status == "invalid":
                    return self._error(HTTPStatus.BAD_REQUEST, result.message)
                return self._json(
                    result.http_status,
                    {"status": result.status, "message": result.message, "id": qid, "answer": answer},
                )

            def do_PUT(self):
                self._error(HTTPStatus.METHOD_NOT_ALLOWED, "use GET or POST")

            do_DELETE = do_PATCH = do_PUT

        return Handler
