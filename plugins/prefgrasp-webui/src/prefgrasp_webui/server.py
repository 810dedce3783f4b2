"""The local HTTP server of the web oracle (standard library ``http.server`` handlers on a bounded thread pool).

Routes (``TOKEN`` is the random access token in the printed URL):

=====================================  =================================================================
``GET /?token=TOKEN``                  the page (403 without the right token)
``GET /api/question?token=TOKEN``      ``{"status": "question" | "waiting" | "closed", "question": {...} | null,
                                       "progress": {...}, "learned": {...}}``; ``&after=ID&wait=S`` long-polls up to
                                       S (<= 30) seconds for a question other than ID
``POST /api/answer``                   JSON ``{"id", "answer"}``, the token as header ``X-PrefGrasp-Token`` (or
                                       ``?token=``); answer is ``first | second | equal | skip``, for a question of
                                       k > 2 rollouts the index 0 .. k-1 of the best, ``equal`` or ``skip``
``POST /api/undo``                     JSON ``{"id"}``: withdraw the answer to question ``id`` (the last answer only)
``GET /api/asset/NAME?token=TOKEN``    a mesh of the task's renderer (binary glTF), e.g. ``link-palm``
``GET /static/*``, ``/drawers/*``      the page's script, style, vendored three.js and the task's drawer (no data)
=====================================  =================================================================

``POST /api/answer`` answers: 200 ``recorded`` once the answer is in the run's event log and fsynced (202
``accepted`` if the run has not written it within :data:`PERSIST_WAIT_S`); 200 ``already answered`` for the same
answer sent again (applied once); 409 ``conflict`` for a different answer to an answered question (undo it first);
409 ``stale`` for a question id that is not open; 409 ``too early`` for an answer sent less than
:data:`MIN_VIEW_S` after the question was first served; 400 for a malformed body or an answer that does not fit; 413
for a body over 16 kB.

Safety: the token is checked (in constant time) before any body is read; the ``Host`` header must name this server by
a loopback name (``localhost``, ``127.0.0.1``, ``[::1]``) or the configured host, and an ``Origin`` header, if sent,
this server (a page on another site cannot post answers, and DNS rebinding fails); every response is ``Cache-Control:
no-store`` and ``Referrer-Policy: no-referrer``; the page runs under a content security policy that allows only this
server's own scripts. Threads: at most ``workers`` handle requests; idle connections wait without a thread and are
closed after :data:`IDLE_TIMEOUT_S`, a stalled request after :data:`SOCKET_TIMEOUT_S` per read
(:mod:`prefgrasp_webui.pool`); at most ``workers - 2`` requests long-poll at once, further ones are answered at once.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import ipaddress
import json
import mimetypes
import re
import threading
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlsplit

from prefgrasp_core.interfaces.types import ANSWERS

from .board import QuestionBoard
from .pool import PooledHTTPServer

__all__ = ["WebServer", "is_loopback", "MAX_BODY", "MAX_WAIT_S", "WORKERS", "MIN_VIEW_S"]

MAX_BODY = 16 * 1024
MAX_WAIT_S = 30.0
WORKERS = 8
IDLE_TIMEOUT_S = 10.0
SOCKET_TIMEOUT_S = 5.0
PERSIST_WAIT_S = 10.0
MIN_VIEW_S = 0.3
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
_TYPES = {".js": "text/javascript", ".css": "text/css", ".html": "text/html"}
_STATIC_NAME = re.compile(r"^[A-Za-z0-9_.-]+(/[A-Za-z0-9_.-]+)*$")
_IMPORTMAP = re.compile(r'<script type="importmap">(.*?)</script>', re.S)


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _static_files() -> dict[str, bytes]:
    """Every file under the package's ``static/`` (read once), by its path relative to it."""
    root = resources.files("prefgrasp_webui").joinpath("static")
    out: dict[str, bytes] = {}

    def walk(node, prefix: str) -> None:
        for child in node.iterdir():
            name = prefix + child.name
            if child.is_dir():
                walk(child, name + "/")
            elif not child.name.startswith("."):
                out[name] = child.read_bytes()

    walk(root, "")
    return out


def _media_type(name: str) -> str:
    for ext, ctype in _TYPES.items():
        if name.endswith(ext):
            return ctype + "; charset=utf-8"
    return mimetypes.guess_type(name)[0] or "text/plain; charset=utf-8"


