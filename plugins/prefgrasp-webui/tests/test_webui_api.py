"""The web oracle's HTTP API: tokens, stale and duplicate answers, loopback binding, long polling, the URL file."""

import io
import json
import os
import stat
import threading

import numpy as np
import pytest

from prefgrasp_ballthrow.task import BallThrowTask
from prefgrasp_core.errors import PrefGraspError
from prefgrasp_core.interfaces import Query
from prefgrasp_core.runs.events import EventLog
from prefgrasp_webui.board import OracleClosed, QuestionBoard
from prefgrasp_webui.client import WebOracleClient
from prefgrasp_webui.oracle import URL_FILE, WebOracle, WebOracleConfig
from prefgrasp_webui.progress import RunProgress
from prefgrasp_webui.server import is_loopback


@pytest.fixture(scope="module")
def task():
    return BallThrowTask()


def make_rollout(task, index, option, goal, seed):
    rng = np.random.default_rng(seed)
    ctx = task._context(goal)
    local = task.candidates(ctx, option, 1, rng)[0]
    mean, cov = task.initial_policy(option)
    return task.execute(index, ctx, local, option, rng.multivariate_normal(mean, cov))


def make_query(task, qid):
    return Query(
        id=qid,
        first=make_rollout(task, qid + 1, 0, 3.0 + qid, qid),
        second=make_rollout(task, qid, 1, 8.0, 100 + qid),
        info_gain=0.25,
    )


class Asker:
    """oracle.ask(query) in a thread, like the learner blocked on a question."""

    def __init__(self, oracle, query):
        self.answer = None
        self.error = None
        self.thread = threading.Thread(target=self._run, args=(oracle, query), daemon=True)
        self.thread.start()

    def _run(self, oracle, query):
        try:
            self.answer = oracle.ask(query)
        except Exception as exc:
            self.error = exc

    def result(self, timeout=10):
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "ask() did not return"
        return self.answer


@pytest.fixture
def oracle(task, tmp_path):
    # no minimum viewing time and no shuffling here: the tests below check other rules (both have their own tests)
    o = WebOracle(
        task, WebOracleConfig(min_view_s=0, shuffle_sides=False), seed=1, run_dir=tmp_path, stream=io.StringIO()
    )
    yield o
    o.close()


def open_question(oracle, task, qid):
    """Ask question qid in the background and wait until the page can see it."""
    asker = Asker(oracle, make_query(task, qid))
    while oracle.url is None or oracle.board.current()[0] != "question" or oracle.board.current()[1]["id"] != qid:
        assert asker.thread.is_alive(), asker.error
        oracle.board.current(after=None, wait_s=0.05)
    return asker, WebOracleClient(oracle.url)


def test_page_and_api_refuse_a_missing_or_wrong_token(oracle, task):
    asker, client = open_question(oracle, task, 0)
    assert client.request("GET", "/")[0] == 403
    assert client.request("GET", "/?token=wrong")[0] == 403
    status, page = client.request("GET", f"/?token={client.token}")
    assert status == 200 and "/drawers/ballthrow.js" in page
    assert client.question(token="wrong")[0] == 403
    assert client.answer(0, "first", token=False)[0] == 403
    assert client.answer(0, "first", token="x" * len(client.token))[0] == 403
    body = {"id": 0, "answer": "first", "token": client.token}
    assert client.request("POST", "/api/answer?token=bad", body)[0] == 403  # a wrong token anywhere is refused
    assert asker.thread.is_alive() and oracle.board.current()[0] == "question"  # nothing was applied
    assert client.answer(0, "second")[0] == 200
    assert asker.result() == "second"


def test_token_in_header_is_accepted(oracle, task):
    asker, client = open_question(oracle, task, 0)
    status, data = client.request(
        "POST", "/api/answer", {"id": 0, "answer": "equal"}, headers={"X-PrefGrasp-Token": client.token}
    )
    assert status == 200 and data["status"] == "recorded"
    assert asker.result() == "equal"


