"""The plugin registers the ``sapien`` simulator lazily; a simulator builds physics-only scenes and can be closed."""

import subprocess
import sys

import numpy as np
import pytest
from pydantic import ValidationError

import prefgrasp_sim_sapien.plugin as plugin
from prefgrasp_core.errors import BackendError
from prefgrasp_core.testing import isolated_registry
from prefgrasp_scene.grasp import GraspSetup
from prefgrasp_scene.testing.grasps import top_omega
from prefgrasp_sim_sapien.backend import SapienConfig, SapienGraspSimulator


def test_registered_lazily_and_loadable():
    reg = isolated_registry([plugin])
    entry = reg["simulators"].get("sapien")
    assert isinstance(entry.factory, str) and entry.factory.endswith(":SapienGraspSimulator")
    assert entry.config_model() is SapienConfig
    sim = entry.load()(SapienConfig(timestep=0.002))
    try:
        assert isinstance(sim, SapienGraspSimulator) and sim.name == "sapien"
    finally:
        sim.close()


def test_plugin_module_imports_no_sapien():
    code = "import sys, prefgrasp_sim_sapien.plugin; print('sapien' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_config_from_a_dict_and_unknown_keys_refused():
    assert SapienGraspSimulator({"position_iterations": 12}).config.position_iterations == 12
    with pytest.raises(ValidationError):
        SapienConfig(solver_iterations=50)
    with pytest.raises(ValidationError):
        SapienConfig(timestep=float("nan"))


def test_close_refuses_further_rollouts_and_leaves_others_alone(library):
    a, b = SapienGraspSimulator(), SapienGraspSimulator()
    box = library.get("small_box")
    a.close()
    with pytest.raises(BackendError, match="closed"):
        a.execute(GraspSetup(box, "pinch"), top_omega(box))
    a.close()  # idempotent
    assert np.isfinite(b.execute(GraspSetup(box, "pinch"), top_omega(box))["object_pos_lift"]).all()
    b.close()


def test_recorded_frames_use_the_configured_timestep(library):
    box = library.get("small_box")
    sim = SapienGraspSimulator(SapienConfig(timestep=0.004, record_every=5))
    traj = sim.execute(GraspSetup(box, "pinch"), top_omega(box), record=True)
    assert np.allclose(np.diff(traj.frames["times"]), 0.02)
    assert len(traj.frames["times"]) == int(round(2.5 / 0.004)) // 5 + 1  # the protocol lasts 2.5 s


def test_a_rollout_scene_holds_physics_components_only(library):
    """No render system and no visual or render component anywhere: nothing can ask for a render device."""
    from sapien import physx

    from prefgrasp_scene.grasp import GraspProtocol, parse_omega

    bottle = library.get("bottle")
    pose = parse_omega(top_omega(bottle, shift=(0.3, 0.0, 0.0)))
    sim = SapienGraspSimulator()
    sc = sim._build(GraspSetup(bottle, "power"), pose, GraspProtocol(pose, "power").fingers(0.0))
    entities = sc.scene.entities
    assert len(entities) == 2 + 1 + 16  # table, floor, object, 16 hand links
    for entity in entities:
        assert entity.components and all(isinstance(c, physx.PhysxBaseComponent) for c in entity.components), (
            entity.name,
            [type(c).__name__ for c in entity.components],
        )
    assert isinstance(sc.scene.physx_system, physx.PhysxCpuSystem)
    with pytest.raises(RuntimeError, match="no system"):
        sc.scene.get_system("render")
