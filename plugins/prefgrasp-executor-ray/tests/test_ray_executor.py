"""The ray executor on one shared local cluster: the Executor contract, the ball-throwing baselines equal to the
local executor's, resume of a partly finished experiment, a failing trial, a lost worker."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import pytest
import ray.cloudpickle

from prefgrasp_core.config import load_config
from prefgrasp_core.errors import ExecutorUnavailable, InvalidData
from prefgrasp_core.experiment import resume_experiment, run_experiment
from prefgrasp_core.testing import ExecutorChecks, toy
from prefgrasp_executor_ray import RayExecutor

ROOT = Path(__file__).resolve().parents[3]

pytestmark = pytest.mark.usefixtures("ray_cluster")
# this module is not importable in Ray's worker processes: its jobs travel by value
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


class TestRayExecutorContract(ExecutorChecks):
    def make_executor(self):
        return RayExecutor()


def _short_baselines() -> dict:
    """examples/ball_throw_baselines.toml, shortened: its 3 variants, 2 trials of 20 rollouts each."""
    _, raw = load_config(
        ROOT / "examples" / "ball_throw_baselines.toml",
        ["trials=2", "rollouts=20", "init.rollouts=6", "evaluation.every=10", "evaluation.contexts=5"],
    )
    return raw


def _trial_summaries(run: Path) -> dict[str, dict]:
    """{trial directory: its summary.json without the provenance} (which code ran, read when a worker started)."""
    out = {}
    for path in sorted(run.glob("variants/*/trial-*/summary.json")):
        summary = json.loads(path.read_text())
        summary.pop("provenance")
        out[str(path.parent.relative_to(run))] = summary
    return out


def test_ball_throw_baselines_on_ray_equal_the_local_executor(tmp_path):
    raw = _short_baselines()
    local = run_experiment(raw, out=tmp_path / "local", progress=False)
    on_ray = run_experiment({**raw, "executor": {"type": "ray"}}, out=tmp_path / "ray", progress=False)
    assert on_ray == local
    assert set(local) == {"ours", "no_orm", "k1"}
    local_summary = json.loads((tmp_path / "local" / "summary.json").read_text())
    assert json.loads((tmp_path / "ray" / "summary.json").read_text()) == local_summary
    trials = _trial_summaries(tmp_path / "local")
    assert len(trials) == 6 and _trial_summaries(tmp_path / "ray") == trials


def _toy(**extra) -> dict:
    return {
        "name": "toy-ray",
        "seed": 5,
        "trials": 3,
        "workers": 2,
        "rollouts": 20,
        "task": {"type": "toy"},
        "init": {"type": "random", "rollouts": 6},
        "schedule": {"policy_update_every": 5, "model_update_every": 10},
        "active": {"criterion": "always"},
        "evaluation": {"every": 10, "contexts": 4},
        "executor": {"type": "ray"},
        **extra,
    }


def test_resume_runs_only_the_unfinished_trials(tmp_path):
    """Trial 0 finished, trial 1 killed mid-run, trial 2 never started: resuming on Ray finishes 1 and 2 as an
    uninterrupted run would and leaves trial 0 untouched."""
    full = tmp_path / "full"
    run_experiment(_toy(), out=full, progress=False, plugins=[toy])
    part = tmp_path / "part"
    shutil.copytree(full, part)
    (part / "summary.json").unlink()
    shutil.rmtree(part / "variants" / "default" / "trial-2")
    killed = part / "variants" / "default" / "trial-1"
    for name in ("summary.json", "timing.json"):
        (killed / name).unlink()
    lines = (killed / "events.jsonl").read_text().splitlines(keepends=True)
    (killed / "events.jsonl").write_text("".join(lines[: len(lines) // 2]) + lines[len(lines) // 2][:20])
    finished = part / "variants" / "default" / "trial-0" / "summary.json"
    stamp = finished.stat().st_mtime_ns

    resumed = resume_experiment(part, progress=False, plugins=[toy])

    assert finished.stat().st_mtime_ns == stamp, "a finished trial was run again"
    assert resumed == run_experiment(_toy(), out=tmp_path / "again", progress=False, plugins=[toy])
    assert _trial_summaries(part) == _trial_summaries(full)


def test_a_failing_trial_is_reported_with_its_trial(tmp_path):
    """A trial's own exception reaches the caller, not retried, with a note naming the trial's directory."""
    cfg = _toy(trials=1, variants={"good": {}, "bad": {"options": [7]}})  # the toy task has 2 options
    with pytest.raises(InvalidData, match="options \\[7\\] do not exist") as exc:
        run_experiment(cfg, out=tmp_path / "run", progress=False, plugins=[toy])
    notes = "\n".join(getattr(exc.value, "__notes__", []))
    assert "job 1" in notes and str(tmp_path / "run" / "variants" / "bad" / "trial-0") in notes


def crash_once(marker: str, value: int) -> int:
    """A job whose first attempt kills its worker process (as an out-of-memory kill would)."""
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return value


def test_a_lost_worker_is_retried(tmp_path):
    marker = str(tmp_path / "crashed")
    assert RayExecutor({"max_retries": 1}).map(crash_once, [(marker, 4)], 1) == [4]
    assert os.path.exists(marker)


def test_a_worker_lost_on_every_try_is_reported_with_its_job(tmp_path):
    marker = str(tmp_path / "crashed")
    with pytest.raises(ExecutorUnavailable, match=f"job 0 \\('{marker}', 4\\) was lost after 0 retries"):
        RayExecutor({"max_retries": 0}).map(crash_once, [(marker, 4)], 1)


def test_relative_run_directories_mean_the_callers_directory(tmp_path, monkeypatch):
    """Trials run in the caller's working directory: a relative --out lands where the local executor puts it."""
    monkeypatch.chdir(tmp_path)  # after the cluster started: its workers started elsewhere
    run_experiment(_toy(trials=2, rollouts=10), out="rel", progress=False, plugins=[toy])
    trials = tmp_path / "rel" / "variants" / "default"
    assert all((trials / t / "summary.json").exists() for t in ("trial-0", "trial-1"))
