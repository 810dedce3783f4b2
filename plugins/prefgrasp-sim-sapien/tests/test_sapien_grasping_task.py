"""The grasping task runs unchanged on ``simulator = {type = "sapien"}`` (skipped without the grasping plugin)."""

import numpy as np
import pytest

grasping = pytest.importorskip("prefgrasp_grasping.plugin")

import prefgrasp_sim_sapien.plugin as sapien_plugin  # noqa: E402
from prefgrasp_core.scene.grasp import GRASP_TYPES  # noqa: E402
from prefgrasp_core.testing import isolated_registry  # noqa: E402


@pytest.fixture(scope="module")
def task():
    from prefgrasp_grasping.task import GraspingConfig

    reg = isolated_registry([sapien_plugin, grasping])
    t = reg["tasks"].get("grasping").load()(GraspingConfig(simulator={"type": "sapien"}), reg)
    yield t
    t.simulator.close()


def test_the_first_demonstration_of_each_type_lifts_its_object(task):
    assert task.simulator.name == "sapien"
    for k, gtype in enumerate(GRASP_TYPES):
        ctx, local, w = task.demonstrations(k)[0]
        r = task.execute(k, ctx, local, k, w, phase="init")
        assert r.valid and r.success, (gtype, ctx.key, r.outcome.tolist())
        assert r.info["simulator"] == "sapien" and r.info["contacts"]["frame"] == "object"
        assert task.true_reward(r) > 3.0 and np.all(np.isfinite(r.outcome))
