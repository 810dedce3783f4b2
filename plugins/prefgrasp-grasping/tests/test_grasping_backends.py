"""The grasping task runs unchanged on every grasp backend: the first demonstration of each type lifts its object."""

import numpy as np
import pytest

import prefgrasp_grasping.plugin as grasping_plugin
import prefgrasp_sim_mujoco.plugin as mujoco_plugin
import prefgrasp_sim_pybullet.plugin as pybullet_plugin
import prefgrasp_sim_sapien.plugin as sapien_plugin
from prefgrasp_core.testing import isolated_registry
from prefgrasp_grasping.task import GraspingConfig
from prefgrasp_scene.grasp import GRASP_TYPES

BACKENDS = {"mujoco": mujoco_plugin, "pybullet": pybullet_plugin, "sapien": sapien_plugin}


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_the_first_demonstration_of_each_type_lifts_its_object(backend):
    reg = isolated_registry([BACKENDS[backend], grasping_plugin])
    task = reg["tasks"].get("grasping").load()(GraspingConfig(simulator={"type": backend}), reg)
    try:
        assert task.simulator.name == backend
        for k, gtype in enumerate(GRASP_TYPES):
            ctx, local, w = task.demonstrations(k)[0]
            r = task.execute(k, ctx, local, k, w, phase="init")
            assert r.valid and r.success, (gtype, ctx.key, r.outcome.tolist())
            assert r.info["simulator"] == backend and r.info["contacts"]["frame"] == "object"
            assert task.true_reward(r) > 3.0 and np.all(np.isfinite(r.outcome))
    finally:
        if hasattr(task.simulator, "close"):
            task.simulator.close()
