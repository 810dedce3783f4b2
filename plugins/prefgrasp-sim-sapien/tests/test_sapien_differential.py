"""SAPIEN against MuJoCo on the cross-backend grid of scripted grasps (prints the agreement table)."""

from prefgrasp_scene.testing.differential import CrossBackendChecks
from test_sapien_conformance import _SIM


class TestSapienAgreesWithMujoco(CrossBackendChecks):
    backend_name = "sapien"

    def make_simulator(self):
        return _SIM
