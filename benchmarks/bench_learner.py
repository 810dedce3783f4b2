"""The learner's own cost per rollout, every part of a step timed, at 100, 500 and 2000 rollouts on one core.

    python benchmarks/bench_learner.py [CONFIG] [--at 100 500 2000] [--window W] [--reference-to N] [--no-reference]
        [--set k=v ...]

Runs one trial of CONFIG (default: examples/ball_throw.toml) for max(--at) learning rollouts with one BLAS thread,
every part of each step timed by :func:`prefgrasp_core.learner.profile.profile_steps`: planning (context, upper-level
choice, omega sampling), the rollout's execution, storing it, the query scheme's choice, the gate, the oracle's
answer (its waiting time, reported apart), the refit after the answer, the policy and reward-model updates, event-log
writes, the scheduled evaluation and the rest. At each size N of --at it prints the mean milliseconds per rollout
of each part over the W rollouts up to N (W defaults to the model-update period m, so that one hyperparameter
refit is shared out, as in a long run) and the learner's full cost: every part but the simulator, the oracle and the
evaluation. Checkpoints and metrics files are not written (the experiment's I/O, not the learner's).

The run uses the learner's settings for many rollouts (:data:`SCALABLE`, each can be changed with ``--set``): the
incremental path (``learner.incremental = true``: growing factors, chord steps, refits after answers deferred to
the next read), hyperparameters re-optimised only once the data grew by a quarter (``learner.refit_growth =
0.25``) and on the evidence of at most 500 data (``learner.refit_subset = 500``). A reference run with the thesis's
learner (incremental off, hyperparameters optimised on all data at every update), in the same process, is timed up
to the sizes of --at not above ``--reference-to`` (default 500) and printed under the table with the ratio of the
learner's costs (``--no-reference`` skips it), with the final evaluation of both runs at that size, so that what the
settings cost in learning is seen beside what they save. The machine's load average is printed before and after: on
a shared machine the wall times include waiting for a core, so the learner's CPU time (``cpu``, its thread's, one
BLAS thread) is printed beside them.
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
SCALABLE = ["learner.incremental=true", "learner.refit_growth=0.25", "learner.refit_subset=500"]
THESIS = {"incremental": False, "refit_growth": 0.0, "refit_subset": None}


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


def _learner_value(raw: dict, key: str):
    return parse_config(raw).learner.model_dump()[key]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "examples" / "ball_throw.toml"))
    ap.add_argument("--at", type=int, nargs="+", default=[100, 500, 2000], help="rollout counts to report")
    ap.add_argument("--window", type=int, help="rollouts averaged at each size (default: model_update_every)")
    ap.add_argument("--reference-to", type=int, default=500, help="time the reference up to this many rollouts")
    ap.add_argument("--no-reference", action="store_true", help="skip the reference run with the thesis's learner")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    sizes = sorted(set(args.at))
    if sizes[0] < 1:
        ap.error("--at: rollout counts must be positive")
    _, raw = load_config(args.config, [])
    raw = {k: v for k, v in raw.items() if k != "variants"}
    main_raw = apply_overrides(raw, [*SCALABLE, *args.set, f"rollouts={sizes[-1]}", "trials=1"])
    ref_sizes = [n for n in sizes if n <= args.reference_to] or sizes[:1]
    window = args.window or parse_config(main_raw).schedule.model_update_every
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        profile, learner, t_init = run(main_raw, Path(tmp), sizes[-1])
        wall = time.perf_counter() - t0
    reference = ref_learner = None
    if not args.no_reference:
        ref_raw = apply_overrides(raw, [*args.set, f"rollouts={ref_sizes[-1]}", "trials=1"])
        ref_raw["learner"] = {**ref_raw.get("learner", {}), **THESIS}
        with tempfile.TemporaryDirectory() as tmp:
            reference, ref_learner, _ = run(ref_raw, Path(tmp), ref_sizes[-1])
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
    print("settings: " + ", ".join(f"{k}={_learner_value(main_raw, k)}" for k in THESIS))
    print(header)
    rows = _rows(profile, sizes, window, parts)
    for row in rows:
        _print_row(row, parts)
    if reference is not None and ref_learner is not None:
        print(f"reference, the thesis's learner: {THESIS} (same process, {ref_sizes[-1]} rollouts)")
        print(header)
        refs = _rows(reference, ref_sizes, window, parts)
        for ref in refs:
            _print_row(ref, parts)
        for ref, row in zip(refs, rows):
            print(
                f"learner cost at {row[0].split('-')[-1].strip()}: reference / these settings = "
                f"{ref[2] / max(row[2], 1e-9):.2f} (wall), {ref[3] / max(row[3], 1e-9):.2f} (CPU)"
            )
        at = ref_sizes[-1]
        ours = next((e for e in learner.evaluations if e.rollouts == at), None)
        theirs = next((e for e in ref_learner.evaluations if e.rollouts == at), None)
        if ours is not None and theirs is not None:
            print(
                f"evaluation at {at} rollouts: mean reward {ours.mean_reward:.3f} with these settings, "
                f"{theirs.mean_reward:.3f} with the reference (one trial each: run-to-run noise included)"
            )
    print("learner = " + " + ".join(LEARNER_PARTS) + " (not rollout, oracle, evaluate); cpu = the learner's CPU time")


if __name__ == "__main__":
    main()
