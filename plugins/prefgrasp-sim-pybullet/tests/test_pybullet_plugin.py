"""The plugin registers the ``pybullet`` simulator lazily; each simulator owns a physics server until closed."""

import numpy as np
import pybullet
import pytest

import prefgrasp_sim_pybullet.plugin as plugin
from prefgrasp_core.errors import BackendError
from prefgrasp_core.testing import isolated_registry
from prefgrasp_scene.grasp import GraspSetup
from prefgrasp_scene.testing.grasps import top_omega
from prefgrasp_sim_pybullet.backend import PyBulletConfig, PyBulletGraspSimulator


def test_registered_lazily_and_loadable():
    reg = isolated_registry([plugin])
    entry = reg["simulators"].get("pybullet")
    assert isinstance(entry.factory, str) and entry.factory.endswith(":PyBulletGraspSimulator")
    assert entry.config_model() is PyBulletConfig
    sim = entry.load()(PyBulletConfig(timestep=0.002))
    try:
        assert isinstance(sim, PyBulletGraspSimulator) and sim.name == "pybullet"
    finally:
        sim.close()


def test_plugin_module_imports_no_pybullet():
    import subprocess
    import sys

    code = "import sys, prefgrasp_sim_pybullet.plugin; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_each_simulator_has_its_own_server_and_close_releases_it(library):
    a, b = PyBulletGraspSimulator(), PyBulletGraspSimulator()
    ids = (a._client._client, b._client._client)
    assert ids[0] != ids[1] and all(pybullet.isConnected(i) for i in ids)
    box = library.get("small_box")
    a.execute(GraspSetup(box, "pinch"), top_omega(box))
    a.close()
    assert not pybullet.isConnected(ids[0]) and pybullet.isConnected(ids[1])
    with pytest.raises(BackendError, match="closed"):
        a.execute(GraspSetup(box, "pinch"), top_omega(box))
    a.close()  # idempotent
    assert np.isfinite(b.execute(GraspSetup(box, "pinch"), top_omega(box))["object_pos_lift"]).all()
    b.close()