def test_unknown_and_stale_question_ids_are_refused(oracle, task):
    asker, client = open_question(oracle, task, 0)
    status, data = client.answer(7, "first")
    assert status == 409 and data["status"] == "stale"
    assert asker.thread.is_alive()
    assert client.answer(0, "first")[0] == 200
    assert asker.result() == "first"
    asker1, _ = open_question(oracle, task, 1)
    status, data = client.answer(0, "second")  # a late, different answer to the previous question
    assert status == 409 and data["status"] == "conflict"
    status, data = client.answer(2, "second")  # not asked yet
    assert status == 409 and data["status"] == "stale"
    assert asker1.thread.is_alive() and oracle.board.current()[1]["id"] == 1
    client.answer(1, "skip")
    assert asker1.result() == "skip"


def test_a_duplicate_answer_is_applied_once(oracle, task):
    asker, client = open_question(oracle, task, 0)
    first = client.answer(0, "first")
    second = client.answer(0, "first")
    assert first[0] == 200 and first[1]["status"] == "recorded"
    assert second[0] == 200 and second[1]["status"] == "already answered"
    assert asker.result() == "first"
    # the retried request must not answer the next question
    asker1, _ = open_question(oracle, task, 1)
    assert client.answer(0, "first")[1]["status"] == "already answered"
    assert asker1.thread.is_alive() and oracle.board.current()[1]["id"] == 1
    client.answer(1, "second")
    assert asker1.result() == "second"


def test_malformed_answers_are_refused(oracle, task):
    asker, client = open_question(oracle, task, 0)
    assert client.answer(0, "maybe")[0] == 400
    assert client.answer("0", "first")[0] == 400
    assert client.answer(True, "first")[0] == 400
    assert client.request("POST", f"/api/answer?token={client.token}", raw=b"not json")[0] == 400
    assert client.request("POST", f"/api/answer?token={client.token}", raw=b"x" * 20000)[0] == 413
    assert client.request("GET", f"/api/question?token={client.token}&wait=soon")[0] == 400
    assert client.request("PUT", "/api/answer")[0] == 405
    assert client.request("GET", "/drawers/other.js")[0] == 404
    assert asker.thread.is_alive()
    client.answer(0, "first")
    assert asker.result() == "first"


def test_binds_to_loopback_by_default(oracle, task):
    asker, client = open_question(oracle, task, 0)
    assert WebOracleConfig().host == "127.0.0.1"
    assert oracle._server._httpd.socket.getsockname()[0] == "127.0.0.1"
    assert client.base.startswith("http://127.0.0.1:") and oracle._server.port > 0
    client.answer(0, "first")
    asker.result()
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.10") and not is_loopback("example.org")


def test_question_payload_and_progress(oracle, task, tmp_path):
    log = EventLog(tmp_path / "events.jsonl")
    log.append("rollout", index=0, phase="init")
    log.append("rollout", index=1, phase="learn")
    log.append("answer", query=0, answer="skip")
    log.append("evaluation", rollouts=0, mean_reward=1.5)
    log.append("evaluation", rollouts=5, mean_reward=float("nan"))
    log.close()
    asker, client = open_question(oracle, task, 3)
    status, data = client.question()
    assert status == 200 and data["status"] == "question"
    q = data["question"]
    assert q["id"] == 3 and q["drawer"] == "ballthrow" and [s["role"] for s in q["sides"]] == ["first", "second"]
    assert q["sides"][0]["rollout"] == 4 and q["sides"][1]["option"] == 1
    assert q["scene"]["ground"] and q["sides"][0]["frames"]["ball"]
    p = data["progress"]
    assert (p["init_rollouts"], p["learning_rollouts"], p["questions"], p["skipped"]) == (1, 1, 2, 1)
    assert p["curve"] is None  # the true reward is hidden from a person by default
    oracle.config = oracle.config.model_copy(update={"show_true_reward": True})
    assert client.question()[1]["progress"]["curve"] == [[0, 1.5], [5, None]]
    client.answer(3, "first")
    asker.result()


