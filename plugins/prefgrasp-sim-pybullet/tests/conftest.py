"""Session fixtures: the object library and one PyBullet grasp simulator (closed at the end of the session)."""

import pytest

from prefgrasp_scene.objects import default_library


@pytest.fixture(scope="session")
def library():
    return default_library()


@pytest.fixture(scope="session")
def sim():
    from prefgrasp_sim_pybullet.backend import PyBulletGraspSimulator

    simulator = PyBulletGraspSimulator()
    yield simulator
    simulator.close()
