"""Session fixtures: the object library and one MuJoCo grasp simulator (compiled scenes are cached)."""

import pytest

from prefgrasp_scene.objects import default_library


@pytest.fixture(scope="session")
def library():
    return default_library()


@pytest.fixture(scope="session")
def sim():
    from prefgrasp_sim_mujoco.backend import MujocoGraspSimulator

    return MujocoGraspSimulator()