def test_long_poll_returns_the_next_question(oracle, task):
    asker, client = open_question(oracle, task, 0)
    client.answer(0, "first")
    asker.result()
    result = {}
    poller = threading.Thread(target=lambda: result.update(r=client.question(after=0, wait_s=20)), daemon=True)
    poller.start()
    asker1 = Asker(oracle, make_query(task, 1))
    poller.join(20)
    status, data = result["r"]
    assert status == 200 and data["status"] == "question" and data["question"]["id"] == 1
    client.answer(1, "second")
    assert asker1.result() == "second"


def test_url_file_is_private_and_removed_on_close(task, tmp_path):
    out = io.StringIO()
    o = WebOracle(task, WebOracleConfig(), run_dir=tmp_path, stream=out)
    url = o.start()
    assert o.start() == url  # one server per run
    path = tmp_path / URL_FILE
    assert path.read_text().strip() == url and url in out.getvalue()
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    o.close()
    assert not path.exists()


def test_close_while_waiting_raises_and_never_guesses(oracle, task):
    asker, _ = open_question(oracle, task, 0)
    oracle.close()
    asker.thread.join(10)
    assert asker.answer is None and isinstance(asker.error, OracleClosed)
    assert isinstance(asker.error, PrefGraspError) and "resume" in str(asker.error)


def test_shuffled_sides_are_reproducible_and_answers_keep_their_roles(task, tmp_path):
    o = WebOracle(task, WebOracleConfig(shuffle_sides=True), seed=11, run_dir=tmp_path, stream=io.StringIO())
    flips = [o.swapped(q) for q in range(40)]
    assert flips == [WebOracle(task, WebOracleConfig(shuffle_sides=True), seed=11).swapped(q) for q in range(40)]
    assert 5 < sum(flips) < 35
    q = next(i for i, f in enumerate(flips) if f)
    payload = o.question_payload(make_query(task, q))
    assert [s["role"] for s in payload["sides"]] == ["second", "first"]
    assert payload["sides"][1]["rollout"] == q + 1  # Query.first shown on the right
    assert WebOracleConfig().shuffle_sides  # on by default
    assert not WebOracle(task, WebOracleConfig(shuffle_sides=False), seed=11).swapped(q)


def test_board_rules_without_http():
    board = QuestionBoard()
    assert board.current() == ("waiting", None)
    board.post(0, {"id": 0})
    assert board.answer(0, "first").status == "recorded"
    assert board.wait_answer(0) == "first"
    assert board.current() == ("waiting", None)
    assert board.answer(0, "first").http_status == 200
    assert board.answer(0, "equal").http_status == 409
    board.close()
    assert board.current() == ("closed", None)
    with pytest.raises(OracleClosed):
        board.post(1, {"id": 1})


def test_progress_reads_only_complete_lines(tmp_path):
    path = tmp_path / "events.jsonl"
    path.write_text(json.dumps({"type": "answer", "answer": "equal"}) + "\n" + '{"type": "answ')
    p = RunProgress(tmp_path)
    assert p.snapshot()["questions"] == 1 and p.snapshot()["equal"] == 1
    with path.open("a") as fh:
        fh.write('er", "answer": "skip"}\n')
    snap = p.snapshot()
    assert (snap["questions"], snap["skipped"], snap["answered"]) == (2, 1, 1)


def test_config_refuses_bad_values():
    from pydantic import ValidationError

    for bad in ({"port": 70000}, {"host": ""}, {"host": "http://x"}, {"playback_speed": 0}, {"colour": 1}):
        with pytest.raises(ValidationError):
            WebOracleConfig(**bad)


def test_missing_browser_reason_names_the_install_command(monkeypatch):
    from prefgrasp_webui import browser

    monkeypatch.setattr(browser, "find_chromium", lambda: None)
    assert "apt-get install -y chromium chromium-driver" in browser.missing_reason()


