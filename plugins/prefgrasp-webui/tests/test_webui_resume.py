"""End to end without a browser: a scripted person answers through the HTTP API; resume after an unanswered question."""

import shutil

from prefgrasp_core.experiment import resume_experiment, run_experiment
from prefgrasp_core.runs.events import read_events
from prefgrasp_webui.client import WebOracleClient, answer_all
from prefgrasp_webui.oracle import URL_FILE


def by_rule(question):
    """A deterministic person: answers depend on the question id only."""
    return ("first", "second", "equal", "first", "skip")[question["id"] % 5]


def answer_run(run, run_dir):
    client = WebOracleClient.from_run_dir(run_dir, stop=lambda: run.done)
    return answer_all(client, by_rule, stop=lambda: run.done)


def asked(question):
    """(first, second) rollouts of a question as the page got it (sides may be shown in either order)."""
    return tuple(s["rollout"] for s in sorted(question["sides"], key=lambda s: s["role"]))


def qa(events):
    return [
        (e["type"], e.get("query"), e.get("answer"), e.get("first"), e.get("second"))
        for e in events
        if e["type"] in ("query", "answer")
    ]


def test_scripted_person_answers_reach_the_event_log(
    tmp_path, webui_registry, live_oracles, make_config, in_background
):
    out = tmp_path / "run"
    run = in_background(lambda: run_experiment(make_config(rollouts=2), out=out, progress=False))
    seen = answer_run(run, out)
    agg = run.join()
    events = read_events(out / "events.jsonl")
    answers = [(e["query"], e["answer"]) for e in events if e["type"] == "answer"]
    assert answers == [(q["id"], by_rule(q)) for q in seen] and len(answers) == 5
    queries = {e["query"]: (e["first"], e["second"]) for e in events if e["type"] == "query"}
    assert all(queries[q["id"]] == asked(q) for q in seen)
    assert agg["default"]["queries"] == 5 - 1  # the skipped one does not count
    assert not (out / URL_FILE).exists()  # the server is gone with the run


def test_resume_asks_the_unanswered_question_again_and_logs_one_answer(
    tmp_path, webui_registry, live_oracles, make_config, in_background
):
    cfg = make_config(rollouts=2)
    full = tmp_path / "full"
    run = in_background(lambda: run_experiment(cfg, out=full, progress=False))
    answer_run(run, full)
    run.join()
    lines = (full / "events.jsonl").read_text().splitlines(keepends=True)

    # the person walked away at question 2: the log ends with its "query" event, no answer
    cut = next(i for i, line in enumerate(lines) if '"type": "query"' in line and '"query": 2,' in line) + 1
    stopped = tmp_path / "stopped"
    stopped.mkdir()
    shutil.copy(full / "config.toml", stopped / "config.toml")
    (stopped / "events.jsonl").write_text("".join(lines[:cut]))
    logged_q2 = [e for e in read_events(stopped / "events.jsonl") if e["type"] == "query"][-1]
    assert logged_q2["query"] == 2 and not any(
        e["type"] == "answer" and e["query"] == 2 for e in read_events(stopped / "events.jsonl")
    )

    run = in_background(lambda: resume_experiment(stopped, progress=False))
    seen = answer_run(run, stopped)
    run.join()
    assert seen[0]["id"] == 2  # the same question again, the earlier answers were reused
    assert asked(seen[0]) == (logged_q2["first"], logged_q2["second"])
    events = read_events(stopped / "events.jsonl")
    assert [e["query"] for e in events if e["type"] == "answer"] == [0, 1, 2, 3, 4]  # each answer logged once
    assert qa(events) == qa(read_events(full / "events.jsonl"))


def test_the_url_file_is_in_the_run_directory_also_with_a_variant(
    tmp_path, webui_registry, live_oracles, make_config, in_background
):
    cfg = dict(make_config(rollouts=1), variants={"a": {"seed": 6}, "b": {"seed": 7}})
    out = tmp_path / "run"
    run = in_background(lambda: run_experiment(cfg, out=out, progress=False, variants=["a"]))
    client = WebOracleClient.from_run_dir(out, stop=lambda: run.done)  # RUN_DIR/webui.url, as the README says
    trial = out / "variants" / "a" / "trial-0"
    assert (trial / URL_FILE).read_text() == (out / URL_FILE).read_text()
    answer_all(client, by_rule, stop=lambda: run.done)
    run.join()
    assert not (out / URL_FILE).exists() and not (trial / URL_FILE).exists()


def test_an_undo_not_yet_logged_when_the_run_stopped_is_applied_on_resume(
    tmp_path, webui_registry, live_oracles, make_config, in_background
):
    from prefgrasp_webui.withdrawals import WITHDRAWN_FILE

    cfg = make_config(rollouts=3)
    full = tmp_path / "full"
    run = in_background(lambda: run_experiment(cfg, out=full, progress=False))
    answer_run(run, full)
    run.join()
    lines = (full / "events.jsonl").read_text().splitlines(keepends=True)

    # the person answered question 2 and pressed undo; the run stopped before the learner took (and logged) it
    cut = next(i for i, line in enumerate(lines) if '"type": "answer"' in line and '"query": 2,' in line) + 1
    stopped = tmp_path / "stopped"
    stopped.mkdir()
    shutil.copy(full / "config.toml", stopped / "config.toml")
    (stopped / "events.jsonl").write_text("".join(lines[:cut]))
    (stopped / WITHDRAWN_FILE).write_text('{"query": 2}\n{"query": 9}\n{"qu')  # 9: never answered; then torn

    run = in_background(lambda: resume_experiment(stopped, progress=False))
    seen = answer_run(run, stopped)
    run.join()
    events = read_events(stopped / "events.jsonl")
    assert [e["query"] for e in events if e["type"] == "retraction"] == [2]
    again = next(e for e in events if e["type"] == "query" and e["query"] > 2)
    assert again.get("reask_of") == 2 and seen[0]["id"] == again["query"]  # its rollouts are asked again first
    q2 = next(e for e in events if e["type"] == "query" and e["query"] == 2)
    assert {again["first"], again["second"]} == {q2["first"], q2["second"]}


def test_an_undo_is_on_disk_before_the_page_is_told(tmp_path, webui_registry, live_oracles, make_config, in_background):
    from prefgrasp_webui.withdrawals import WITHDRAWN_FILE

    out = tmp_path / "run"
    run = in_background(lambda: run_experiment(make_config(rollouts=2), out=out, progress=False))
    client = WebOracleClient.from_run_dir(out, stop=lambda: run.done)
    undone = []

    def answer_then_undo_question_1(q):
        if q["id"] == 1 and not undone:
            client.answer(1, "first")
            status, res = client.undo(1)
            undone.append((status, res["status"], (out / WITHDRAWN_FILE).read_text()))
        return "first"

    answer_all(client, answer_then_undo_question_1, stop=lambda: run.done)
    run.join()
    assert undone == [(200, "withdrawn", '{"query": 1}\n')]
    assert [e["query"] for e in read_events(out / "events.jsonl") if e["type"] == "retraction"] == [1]
