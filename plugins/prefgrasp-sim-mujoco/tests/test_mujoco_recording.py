"""Optional off-screen rendering, which must not change the physics (recorded frames: the conformance checks)."""

import os
import subprocess
import sys
import textwrap

import pytest


def _osmesa_available() -> bool:
    import ctypes.util

    return ctypes.util.find_library("OSMesa") is not None


@pytest.mark.skipif(not _osmesa_available(), reason="libOSMesa not installed (Debian: apt-get install libosmesa6)")
def test_offscreen_rendering_does_not_change_physics(tmp_path):
    """Runs in a subprocess: MUJOCO_GL must be set before mujoco is imported."""
    here = os.path.dirname(__file__)
    code = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {here!r})
        from prefgrasp_scene.testing.grasps import side_omega
        from prefgrasp_scene.grasp import GraspSetup
        from prefgrasp_scene.objects import default_library
        from prefgrasp_sim_mujoco.backend import MujocoConfig, MujocoGraspSimulator
        bottle = default_library(False).get("bottle")
        setup, w = GraspSetup(bottle, "power"), side_omega(bottle)
        plain = MujocoGraspSimulator().execute(setup, w)
        shown = MujocoGraspSimulator(MujocoConfig(render=True, record_every=100, width=64, height=48)).execute(
            setup, w, record=True)
        imgs = shown.frames["images"]
        assert imgs.shape[1:] == (48, 64, 3) and imgs.std() > 1.0, imgs.shape
        assert all(np.array_equal(np.asarray(plain[k]), np.asarray(shown[k])) for k in plain)
        print("OK")
    """)
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "OK" in res.stdout, res.stderr[-2000:]
