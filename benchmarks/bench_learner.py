"""The learner's own cost per rollout, every part of a step timed, at 100, 500 and 2000 rollouts on one core.

    python benchmarks/bench_learner.py [CONFIG] [--at 100 500 2000] [--window W] [--no-reference] [--set k=v ...]

Runs one trial of CONFIG (default: examples/ball_throw.toml) for max(--at) learning rollouts with one BLAS thread,
every part of each step timed by :func:`prefgrasp_core.learner.profile.profile_steps`: planning (context, upper-level
choice, omega sampling), the rollout's execution, storing it, the query scheme's choice, the gate, the oracle's
answer (its waiting time, reported apart), the refit after the answer, the policy and reward-model updates, event-log
writes, the scheduled evaluation and the rest. At each size N of --at it prints the mean milliseconds per rollout
of each part over the W rollouts up to N (W defaults to the model-update period m, so that one hyperparameter
refit is shared out, as in a long run) and the learner's full cost: every part but the simulator, the oracle and the
evaluation. Checkpoints and metrics files are not written (the experiment's I/O, not the learner's).

The run uses the incremental learner (``learner.incremental = true``); a reference run with it off, in the same
process, is timed up to the smallest size and printed under the table with the ratio of the learner's costs
(``--no-reference`` skips it). The machine's load average is printed before and after: on a shared machine the
wall times include waiting for a core, so the learner's CPU time (``cpu``, its thread's, one BLAS thread) is
printed beside them.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from prefgrasp_core.config import apply_overrides, load_config, parse_config, resolve_components
from prefgrasp_core.learner import HierarchicalLearner
from prefgrasp_core.learner.profile import LEARNER_PARTS, PARTS, profile_steps
from prefgrasp_core.plugins import get_registry
from prefgrasp_core.runs.events import EventLog

ROOT = Path(__file__).resolve().parents[1]


def run(raw: dict, out: Path, rollouts: int, trial: int = 0):
    """(profile, learner, seconds of initialisation) of one trial of ``raw`` run for ``rollouts`` learning rollouts."""
    from threadpoolctl import threadpool_limits

    cfg = parse_config(raw)
    registry = get_registry()
    log = EventLog(out / "events.jsonl")
    learner = HierarchicalLearner(
        cfg, resolve_components(cfg, registry), registry, log, np.random.SeedSequence([cfg.seed, trial]), run_dir=out
    )
    profile = profile_steps(learner)
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        learner.initialise()
        learner.evaluate()
        t_init = time.perf_counter() - t0
        for _ in range(rollouts):
            learner.step()
    log.close()
    return profile, learner, t_init


def _rows(profile, sizes: list[int], window: int, parts: list[str]) -> list[tuple[str, dict[str, float], float, float]]:
    """(label, mean wall ms per part, learner wall ms, learner CPU ms) over the ``window`` rollouts up to each size."""
    rows = []
    for n in sizes:
        lo = max(n - window, 0)
        chunk, cpu = profile.steps[lo:n], profile.cpu_steps[lo:n]
        mean = {p: 1000 * float(np.mean([s[p] for s in chunk])) for p in [*parts, "total"]}
        cpu_ms = 1000 * float(np.mean([sum(s[p] for p in LEARNER_PARTS) for s in cpu]))
        rows.append((f"{lo + 1:>5}-{n:<5}", mean, sum(mean[p] for p in LEARNER_PARTS), cpu_ms))
    return rows


def _print_row(row, parts: list[str]) -> None:
    label, mean, learner_ms, cpu_ms = row
    cells = " ".join(f"{mean[p]:8.2f}" for p in parts)
    print(f"{label} {cells} {learner_ms:8.2f} {mean['total']:8.2f} {cpu_ms:8.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "examples" / "ball_throw.toml"))
    ap.add_argument("--at", type=int, nargs="+", default=[100, 500, 2000], help="rollout counts to report")
    ap.add_argument("--window", type=int, help="rollouts averaged at each size (default: model_update_every)")
    ap.add_argument("--no-reference", action="store_true", help="skip the reference run with incremental off")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    sizes = sorted(set(args.at))
    if sizes[0] < 1:
        ap.error("--at: rollout counts must be positive")
    _, raw = load_config(args.config, args.set)
    raw = {k: v for k, v in raw.items() if k != "variants"}
    main_raw = apply_overrides(raw, [f"rollouts={sizes[-1]}", "trials=1", "learner.incremental=true"])
    window = args.window or parse_config(main_raw).schedule.model_update_every
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        profile, learner, t_init = run(main_raw, Path(tmp), sizes[-1])
        wall = time.perf_counter() - t0
    reference = None
    if not args.no_reference:
        ref_raw = apply_overrides(raw, [f"rollouts={sizes[0]}", "trials=1", "learner.incremental=false"])
        with tempfile.TemporaryDirectory() as tmp:
            reference = run(ref_raw, Path(tmp), sizes[0])[0]
    load_after = os.getloadavg()
    print(f"config: {args.config}  overrides: {args.set}  rollouts: {sizes[-1]}  window: {window}")
    print(f"threads: OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}, BLAS limited to 1")
    print(
        "load average (1, 5, 15 min): before "
        + ", ".join(f"{x:.2f}" for x in load_before)
        + "; after "
        + ", ".join(f"{x:.2f}" for x in load_after)
    )
    print(f"wall time: {wall:.1f} s ({t_init:.1f} s initialisation, {len(learner.rollouts)} rollouts in all)")
    print(f"questions answered: {learner.n_queries - learner.n_skipped}  (ms per rollout, mean over the window)")
    parts = [p for p in PARTS if p != "other"] + ["other"]
    header = f"{'rollouts':>11} " + " ".join(f"{p:>8}" for p in parts) + f" {'learner':>8} {'step':>8} {'cpu':>8}"
    print("learner.incremental = true")
    print(header)
    rows = _rows(profile, sizes, window, parts)
    for row in rows:
        _print_row(row, parts)
    if reference is not None:
        print(f"reference, learner.incremental = false (same process, {sizes[0]} rollouts)")
        print(header)
        ref = _rows(reference, sizes[:1], window, parts)[0]
        _print_row(ref, parts)
        print(
            f"learner cost at {sizes[0]}: incremental off / on = {ref[2] / max(rows[0][2], 1e-9):.2f} (wall), "
            f"{ref[3] / max(rows[0][3], 1e-9):.2f} (CPU)"
        )
    print("learner = " + " + ".join(LEARNER_PARTS) + " (not rollout, oracle, evaluate); cpu = the learner's CPU time")


if __name__ == "__main__":
    main()
