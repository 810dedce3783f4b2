"""PyBullet against MuJoCo on the cross-backend grid of scripted grasps (prints the agreement table)."""

from prefgrasp_scene.testing.differential import CrossBackendChecks
from test_pybullet_conformance import _SIM


class TestPyBulletAgreesWithMujoco(CrossBackendChecks):
    backend_name = "pybullet"

    def make_simulator(self):
        return _SIM
