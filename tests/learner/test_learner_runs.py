"""Runs of the learner end to end on the toy task: reproducibility, resume after a kill, workers."""

import json
import shutil

import pytest

from prefgrasp_core.errors import RunDirectoryError
from prefgrasp_core.runs.events import read_events


def _kill_mid_run(full, killed):
    """A copy of run ``full`` killed mid-way: events up to the middle answer, then a torn line."""
    killed.mkdir()
    shutil.copy(full / "config.toml", killed / "config.toml")
    lines = (full / "events.jsonl").read_text().splitlines(keepends=True)
    answers = [i for i, line in enumerate(lines) if '"type": "answer"' in line]
    cut = answers[len(answers) // 2] + 1
    (killed / "events.jsonl").write_text("".join(lines[:cut]) + lines[cut][: len(lines[cut]) // 2])


def _event_keys(path):
    return [(e["type"], e.get("index"), e.get("query"), e.get("answer")) for e in read_events(path)]


@pytest.mark.parametrize("use_outcome_model", [True, False])
def test_seed_reproduces_and_resume_after_kill_matches(tmp_path, short, run, resume, use_outcome_model):
    cfg = dict(short, use_outcome_model=use_outcome_model)
    full = tmp_path / "full"
    run(cfg, full)
    assert any(e["type"] == "answer" for e in read_events(full / "events.jsonl"))
    killed = tmp_path / "killed"
    _kill_mid_run(full, killed)
    resume(killed)
    a = json.loads((full / "summary.json").read_text())
    assert json.loads((killed / "summary.json").read_text()) == a
    assert _event_keys(full / "events.jsonl") == _event_keys(killed / "events.jsonl")  # nothing lost or doubled
    run(cfg, tmp_path / "again")
    assert json.loads((tmp_path / "again" / "summary.json").read_text()) == a


@pytest.mark.parametrize(
    "query",
    [
        {"type": "best-of-k", "k": 3, "pool": 10},
        {"type": "bald-pair", "pool": 8},
    ],
)
def test_a_run_with_new_questions_resumes_identically(tmp_path, short, run, resume, query):
    cfg = dict(short, query=query, active={"criterion": "mutual-information", "threshold": 0.05})
    full = tmp_path / "full"
    run(cfg, full)
    events = read_events(full / "events.jsonl")
    if query["type"] == "best-of-k":
        assert any(len(e.get("items", [])) == 3 for e in events if e["type"] == "query")
        assert any(isinstance(e["answer"], int) for e in events if e["type"] == "answer")
    killed = tmp_path / "killed"
    _kill_mid_run(full, killed)
    resume(killed)
    assert json.loads((killed / "summary.json").read_text()) == json.loads((full / "summary.json").read_text())

    def questions(path):
        return [
            (e["type"], e.get("query"), e.get("items"), e.get("first"), e.get("second"), e.get("answer"))
            for e in read_events(path)
            if e["type"] in ("query", "answer", "no_query")
        ]

    assert questions(killed / "events.jsonl") == questions(full / "events.jsonl")
    assert _event_keys(killed / "events.jsonl") == _event_keys(full / "events.jsonl")


def test_resume_with_another_k_is_refused(tmp_path, short, run, resume):
    full = tmp_path / "full"
    run(dict(short, query={"type": "best-of-k", "k": 3}), full)
    killed = tmp_path / "killed"
    _kill_mid_run(full, killed)
    config = (killed / "config.toml").read_text()
    assert "k = 3" in config
    (killed / "config.toml").write_text(config.replace("k = 3", "k = 4"))
    with pytest.raises(RunDirectoryError, match="cannot be resumed"):
        resume(killed)


def test_resume_replays_the_gate_limits(tmp_path, short, run, resume):
    """The limits decide from replayed state only: a killed run resumes to the same decisions and summary."""
    short["active"] = {
        "criterion": "mutual-information",
        "threshold": 0.05,
        "min_rollouts_between": 2,
        "max_rollouts_between": 5,
        "budget": 10,
        "stop_when_stable": {"window": 5, "tau": 0.6, "checks": 3},
    }
    # the plain evidence: under the default lengthscale prior the toy task's gains stay below 0.005 bits, so the
    # threshold would decide nothing and the run would not exercise every limit
    short["outcome_model"] = {"lengthscale_prior": "none"}
    full = tmp_path / "full"
    run(short, full)
    killed = tmp_path / "killed"
    _kill_mid_run(full, killed)
    resume(killed)
    assert json.loads((killed / "summary.json").read_text()) == json.loads((full / "summary.json").read_text())
    gate = [(e["type"], e.get("item"), e.get("query"), e.get("reason")) for e in read_events(full / "events.jsonl")]
    again = [(e["type"], e.get("item"), e.get("query"), e.get("reason")) for e in read_events(killed / "events.jsonl")]
    assert gate == again
    assert {"threshold", "max_gap", "min_gap", "stable", "budget"} <= {r for *_, r in gate}  # every limit decided


def test_resume_with_another_seed_is_refused(tmp_path, short, run, resume):
    full = tmp_path / "full"
    run(short, full)
    killed = tmp_path / "killed"
    _kill_mid_run(full, killed)
    config = (killed / "config.toml").read_text()
    (killed / "config.toml").write_text(config.replace("seed = 3", "seed = 4"))
    with pytest.raises(RunDirectoryError, match="cannot be resumed"):
        resume(killed)


def test_results_do_not_depend_on_the_number_of_workers(tmp_path, short, run):
    cfg = dict(
        short,
        rollouts=10,
        trials=2,
        init={"type": "random", "rollouts": 6},
        evaluation={"every": 10, "contexts": 4},
        variants={
            "ours": {},
            "lambda": {"active": {"criterion": "laplace-kl", "threshold": 0.3}},
            "no_orm": {"use_outcome_model": False},
        },
    )
    one = run(cfg, tmp_path / "one", workers=1)
    two = run(cfg, tmp_path / "two", workers=2)
    assert one == two
    for variant in ("ours", "lambda", "no_orm"):
        for trial in (0, 1):
            a = json.loads((tmp_path / "one" / "variants" / variant / f"trial-{trial}" / "summary.json").read_text())
            b = json.loads((tmp_path / "two" / "variants" / variant / f"trial-{trial}" / "summary.json").read_text())
            # the provenance says which code ran (a worker process reads the checkout when it starts), not a result
            a.pop("provenance"), b.pop("provenance")
            assert a == b
    t0 = json.loads((tmp_path / "one" / "variants" / "ours" / "trial-0" / "summary.json").read_text())
    t1 = json.loads((tmp_path / "one" / "variants" / "ours" / "trial-1" / "summary.json").read_text())
    assert t0["curve"] != t1["curve"]  # independent trials get independent streams
    assert (tmp_path / "one" / "figures" / "learning_curves.png").exists()
    assert (tmp_path / "one" / "figures" / "table.md").exists()


def test_run_directory_layout(tmp_path, short, run):
    cfg = dict(short, rollouts=20)
    agg = run(cfg, tmp_path / "run")["default"]
    assert agg["queries"] > 0 and agg["final"]["correct_option_rate"] is not None
    files = {p.name for p in (tmp_path / "run").iterdir()}
    assert {"config.toml", "events.jsonl", "metrics.csv", "summary.json", "timing.json", "checkpoints"} <= files
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["task"] == "toy" and summary["rollouts"] == 20
    assert [c["rollouts"] for c in summary["curve"]] == [0, 10, 20]


def test_summary_records_the_commit_and_the_package_versions(short, run, tmp_path):
    import json
    import subprocess
    from pathlib import Path

    from prefgrasp_core.runs.provenance import provenance

    provenance.cache_clear()  # read the checkout now, not when an earlier test of this process first asked
    run(short, tmp_path / "p")
    prov = json.loads((tmp_path / "p" / "summary.json").read_text())["provenance"]
    assert prov["packages"]["numpy"] and prov["packages"]["prefgrasp-core"]
    repo = Path(__file__).resolve().parents[2]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True)
    if head.returncode == 0:  # a checkout (CI's clean clone is one); an unpacked sdist has no commit to record
        assert prov["git_commit"] == head.stdout.strip()


def test_a_stopped_experiment_is_plotted_from_its_finished_trials(tmp_path, short, run):
    """Without the top-level summary (the experiment was stopped), `prefgrasp plot` aggregates the finished trials,
    the same figures as the full experiment's, and the table says that they are the finished ones."""
    from prefgrasp_core.plots import plot_run

    cfg = dict(short, rollouts=10, trials=2, evaluation={"every": 10, "contexts": 4}, variants={"a": {}, "b": {}})
    run(cfg, tmp_path / "full", workers=1)
    full_table = (tmp_path / "full" / "figures" / "table.md").read_text()
    stopped = tmp_path / "stopped"
    shutil.copytree(tmp_path / "full", stopped)
    for p in [stopped / "summary.json", *stopped.glob("variants/*/summary.json"), *stopped.glob("figures/*")]:
        p.unlink()
    shutil.rmtree(stopped / "variants" / "b" / "trial-1")
    assert {p.name for p in plot_run(stopped)} == {"learning_curves.png", "table.md"}
    table = (stopped / "figures" / "table.md").read_text()
    assert "| a | 2 (finished so far) |" in table and "| b | 1 (finished so far) |" in table
    row_a = next(line for line in full_table.splitlines() if line.startswith("| a |"))
    assert next(line for line in table.splitlines() if line.startswith("| a |")) == row_a.replace(
        "| a | 2 |", "| a | 2 (finished so far) |"
    )
    assert "Measured at commit" in table
