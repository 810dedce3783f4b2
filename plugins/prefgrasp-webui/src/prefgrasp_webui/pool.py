"""A small HTTP server core with a bounded number of threads, for the web oracle.

One acceptor thread takes new connections and keeps each in a selector — no thread — while it reads the request's
headers without blocking; a connection whose headers are not complete within ``idle_timeout_s`` of connecting (idle,
or stalling half-way) is closed there, as is one whose headers exceed ``max_header_bytes``. A connection with complete
headers is handed to one of ``workers`` threads (a fixed pool), which parses them, reads a body (if the handler wants
it) with a per-read socket timeout of ``socket_timeout_s`` and answers; one request per connection (HTTP/1.0). So idle
or slow clients cost a file descriptor each, never a thread and never a worker's time, and the thread count stays at
``workers + 1`` whatever the load. At most ``max_pending`` connections wait at once; beyond that the oldest is closed.
"""

from __future__ import annotations

import io
import selectors
import socket
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor

__all__ = ["PooledHTTPServer"]


class _Prefixed(io.RawIOBase):
    """A socket's byte stream with the bytes already read from it (the headers) put back in front."""

    def __init__(self, prefix: bytes, sock: socket.socket):
        self._prefix = memoryview(prefix)
        self._sock = sock

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        if self._prefix:
            n = min(len(buffer), len(self._prefix))
            buffer[:n] = self._prefix[:n]
            self._prefix = self._prefix[n:]
            return n
        return self._sock.recv_into(buffer)


class _Connection:
    """What a handler sees as its ``request``: the socket, reading from the buffered headers first."""

    def __init__(self, sock: socket.socket, head: bytes):
        self.sock, self.head = sock, head

    def makefile(self, mode: str, *args, **kw):
        if "r" in mode:
            return io.BufferedReader(_Prefixed(self.head, self.sock))
        return self.sock.makefile(mode, *args, **kw)

    def settimeout(self, value) -> None:
        self.sock.settimeout(value)

    def __getattr__(self, name):
        return getattr(self.sock, name)


class PooledHTTPServer:
    """Serves ``handler_class(request, client_address, server)`` (a ``BaseHTTPRequestHandler``) on ``address``."""

    def __init__(
        self,
        address: tuple[str, int],
        handler_class,
        *,
        workers: int = 8,
        idle_timeout_s: float = 10.0,
        socket_timeout_s: float = 5.0,
        max_pending: int = 4096,
        max_header_bytes: int = 65536,
    ):
        family = socket.AF_INET6 if ":" in address[0] else socket.AF_INET
        self.socket = socket.socket(family, socket.SOCK_STREAM)
        self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.socket.bind(address)
            self.socket.listen(1024)
        except OSError:
            self.socket.close()
            raise
        self.socket.setblocking(False)
        self.server_address = self.socket.getsockname()
        self.handler_class = handler_class
        self.workers = int(workers)
        self.idle_timeout_s = float(idle_timeout_s)
        self.socket_timeout_s = float(socket_timeout_s)
        self.max_pending = int(max_pending)
        self.max_header_bytes = int(max_header_bytes)
        self._heads: dict[socket.socket, bytearray] = {}
        self._pool = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="prefgrasp-webui-worker")
        self._selector = selectors.DefaultSelector()
        self._selector.register(self.socket, selectors.EVENT_READ, None)
        self._pending: OrderedDict[socket.socket, float] = OrderedDict()  # waiting connection -> deadline
        self._stop = threading.Event()
        self._stopped = threading.Event()
        self.handled = 0
        self.dropped_idle = 0

    # ------------------------------------------------------------------------------------------ the loop --
    def serve_forever(self, poll_interval: float = 0.1) -> None:
        try:
            while not self._stop.is_set():
                for key, _ in self._selector.select(timeout=poll_interval):
                    if key.data is None:
                        self._accept()
                    else:
                        self._dispatch(key.fileobj)
                self._expire(time.monotonic())
        finally:
            for conn in list(self._pending):
                self._drop(conn)
            self._stopped.set()

    def _accept(self) -> None:
        while True:
            try:
                conn, addr = self.socket.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            conn.setblocking(False)
            if len(self._pending) >= self.max_pending:
                self._drop(next(iter(self._pending)))
            self._pending[conn] = time.monotonic() + self.idle_timeout_s
            self._selector.register(conn, selectors.EVENT_READ, addr)

    def _dispatch(self, conn) -> None:
        """Read what has arrived; hand the connection to a worker once its headers are complete."""
        head = self._heads.setdefault(conn, bytearray())
        try:
            chunk = conn.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            chunk = b""
        if not chunk or len(head) + len(chunk) > self.max_header_bytes:
            self._drop(conn)
            return
        head += chunk
        if b"\r\n\r\n" not in head and b"\n\n" not in head:
            return
        addr = self._selector.get_key(conn).data
        self._selector.unregister(conn)
        self._pending.pop(conn, None)
        self._heads.pop(conn, None)
        conn.setblocking(True)
        conn.settimeout(self.socket_timeout_s)
        self._pool.submit(self._handle, _Connection(conn, bytes(head)), addr)

    def _expire(self, now: float) -> None:
        while self._pending:
            conn, deadline = next(iter(self._pending.items()))
            if deadline > now:
                return
            self.dropped_idle += 1
            self._drop(conn)

    def _drop(self, conn) -> None:
        self._pending.pop(conn, None)
        self._heads.pop(conn, None)
        try:
            self._selector.unregister(conn)
        except (KeyError, ValueError):
            pass
        conn.close()

    def _handle(self, conn: _Connection, addr) -> None:
        try:
            self.handler_class(conn, addr, self)
        except Exception:  # a broken client must not take a worker down
            pass
        finally:
            self.handled += 1
            try:
                conn.sock.shutdown(socket.SHUT_WR)
            except OSError:
                pass
            conn.sock.close()

    # ------------------------------------------------------------------------------------------ control --
    def shutdown(self) -> None:
        self._stop.set()
        self._stopped.wait(5.0)

    def server_close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._selector.close()
        self.socket.close()

    @property
    def pending(self) -> int:
        return len(self._pending)
