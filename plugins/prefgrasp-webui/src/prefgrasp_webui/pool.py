"""A small HTTP server core with a bounded number of threads, for the web oracle.

One acceptor thread takes new connections and keeps each in a selector — no thread — until its first bytes arrive;
a connection that sends nothing within ``idle_timeout_s`` is closed there. A readable connection is handed to one of
``workers`` threads (a fixed pool), which reads the request with a per-read socket timeout of ``socket_timeout_s`` (a
client that stalls mid-request is dropped) and answers it; one request per connection (HTTP/1.0). So idle or slow
clients cost a file descriptor each, never a thread, and the thread count stays at ``workers + 1`` whatever the load.
At most ``max_pending`` connections wait at once; beyond that the oldest waiting one is closed.
"""

from __future__ import annotations

import selectors
import socket
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor

__all__ = ["PooledHTTPServer"]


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
        addr = self._selector.get_key(conn).data
        self._selector.unregister(conn)
        self._pending.pop(conn, None)
        conn.setblocking(True)
        conn.settimeout(self.socket_timeout_s)
        self._pool.submit(self._handle, conn, addr)

    def _expire(self, now: float) -> None:
        while self._pending:
            conn, deadline = next(iter(self._pending.items()))
            if deadline > now:
                return
            self.dropped_idle += 1
            self._drop(conn)

    def _drop(self, conn) -> None:
        self._pending.pop(conn, None)
        try:
            self._selector.unregister(conn)
        except (KeyError, ValueError):
            pass
        conn.close()

    def _handle(self, conn, addr) -> None:
        try:
            self.handler_class(conn, addr, self)
        except Exception:  # a broken client must not take a worker down
            pass
        finally:
            self.handled += 1
            try:
                conn.shutdown(socket.SHUT_WR)
            except OSError:
                pass
            conn.close()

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
