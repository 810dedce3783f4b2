"""A bounded load test of the web oracle's server on loopback (about 1000 connections; it stops by itself).

500 idle connections and 200 that stall half-way through their headers cost no thread: the thread count stays at the
pool's size; 40 questions are answered through the API meanwhile and every answer reaches the learner, none lost;
a POST with a wrong token is refused before its (never sent) body is read.
"""

import io
import resource
import socket
import threading
import time

import pytest

from prefgrasp_ballthrow.task import BallThrowTask
from prefgrasp_webui.client import WebOracleClient
from prefgrasp_webui.oracle import WebOracle, WebOracleConfig
from prefgrasp_webui.server import IDLE_TIMEOUT_S, WORKERS
from test_webui_api import make_query

IDLE, STALLED, QUESTIONS = 500, 200, 40


@pytest.fixture
def task():
    return BallThrowTask()


def test_idle_connections_cost_no_thread_and_no_answer_is_lost(task, tmp_path):
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < 4 * (IDLE + STALLED):  # both ends of every socket live in this process
        resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, 8192), hard))
    oracle = WebOracle(task, WebOracleConfig(min_view_s=0, shuffle_sides=False), stream=io.StringIO())
    got: list = []

    def learner():
        for qid in range(QUESTIONS):
            got.append(oracle.ask(make_query(task, qid)))

    thread = threading.Thread(target=learner, daemon=True)
    before = threading.active_count()
    thread.start()
    while oracle.url is None:
        time.sleep(0.01)
    client = WebOracleClient(oracle.url)
    host, port = client.base.removeprefix("http://").rsplit(":", 1)
    socks = []
    try:
        for _ in range(IDLE):
            socks.append(socket.create_connection((host, int(port)), timeout=5))
        for _ in range(STALLED):
            s = socket.create_connection((host, int(port)), timeout=5)
            s.sendall(b"GET /api/question?token=" + client.token.encode() + b" HTTP/1.1\r\nHost: 127")
            socks.append(s)
        time.sleep(0.3)
        peak = threading.active_count()

        # a wrong token with a claimed 10 kB body that never comes: refused at once, the body is not awaited
        bad = socket.create_connection((host, int(port)), timeout=5)
        t0 = time.monotonic()
        bad.sendall(
            f"POST /api/answer HTTP/1.1\r\nHost: {host}:{port}\r\nX-PrefGrasp-Token: wrong\r\n"
            "Content-Type: application/json\r\nContent-Length: 10000\r\n\r\n".encode()
        )
        reply = bad.recv(4096)
        refused_s = time.monotonic() - t0
        bad.close()
        assert reply.startswith(b"HTTP/1.0 403") and refused_s < 2.0, reply[:80]

        sent, t_answers = [], time.monotonic()
        last = None
        while len(sent) < QUESTIONS:
            status, data = client.question(after=last, wait_s=2)
            assert status == 200
            if data["status"] != "question" or data["question"]["id"] == last:
                continue
            qid = data["question"]["id"]
            answer = ("first", "second", "equal", "skip")[qid % 4]
            status, res = client.answer(qid, answer)
            assert status == 200 and res["status"] == "recorded", res
            sent.append(answer)
            last = qid
            peak = max(peak, threading.active_count())
        per_answer_ms = 1000 * (time.monotonic() - t_answers) / QUESTIONS
        thread.join(10)
        assert got == sent  # every answer reached the learner, in order, once
        assert peak <= before + 1 + WORKERS + 1, (before, peak)  # learner + acceptor + the pool, whatever the load
        pool = oracle._server.pool
        assert pool.pending >= IDLE  # the idle ones still wait, without a thread
        print(
            f"threads before {before}, peak {peak} (pool {WORKERS} + acceptor + learner) with {IDLE} idle and "
            f"{STALLED} stalled connections; {QUESTIONS} answers, {per_answer_ms:.1f} ms per question+answer; "
            f"wrong token refused in {1000 * refused_s:.1f} ms; idle ones are closed after {IDLE_TIMEOUT_S} s"
        )
    finally:
        for s in socks:
            s.close()
        oracle.close()
