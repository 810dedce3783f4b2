"""The plugin registers the ``mujoco`` simulator lazily and the registry builds it."""

import prefgrasp_sim_mujoco.plugin as plugin
from prefgrasp_core.testing import isolated_registry
from prefgrasp_sim_mujoco.backend import MujocoConfig, MujocoGraspSimulator


def test_registered_lazily_and_loadable():
    reg = isolated_registry([plugin])
    entry = reg["simulators"].get("mujoco")
    assert isinstance(entry.factory, str) and entry.factory.endswith(":MujocoGraspSimulator")
    assert entry.config_model() is MujocoConfig
    sim = entry.load()(MujocoConfig(timestep=0.002))
    assert isinstance(sim, MujocoGraspSimulator) and sim.name == "mujoco"


def test_plugin_module_imports_no_mujoco():
    import subprocess
    import sys

    code = "import sys, prefgrasp_sim_mujoco.plugin; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