def test_progress_counts_initial_and_learning_phase_questions_apart(tmp_path):
    events = [
        {"type": "rollout", "index": 0, "phase": "init"},
        {"type": "rollout", "index": 1, "phase": "init"},
        {"type": "query", "query": 0, "first": 1, "second": 0},
        {"type": "answer", "query": 0, "answer": "first"},
        {"type": "rollout", "index": 2, "phase": "learn"},
        {"type": "query", "query": 1, "first": 2, "second": 1},
        {"type": "answer", "query": 1, "answer": "skip"},
        {"type": "rollout", "index": 3, "phase": "learn"},
        {"type": "query", "query": 2, "first": 3, "second": 2},
    ]
    (tmp_path / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    snap = RunProgress(tmp_path).snapshot(open_question=True)
    assert (snap["init_questions"], snap["learning_questions"], snap["questions"]) == (1, 2, 3)
    assert RunProgress(tmp_path).snapshot()["learning_questions"] == 1


def make_best_of_3(task, qid):
    items = [make_rollout(task, 10 * qid + i, i % 2, 3.0 + 2 * i, qid + i) for i in range(3)]
    return Query.of(qid, items, info_gain=0.3)


def open_best_of_3(oracle, task, qid):
    asker = Asker(oracle, make_best_of_3(task, qid))
    while oracle.url is None or oracle.board.current()[0] != "question" or oracle.board.current()[1]["id"] != qid:
        assert asker.thread.is_alive(), asker.error
        oracle.board.current(after=None, wait_s=0.05)
    return asker, WebOracleClient(oracle.url)


def test_a_best_of_3_question_has_three_sides_and_takes_an_index(oracle, task):
    asker, client = open_best_of_3(oracle, task, 0)
    q = client.question()[1]["question"]
    assert q["k"] == 3 and [s["role"] for s in q["sides"]] == [0, 1, 2]
    assert [s["rollout"] for s in q["sides"]] == [0, 1, 2] and all(s["frames"]["ball"] for s in q["sides"])
    assert "best of 3" in q["question"]
    for bad in (3, -1, "first", "second", True, 1.5):
        status, data = client.answer(0, bad)
        assert status == 400, bad
        assert "best" in data["error"] or "index" in data["error"]
    assert asker.thread.is_alive() and oracle.board.current()[0] == "question"  # nothing was recorded
    assert client.answer(0, 2)[1]["status"] == "recorded"
    assert asker.result() == 2
    assert client.answer(0, 2)[1]["status"] == "already answered"
    asker1, _ = open_best_of_3(oracle, task, 1)
    assert client.answer(1, "equal")[0] == 200 and asker1.result() == "equal"
    asker2, _ = open_question(oracle, task, 2)  # a pairwise question again: indices are refused there
    assert client.answer(2, 1)[0] == 400
    assert client.answer(2, "second")[0] == 200 and asker2.result() == "second"


def test_shuffled_best_of_3_keeps_each_items_index(task, tmp_path):
    o = WebOracle(task, WebOracleConfig(shuffle_sides=True), seed=11, run_dir=tmp_path, stream=io.StringIO())
    orders = [o.order(make_best_of_3(task, q)) for q in range(12)]
    assert all(sorted(order) == [0, 1, 2] for order in orders) and len({tuple(x) for x in orders}) > 1
    query = make_best_of_3(task, 4)
    payload = o.question_payload(query)
    assert [s["role"] for s in payload["sides"]] == orders[4]
    assert [s["rollout"] for s in payload["sides"]] == [query.items[i].index for i in orders[4]]
    assert WebOracle(task, WebOracleConfig(shuffle_sides=False), seed=11).order(query) == [0, 1, 2]


def test_progress_counts_a_question_by_the_newest_rollout(tmp_path):
    events = [  # a pair scheme may ask about two initial rollouts after a learning rollout
        {"type": "rollout", "index": 0, "phase": "init"},
        {"type": "rollout", "index": 1, "phase": "init"},
        {"type": "rollout", "index": 2, "phase": "learn"},
        {"type": "query", "query": 0, "first": 1, "second": 0},
        {"type": "answer", "query": 0, "answer": "first"},
    ]
    (tmp_path / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    snap = RunProgress(tmp_path).snapshot()
    assert (snap["init_questions"], snap["learning_questions"]) == (0, 1)


def test_host_and_origin_must_name_this_server(oracle, task):
    asker, client = open_question(oracle, task, 0)
    host = client.base.removeprefix("http://")
    port = host.rsplit(":", 1)[1]
    question = f"/api/question?token={client.token}"
    assert client.request("GET", question)[0] == 200
    assert client.request("GET", question, headers={"Host": f"localhost:{port}"})[0] == 200
    for bad in ("evil.example", f"evil.example:{port}", "127.0.0.1:1", f"192.168.1.5:{port}"):
        assert client.request("GET", question, headers={"Host": bad})[0] == 403, bad  # DNS rebinding
    head = {"X-PrefGrasp-Token": client.token}
    for origin in ("http://evil.example", f"http://evil.example:{port}", "null", f"https://{host}"):
        status, _ = client.request("POST", "/api/answer", {"id": 0, "answer": "first"}, {**head, "Origin": origin})
        assert status == 403, origin
    assert asker.thread.is_alive()  # nothing was applied
    status, res = client.request("POST", "/api/answer", {"id": 0, "answer": "first"}, {**head, "Origin": client.base})
    assert status == 200 and asker.result() == "first"


def test_an_answer_before_the_minimum_viewing_time_is_refused(task, tmp_path):
    o = WebOracle(task, WebOracleConfig(min_view_s=0.3), run_dir=tmp_path, stream=io.StringIO())
    try:
        asker, client = open_question(o, task, 0)
        status, res = client.answer(0, "first")
        assert status == 409 and res["status"] == "too early" and asker.thread.is_alive()
        import time

        time.sleep(0.3)
        assert client.answer(0, "second")[1]["status"] == "recorded" and asker.result() == "second"
    finally:
        o.close()


def test_undo_withdraws_the_last_answer_only(oracle, task):
    asker, client = open_question(oracle, task, 0)
    assert client.undo(0)[0] == 409  # nothing answered yet
    client.answer(0, "first")
    asker.result()
    asker, client = open_question(oracle, task, 1)
    client.answer(1, "equal")
    asker.result()
    status, res = client.undo(0)
    assert status == 409 and res["status"] == "not last"
    assert client.question()[1]["last_answered"] == 1
    assert client.undo(1)[1]["status"] == "withdrawn"
    assert client.undo(1)[1]["status"] == "already withdrawn"
    assert oracle.retractions() == [1] and oracle.retractions() == []
    assert client.question()[1]["last_answered"] is None


def test_recorded_is_sent_only_once_the_answer_is_in_the_log(oracle, task, tmp_path, monkeypatch):
    import time

    import prefgrasp_webui.server as server

    log = EventLog(tmp_path / "events.jsonl")
    log.append("start")
    asker, client = open_question(oracle, task, 0)
    t0 = time.monotonic()

    def learner_logs_the_answer():
        asker.result()
        time.sleep(0.3)
        log.append("answer", query=0, answer=asker.answer, sync=True)

    writer = threading.Thread(target=learner_logs_the_answer)
    writer.start()
    status, res = client.answer(0, "first")
    assert status == 200 and res["status"] == "recorded" and time.monotonic() - t0 >= 0.3
    writer.join()
    monkeypatch.setattr(server, "PERSIST_WAIT_S", 0.2)
    asker, client = open_question(oracle, task, 1)
    status, res = client.answer(1, "second")  # the run never logs it: not claimed as recorded
    assert status == 202 and res["status"] == "accepted"
    log.close()
