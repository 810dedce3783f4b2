"""The MuJoCo backend through the core's simulator conformance checks."""

from prefgrasp_core.testing.grasps import side_omega

from prefgrasp_core.scene.grasp import GraspSetup
from prefgrasp_core.scene.objects import default_library
from prefgrasp_core.testing import SimulatorChecks
from prefgrasp_sim_mujoco.backend import MujocoGraspSimulator

_SIM = MujocoGraspSimulator()  # shared: the compiled model is cached, rollouts start from a fresh MjData


class TestMujocoGraspSimulator(SimulatorChecks):
    def make_simulator(self):
        return _SIM

    def make_setup(self):
        bottle = default_library().get("bottle")
        return GraspSetup(bottle, "power"), side_omega(bottle)
