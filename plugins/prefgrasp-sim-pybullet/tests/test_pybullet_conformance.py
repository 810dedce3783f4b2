"""The PyBullet backend through the core's simulator conformance checks."""

from prefgrasp_core.testing.grasps import side_omega

from prefgrasp_core.scene.grasp import GraspSetup
from prefgrasp_core.scene.objects import default_library
from prefgrasp_core.testing import SimulatorChecks
from prefgrasp_sim_pybullet.backend import PyBulletGraspSimulator

_SIM = PyBulletGraspSimulator()  # shared: every rollout resets the simulation and reloads the scene


class TestPyBulletGraspSimulator(SimulatorChecks):
    def make_simulator(self):
        return _SIM

    def make_setup(self):
        bottle = default_library().get("bottle")
        return GraspSetup(bottle, "power"), side_omega(bottle)
