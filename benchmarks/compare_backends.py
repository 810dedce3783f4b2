"""Lifted-or-not agreement of the grasp backends on the grasping task's demonstrations (12 per grasp type).

    python benchmarks/compare_backends.py

Runs every demonstration on MuJoCo and PyBullet and prints how many each lifts and on how many they agree.
"""
import numpy as np
from prefgrasp_core.plugins import get_registry
reg = get_registry()
from prefgrasp_grasping.task import GraspingTask, GraspingConfig
res = {}
for sim in ("mujoco", "pybullet"):
    task = GraspingTask(GraspingConfig(simulator={"type": sim}), registry=reg)
    out = []
    for k in range(task.n_options):
        for i, (ctx, local, omega) in enumerate(task.demonstrations(k)):
            r = task.execute(i, ctx, local, k, omega)
            out.append(bool(r.success))
    res[sim] = out
a, b = np.array(res["mujoco"]), np.array(res["pybullet"])
print(f"{len(a)} demonstrations: mujoco lifted {a.sum()}, pybullet lifted {b.sum()}, agree {(a == b).sum()}/{len(a)}")
