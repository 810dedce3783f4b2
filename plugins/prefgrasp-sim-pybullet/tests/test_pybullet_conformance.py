"""The PyBullet backend through the core's simulator and grasp-backend conformance checks."""

import numpy as np

import prefgrasp_sim_pybullet.backend as backend
from prefgrasp_scene.testing.grasp_checks import GraspSimulatorChecks

_SIM = backend.PyBulletGraspSimulator()  # shared: every rollout resets the simulation and reloads the scene


class TestPyBulletGraspSimulator(GraspSimulatorChecks):
    surface_margin = 0.001  # PyBullet's URDF collision margin on mesh pieces

    def make_simulator(self):
        return _SIM

    def make_other_simulator(self):
        return backend.PyBulletGraspSimulator()  # its own physics server

    def break_the_engine(self, sim, setup, monkeypatch, how):
        """A wrong force on the object: thrown out of the workspace, or NaN everywhere."""
        weight = [1e5, 0.0, 0.0] if how == "workspace" else [np.nan] * 3
        init = backend._Scene.__init__

        def broken(scene, *args, **kw):
            init(scene, *args, **kw)
            scene.weight = weight

        monkeypatch.setattr(backend._Scene, "__init__", broken)
