"""Wall time of an experiment and the learner's own cost per rollout (planning + updates) as rollouts grow.

    python benchmarks/bench_learner.py [CONFIG] [--rollouts N] [--set key=value ...]

Runs one trial of CONFIG (default: examples/ball_throw.toml) with one BLAS thread and prints the total wall time and,
per bucket of 50 rollouts, the mean time the learner spent choosing a rollout (upper- and lower-level policy) and
updating after it (queries' information gain, preference refits, policy and reward-model updates) — the oracle's
answer time excluded. The ball-throwing simulator itself costs ~0.1 ms a throw, so this is the computer's share.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from prefgrasp_core.experiment import run_experiment

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "examples" / "ball_throw.toml"))
    ap.add_argument("--rollouts", type=int)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--bucket", type=int, default=50)
    args = ap.parse_args()
    overrides = list(args.set) + ([f"rollouts={args.rollouts}"] if args.rollouts else []) + ["trials=1"]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        agg = run_experiment(args.config, out=Path(tmp) / "run", overrides=overrides, progress=False)
        wall = time.perf_counter() - t0
        timing = json.loads((Path(tmp) / "run" / "timing.json").read_text())
    rows = timing["per_rollout"]
    final = next(iter(agg.values()))["final"]
    print(f"config: {args.config}  overrides: {overrides}")
    print(f"threads: OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}")
    print(f"wall time of the whole run (init, {len(rows)} rollouts, evaluations, files): {wall:.1f} s")
    print(f"final: {json.dumps(final)}")
    print(f"{'rollouts':>12} {'plan ms':>9} {'update ms':>10} {'total ms':>9}")
    for start in range(0, len(rows), args.bucket):
        chunk = rows[start : start + args.bucket]
        plan = 1000 * np.mean([r["plan_s"] for r in chunk])
        upd = 1000 * np.mean([r["update_s"] for r in chunk])
        print(f"{chunk[0]['rollout']:>5}-{chunk[-1]['rollout']:<6} {plan:9.1f} {upd:10.1f} {plan + upd:9.1f}")


if __name__ == "__main__":
    main()
