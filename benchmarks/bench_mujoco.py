"""Grasp rollouts per second and real-time factor of the MuJoCo grasp backend.

    python benchmarks/bench_mujoco.py [--repeats N]

Runs the grasping task's 36 demonstrations (12 per grasp type on the six known objects) ``repeats`` times through
the MuJoCo backend, after one warm-up pass that compiles the scenes (compile time is printed separately). Prints
rollouts per second, the wall time per rollout, and the real-time factor = simulated time / wall time
(each rollout simulates the 2.5 s grasp protocol at a 2 ms timestep), per grasp type and overall.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time

import numpy as np

from prefgrasp_scene.grasp import GRASP_TYPES


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)

    import mujoco

    import prefgrasp_grasping.plugin as grasping_plugin
    import prefgrasp_sim_mujoco.plugin as mujoco_plugin
    from prefgrasp_core.testing import isolated_registry
    from prefgrasp_grasping.task import GraspingConfig

    registry = isolated_registry([mujoco_plugin, grasping_plugin])
    task = registry["tasks"].get("grasping").load()(GraspingConfig(), registry)
    sim = task.simulator
    plans = {k: task.demonstrations(k) for k in range(task.n_options)}

    t0 = time.perf_counter()
    for obj in task.objects:
        sim.model_for(task.setup_for(task.context_for(obj), 0))
    compile_s = time.perf_counter() - t0

    sim_seconds = task.timings.duration
    print(
        f"mujoco {mujoco.__version__}, timestep {sim.config.timestep * 1e3:.1f} ms, "
        f"{sim_seconds:.1f} s simulated per rollout; compiling {len(task.objects)} scenes took {compile_s:.2f} s"
    )
    total_wall, total_n, successes = 0.0, 0, 0
    for k, demos in plans.items():
        walls = []
        for _ in range(args.repeats):
            for ctx, _local, w in demos:
                t = time.perf_counter()
                traj = sim.execute(task.setup_for(ctx, k), w)
                walls.append(time.perf_counter() - t)
                successes += int(traj["contacts_lift"] >= 2)
        walls = np.asarray(walls)
        total_wall += walls.sum()
        total_n += len(walls)
        print(
            f"  {GRASP_TYPES[k]:12s} {len(walls):4d} rollouts: {len(walls) / walls.sum():6.1f} rollouts/s, "
            f"{1e3 * np.median(walls):6.1f} ms median, real-time factor {sim_seconds / np.median(walls):5.1f}x"
        )
    print(
        f"  overall      {total_n:4d} rollouts: {total_n / total_wall:6.1f} rollouts/s, real-time factor "
        f"{total_n * sim_seconds / total_wall:5.1f}x ({successes}/{total_n} held with >= 2 links)"
    )


if __name__ == "__main__":
    main()
