"""The ray executor's speed-up over one worker here: the same experiment run one trial at a time and in parallel.

    python benchmarks/bench_ray.py [CONFIG] [--workers 2] [--rollouts 100] [--trials 2] [--set key=value ...]

Runs CONFIG (default: examples/ball_throw_baselines.toml, its 3 variants, shortened to --trials trials of --rollouts
rollouts) three times: with the local executor and one worker (in this process: the baseline), and on a local Ray
cluster of --workers CPUs (no dashboard, started once, beforehand: its start is printed apart) with one
task in flight and with --workers in flight. It checks that all three give the same summaries and prints wall times
and speed-ups. The machine's load average is printed too: other processes on the cores lower the speed-up.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from prefgrasp_core.config import load_config
from prefgrasp_core.experiment import run_experiment

ROOT = Path(__file__).resolve().parents[1]


def _timed(raw: dict, out: Path, workers: int) -> tuple[float, dict]:
    t0 = time.perf_counter()
    agg = run_experiment(raw, out=out, workers=workers, progress=False)
    return time.perf_counter() - t0, agg


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "examples" / "ball_throw_baselines.toml"))
    ap.add_argument("--workers", type=int, default=2, help="CPUs of the Ray cluster and tasks in flight")
    ap.add_argument("--rollouts", type=int, default=100)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    import ray

    _, raw = load_config(args.config, [*args.set, f"rollouts={args.rollouts}", f"trials={args.trials}"])
    n_jobs = args.trials * max(len(raw.get("variants") or {}), 1)
    print(f"config: {args.config}  {n_jobs} trials of {args.rollouts} rollouts  overrides: {args.set}")
    print(f"cores: {os.cpu_count()}  load average before: {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        base_s, base = _timed({**raw, "executor": {"type": "local"}}, Path(tmp) / "local-1", 1)
        print(f"local executor, 1 worker: {base_s:7.1f} s")
        t0 = time.perf_counter()
        ray.init(
            address="local",
            num_cpus=args.workers,
            include_dashboard=False,
            object_store_memory=128 * 2**20,
            log_to_driver=False,
            logging_level="warning",
        )
        print(f"Ray cluster start ({args.workers} CPUs): {time.perf_counter() - t0:.1f} s (not in the times below)")
        try:
            on_ray = {**raw, "executor": {"type": "ray"}}
            one_s, one = _timed(on_ray, Path(tmp) / "ray-1", 1)
            print(f"ray executor, 1 task in flight: {one_s:7.1f} s")
            par_s, par = _timed(on_ray, Path(tmp) / "ray-n", args.workers)
            print(f"ray executor, {args.workers} tasks in flight: {par_s:7.1f} s")
        finally:
            ray.shutdown()
    same = json.dumps(base, sort_keys=True) == json.dumps(one, sort_keys=True) == json.dumps(par, sort_keys=True)
    print(f"summaries identical across the three runs: {same}")
    print(f"speed-up of Ray with {args.workers} workers over the local executor with 1 worker: {base_s / par_s:.2f}x")
    print(f"speed-up of Ray with {args.workers} workers over Ray with 1 worker: {one_s / par_s:.2f}x")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    if not same:
        raise SystemExit("the summaries differ between executors")


if __name__ == "__main__":
    main()
