"""Session fixtures: the object library and one SAPIEN grasp simulator (closed at the end of the session)."""

import warnings

import pytest

from prefgrasp_scene.objects import default_library

# SAPIEN warns at import that it falls back to its own Vulkan loader; it renders nothing here, so that is harmless.
# Imported once here, quietly: later imports are cached and do not warn again.
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message="Failed to find system libvulkan", category=UserWarning)
    import sapien  # noqa: F401


@pytest.fixture(scope="session")
def library():
    return default_library()


@pytest.fixture(scope="session")
def sim():
    from prefgrasp_sim_sapien.backend import SapienGraspSimulator

    simulator = SapienGraspSimulator()
    yield simulator
    simulator.close()
