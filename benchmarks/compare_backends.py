"""Grasp backends side by side, in one run: rollouts per second and agreement with MuJoCo on the same grasps.

    python benchmarks/compare_backends.py            # the 48-case differential grid + the 36 demonstrations
    python benchmarks/compare_backends.py --table    # also print the per-case agreement table of each backend

Every installed grasp backend (``mujoco`` is the reference; ``pybullet`` and ``sapien`` when their plugins are
installed) runs the cross-backend grid of :mod:`prefgrasp_scene.testing.differential` (scripted grasps on the six
known objects) and the grasping task's 36 demonstrations. Printed per backend: wall-clock rollouts per second on the
grid (one process, one thread, simulator construction excluded, refused starts not counted as rollouts), real-time
factor (simulated seconds per wall second), the number of grid cases and demonstrations lifted, and the lift
agreement with MuJoCo. Backends run one after the other in this process, so a load on the machine affects them alike;
the ratio column is each backend's rate over MuJoCo's.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from prefgrasp_core.errors import PluginNotFound
from prefgrasp_core.plugins import get_registry
from prefgrasp_scene.grasp import Timings
from prefgrasp_scene.testing.differential import DIFFERENTIAL_CASES, compare, run_cases

BACKENDS = ("mujoco", "pybullet", "sapien")


def _demonstrations(reg, name: str) -> list[bool]:
    from prefgrasp_grasping.task import GraspingConfig, GraspingTask

    task = GraspingTask(GraspingConfig(simulator={"type": name}), registry=reg)
    out = []
    for k in range(task.n_options):
        for i, (ctx, local, omega) in enumerate(task.demonstrations(k)):
            out.append(bool(task.execute(i, ctx, local, k, omega).success))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--table", action="store_true", help="print each backend's per-case table")
    ap.add_argument("--no-demos", action="store_true", help="skip the 36 demonstrations")
    args = ap.parse_args()
    reg = get_registry()
    results, rates, demos = {}, {}, {}
    for name in BACKENDS:
        try:
            factory = reg["simulators"].get(name).load()
        except PluginNotFound as exc:
            print(f"-- {name}: not installed ({exc})")
            continue
        sim = factory()
        with threadpool_limits(1):
            t0 = time.perf_counter()
            results[name] = run_cases(sim)
            wall = time.perf_counter() - t0
            if not args.no_demos:
                demos[name] = _demonstrations(reg, name)
        executed = sum(r.status != "refused" for r in results[name])
        rates[name] = executed / wall
        if hasattr(sim, "close"):
            sim.close()
    if "mujoco" not in results:
        raise SystemExit(
            "the reference backend mujoco is not installed: "
            "pip install plugins/prefgrasp-scene plugins/prefgrasp-sim-mujoco"
        )
    duration = Timings().duration
    print(f"\n{len(DIFFERENTIAL_CASES)} grid cases, {len(next(iter(demos.values()), []))} demonstrations\n")
    head = (
        f"{'backend':10s} {'rollouts/s':>10s} {'vs mujoco':>9s} {'RTF':>6s} {'grid lifted':>11s} "
        f"{'grid agree':>10s} {'demos lifted':>12s} {'demos agree':>11s}"
    )
    print(head)
    print("-" * len(head))
    ref_demo = np.array(demos.get("mujoco", []))
    for name, res in results.items():
        cmp = compare(results["mujoco"], res, ("mujoco", name))
        lifted = sum(r.status == "lift" for r in res)
        d = np.array(demos.get(name, []))
        dl = f"{d.sum()}/{len(d)}" if len(d) else "-"
        da = f"{(d == ref_demo).sum()}/{len(d)}" if len(d) else "-"
        print(
            f"{name:10s} {rates[name]:10.1f} {rates[name] / rates['mujoco']:9.2f} {rates[name] * duration:6.1f} "
            f"{lifted:>5d}/{len(res):<5d} {cmp.agree:>4d}/{len(res):<5d} {dl:>12s} {da:>11s}"
        )
        if args.table and name != "mujoco":
            print(cmp.table())


if __name__ == "__main__":
    main()
