"""The terminal oracle: one key per question on a real pseudo-terminal, refusal without one, resume."""

import io
import os
import pty
import select
import signal
import sys
import tty

import numpy as np
import pytest

from prefgrasp_core.components.terminal_oracle import (
    TerminalOracle,
    TerminalOracleConfig,
    format_question,
    split_keys,
)
from prefgrasp_core.errors import PrefGraspError
from prefgrasp_core.interfaces import GlobalContext, LocalContext, Query, Rollout


class Task:
    name = "toy"
    option_names = ("left", "right")
    outcome_names = ("distance", "speed")


def rollout(index, option, s, outcome):
    ctx = GlobalContext(key=f"s={s:.2f}", features=np.array([s]))
    return Rollout(
        index=index,
        option=option,
        context=ctx,
        local=LocalContext(s=np.array([s])),
        omega=np.zeros(6),
        outcome=np.asarray(outcome, float),
    )


QUERY = Query(id=4, first=rollout(9, 0, 3.25, [0.5, 7.125]), second=rollout(8, 1, 8.5, [2.0, 9.0]), info_gain=0.21)


class Person(io.StringIO):
    """The screen the oracle writes to; a person who, each time the prompt appears, types the next keys."""

    def __init__(self, master_fd, keys):
        super().__init__()
        self.master, self.keys = master_fd, list(keys)

    def write(self, text):
        n = super().write(text)
        if "Which is better?" in text and self.keys:
            os.write(self.master, self.keys.pop(0).encode())
        return n


@pytest.fixture
def terminal():
    """A pseudo-terminal: (master fd the person types into, slave file the oracle reads as stdin)."""
    master, slave = pty.openpty()
    stdin = os.fdopen(slave, "r")

    def hung(signum, frame):
        raise TimeoutError("the terminal oracle waited for a key that was never typed")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(60)  # a broken test fails instead of blocking the suite
    yield master, stdin
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)
    stdin.close()
    os.close(master)


def test_question_is_a_side_by_side_table():
    text = format_question(QUERY, Task(), precision=2)
    lines = text.splitlines()
    assert "Question 4" in text and "0.21 nats" in text
    header = next(line for line in lines if "[1] LEFT" in line)
    assert header.index("[1] LEFT") < header.index("[2] RIGHT")
    row = {
        line.split()[0]: line.split()[1:]
        for line in lines
        if line.split() and line.split()[0] in ("rollout", "option", "context", "distance", "speed")
    }
    assert row["rollout"] == ["9", "8"]
    assert row["option"] == ["left", "(0)", "right", "(1)"]
    assert row["context"] == ["s=3.25", "s=8.50"]
    assert row["distance"] == ["0.50", "2.00"] and row["speed"] == ["7.12", "9.00"]
    assert "local context" not in text  # the local context equals the global one here


def test_keys_on_a_real_terminal(terminal):
    master, stdin = terminal
    person = Person(master, ["x", "r", "\x1b[C"])  # an unknown key, show again, then the right arrow
    oracle = TerminalOracle(Task(), stdin=stdin, stdout=person)
    assert oracle.ask(QUERY) == "second"
    out = person.getvalue()
    assert out.count("Question 4") == 2 and "unknown key 'x'" in out and out.rstrip().endswith("→ second")


@pytest.mark.parametrize(
    "keys, answer",
    [("1", "first"), ("2", "second"), ("E", "equal"), ("s", "skip"), ("\x1b[D", "first"), ("q2", "second")],
)
def test_each_answer_key(terminal, keys, answer):
    master, stdin = terminal
    assert TerminalOracle(Task(), stdin=stdin, stdout=Person(master, [keys])).ask(QUERY) == answer


def test_keys_typed_before_the_question_are_discarded(terminal):
    master, stdin = terminal
    tty.setcbreak(stdin.fileno())  # so that a single key is readable (and select can see it) without Enter
    os.write(master, b"2")  # pressed while the learner was still working
    # the pty delivers input asynchronously: wait until the key is really queued before the question opens
    assert select.select([stdin], [], [], 5.0)[0]
    assert TerminalOracle(Task(), stdin=stdin, stdout=Person(master, ["e"])).ask(QUERY) == "equal"


def test_end_of_input_raises(terminal):
    master, stdin = terminal
    with pytest.raises(PrefGraspError, match="resume"):
        TerminalOracle(Task(), stdin=stdin, stdout=Person(master, ["\x04"])).ask(QUERY)


def test_refuses_without_a_terminal():
    oracle = TerminalOracle(Task(), stdin=io.StringIO("1\n"), stdout=io.StringIO())
    with pytest.raises(PrefGraspError) as exc:
        oracle.ask(QUERY)
    assert "'web'" in str(exc.value) and "'synthetic'" in str(exc.value)


def test_split_keys_and_bell():
    assert split_keys("\x1b[Dx\x1bOC2") == ["1", "x", "2", "2"]
    out = io.StringIO()
    keys = iter(["s"])
    TerminalOracle(Task(), TerminalOracleConfig(bell=True), stdout=out, read_key=lambda: next(keys)).ask(QUERY)
    assert out.getvalue().startswith("\a")


def test_registered_as_builtin(prefgrasp_registry):
    entry = prefgrasp_registry["oracles"].get("terminal")
    assert entry.load() is TerminalOracle and entry.config_model() is TerminalOracleConfig


def test_run_refuses_at_the_first_question_and_resume_asks_it_again(
    tmp_path, terminal, monkeypatch, prefgrasp_use_registry
):
    ballthrow_plugin = pytest.importorskip("prefgrasp_ballthrow.plugin")
    from prefgrasp_core.experiment import resume_experiment, run_experiment
    from prefgrasp_core.runs.events import read_events

    prefgrasp_use_registry(ballthrow_plugin)
    cfg = {
        "name": "tty",
        "seed": 1,
        "rollouts": 1,
        "task": {"type": "ballthrow"},
        "init": {"type": "random", "rollouts": 2},
        "active": {"criterion": "always"},
        "evaluation": {"every": 1, "contexts": 2},
        "oracle": {"type": "terminal"},
        "outcome_model": {"type": "gp-preference", "n_restarts": 0},
        "parameter_model": {"type": "gp-regression", "n_restarts": 0},
        "upper_policy": {"type": "gp-ucb", "samples": 5},
    }
    out = tmp_path / "run"
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # a batch job
    with pytest.raises(PrefGraspError, match="interactive terminal"):
        run_experiment(cfg, out=out, progress=False)
    events = read_events(out / "events.jsonl")
    assert events[-2]["type"] == "query" and events[-2]["query"] == 0
    assert events[-1]["type"] == "failed" and "interactive terminal" in events[-1]["message"]  # on record
    assert not any(e["type"] == "answer" for e in events)

    master, stdin = terminal
    person = Person(master, ["1", "2", "1", "2"])
    monkeypatch.setattr(sys, "stdin", stdin)
    monkeypatch.setattr(sys, "stdout", person)
    resume_experiment(out, progress=False)
    shown = [line for line in person.getvalue().splitlines() if line.startswith("Question")]
    assert shown == ["Question 0", "Question 1", "Question 2", "Question 3"]
    events = read_events(out / "events.jsonl")
    assert [(e["query"], e["answer"]) for e in events if e["type"] == "answer"] == [
        (0, "first"),
        (1, "second"),
        (2, "first"),
        (3, "second"),
    ]
    assert [e["query"] for e in events if e["type"] == "query"] == [0, 1, 2, 3]