def _split_host(value: str) -> tuple[str, int | None]:
    """('host', port or None) of a Host header value or an origin's netloc; ('', None) if malformed."""
    value = value.strip().lower()
    m = re.fullmatch(r"\[([0-9a-f:.]+)\](?::(\d+))?|([^:\[\]]+)(?::(\d+))?", value)
    if m is None:
        return "", None
    host = m.group(1) or m.group(3) or ""
    port = m.group(2) or m.group(4)
    return host, int(port) if port else None


class WebServer:
    """Serves one :class:`QuestionBoard`. ``progress(open)`` returns the progress panel's JSON, ``learned()`` the
    "what the robot has learned" panel's, ``assets(name)`` a mesh or None, ``persisted(qid)`` blocks until the answer
    to ``qid`` is on disk (True) or gives up (False)."""

    def __init__(
        self,
        board: QuestionBoard,
        token: str,
        drawers: dict[str, str],
        title: str,
        progress: Callable[[bool], dict[str, Any]],
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        learned: Callable[[], dict[str, Any] | None] = lambda: None,
        assets: Callable[[str], tuple[bytes, str] | None] = lambda name: None,
        persisted: Callable[[int, float], bool] = lambda qid, timeout: True,
        workers: int = WORKERS,
        min_view_s: float = MIN_VIEW_S,
    ):
        self.board = board
        self.token = token
        self.drawers = dict(drawers)
        self.title = title
        self.progress = progress
        self.learned = learned
        self.assets = assets
        self.persisted = persisted
        self.host = host
        self.min_view_s = float(min_view_s)
        self._httpd = PooledHTTPServer(
            (host, port),
            self._handler(),
            workers=workers,
            idle_timeout_s=IDLE_TIMEOUT_S,
            socket_timeout_s=SOCKET_TIMEOUT_S,
        )
        self.port = int(self._httpd.server_address[1])
        self._long_polls = threading.BoundedSemaphore(max(1, workers - 2))
        self._thread = threading.Thread(
            target=self._httpd.serve_forever, kwargs={"poll_interval": 0.1}, name="prefgrasp-webui", daemon=True
        )
        self._static = _static_files()
        self._page = self._static.pop("index.html").decode("utf-8")
        importmap = _IMPORTMAP.search(self._page)
        digest = base64.b64encode(hashlib.sha256(importmap.group(1).encode()).digest()).decode() if importmap else ""
        # the inline import map (bare "three" -> the vendored module) is allowed by its hash, nothing else inline
        self.csp = (
            f"default-src 'none'; script-src 'self' 'sha256-{digest}'; style-src 'self'; connect-src 'self'; "
            "img-src 'self' data: blob:"
        )
        names = {host.lower().strip("[]"), *LOOPBACK_NAMES}
        self.allowed_hosts = frozenset(names)

    @property
    def url(self) -> str:
        host = self.host
        if host in ("0.0.0.0", "::"):
            host = "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/?token={self.token}"

    @property
    def pool(self) -> PooledHTTPServer:
        return self._httpd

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

    def host_ok(self, host_header: str | None, origin: str | None) -> bool:
        """The Host header names this server by an allowed name and port; an Origin, if any, is this server."""
        if not host_header:
            return False
        host, port = _split_host(host_header)
        if host not in self.allowed_hosts or (port is not None and port != self.port):
            return False
        if origin is None:
            return True
        parts = urlsplit(origin)
        o_host, o_port = _split_host(parts.netloc)
        return parts.scheme == "http" and o_host in self.allowed_hosts and (o_port or 80) == self.port

    def page(self, drawer: str) -> str:
        return self._page.replace("{{title}}", self.title.replace("<", "&lt;")).replace("{{drawer}}", drawer)

    def _handler(self):
        server = self

        class Handler(BaseHTTPRequestHandler):
            server_version = "prefgrasp-webui"
            sys_version = ""
            timeout = SOCKET_TIMEOUT_S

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

            def _checked_origin(self) -> bool:
                if server.host_ok(self.headers.get("Host"), self.headers.get("Origin")):
                    return True
                self._error(
                    HTTPStatus.FORBIDDEN,
                    "this server answers only to its own loopback address (Host/Origin refused); open the URL the "
                    "run printed",
                )
                return False

            # ------------------------------------------------------------------------------- routes --
            def do_GET(self):
                if not self._checked_origin():
                    return None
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
                        {"Content-Security-Policy": server.csp},
                    )
                if path.startswith("/static/"):
                    name = path[len("/static/") :]
                    if _STATIC_NAME.match(name) and ".." not in name and name in server._static:
                        return self._send(HTTPStatus.OK, server._static[name], _media_type(name))
                    return self._error(HTTPStatus.NOT_FOUND, f"no static file {name!r}")
                if path.startswith("/drawers/") and path.endswith(".js"):
                    name = path[len("/drawers/") : -3]
                    if name in server.drawers:
                        return self._send(
                            HTTPStatus.OK, server.drawers[name].encode(), "text/javascript; charset=utf-8"
                        )
                    return self._error(HTTPStatus.NOT_FOUND, f"no drawer {name!r}")
                if path.startswith("/api/asset/"):
                    if not server.token_ok(token):
                        return self._forbidden()
                    found = server.assets(path[len("/api/asset/") :])
                    if found is None:
                        return self._error(HTTPStatus.NOT_FOUND, f"no asset {path[len('/api/asset/') :]!r}")
                    return self._send(HTTPStatus.OK, found[0], found[1])
                if path == "/api/question":
                    if not server.token_ok(token):
                        return self._forbidden()
                    try:
                        after = int(qs["after"][0]) if qs.get("after") else None
                        wait = min(max(float(qs["wait"][0]), 0.0), MAX_WAIT_S) if qs.get("wait") else 0.0
                    except ValueError:
                        return self._error(HTTPStatus.BAD_REQUEST, "after must be an integer, wait a number")
                    slot = wait > 0 and server._long_polls.acquire(blocking=False)
                    try:
                        status, payload = server.board.current(after=after, wait_s=wait if slot else 0.0)
                    finally:
                        if slot:
                            server._long_polls.release()
                    return self._json(
                        HTTPStatus.OK,
                        {
                            "status": status,
                            "question": payload,
                            "progress": server.progress(status == "question"),
                            "learned": server.learned(),
                            "min_view_s": server.min_view_s,
                            "last_answered": server.board.last_answered,
                        },
                    )
                if path == "/favicon.ico":
                    return self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
                return self._error(HTTPStatus.NOT_FOUND, f"no such page {path!r}")

            do_HEAD = do_GET

            def _body(self) -> dict[str, Any] | None:
                """The JSON body, read only after the token and the origin were checked (None: answered already)."""
                try:
                    length = int(self.headers.get("Content-Length") or 0)
                except ValueError:
                    length = -1
                if length < 0:
                    self._error(HTTPStatus.BAD_REQUEST, "bad Content-Length")
                    return None
                if length > MAX_BODY:
                    self._error(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"body over {MAX_BODY} bytes")
                    return None
                try:
                    body = json.loads(self.rfile.read(length) or b"{}")
                except (json.JSONDecodeError, UnicodeDecodeError):
                    body = None
                if not isinstance(body, dict):
                    self._error(HTTPStatus.BAD_REQUEST, 'the body must be JSON {"id", "answer"}')
                    return None
                qid = body.get("id")
                if isinstance(qid, bool) or not isinstance(qid, int):
                    self._error(HTTPStatus.BAD_REQUEST, f"id must be the question's integer id, got {qid!r}")
                    return None
                return body

            def do_POST(self):
                path, qs = self._query()
                if path not in ("/api/answer", "/api/undo"):
                    return self._error(HTTPStatus.NOT_FOUND, f"no such endpoint {path!r}")
                if not self._checked_origin():
                    return None
                token = (qs.get("token") or [None])[0] or self.headers.get("X-PrefGrasp-Token")
                if not server.token_ok(token):
                    return self._forbidden()
                body = self._body()
                if body is None:
                    return None
                qid = body["id"]
                if path == "/api/undo":
                    # the learner logs the retraction before its next question (see QuestionBoard.retract)
                    result = server.board.retract(qid)
                    return self._json(
                        result.http_status, {"status": result.status, "message": result.message, "id": qid}
                    )
                answer = body.get("answer")
                index = isinstance(answer, int) and not isinstance(answer, bool) and answer >= 0
                if not index and answer not in ANSWERS:
                    return self._error(
                        HTTPStatus.BAD_REQUEST,
                        f"answer must be one of {list(ANSWERS)} or the index of the best rollout, got {answer!r}",
                    )
                result = server.board.answer(qid, answer, min_view_s=server.min_view_s)
                if result.status == "invalid":
                    return self._error(HTTPStatus.BAD_REQUEST, result.message)
                if result.status == "recorded" and not server.persisted(qid, PERSIST_WAIT_S):
                    result = type(result)(202, "accepted", f"question {qid}: {answer!r} accepted, not yet on disk")
                return self._json(
                    result.http_status,
                    {"status": result.status, "message": result.message, "id": qid, "answer": answer},
                )

            def do_PUT(self):
                self._error(HTTPStatus.METHOD_NOT_ALLOWED, "use GET or POST")

            do_DELETE = do_PATCH = do_PUT

        return Handler
