"""The SAPIEN backend through the core's simulator and grasp-backend conformance checks."""

import numpy as np

import prefgrasp_sim_sapien.backend as backend
from prefgrasp_scene.testing.grasp_checks import GraspSimulatorChecks

_SIM = backend.SapienGraspSimulator()  # shared: every rollout builds a fresh PhysX scene


class TestSapienGraspSimulator(GraspSimulatorChecks):
    surface_margin = 0.0  # PhysX rests shapes at zero separation (rest offset 0): no collision margin

    def make_simulator(self):
        return _SIM

    def make_other_simulator(self):
        return backend.SapienGraspSimulator()

    def break_the_engine(self, sim, setup, monkeypatch, how):
        """A wrong force on the object every step: thrown out of the workspace, or NaN everywhere."""
        force = np.array([1e5, 0.0, 0.0] if how == "workspace" else [np.nan] * 3, np.float32)
        step = backend._Scene.step

        def broken(scene, *args, **kw):
            scene.body.add_force_torque(force, np.zeros(3, np.float32))
            step(scene, *args, **kw)

        monkeypatch.setattr(backend._Scene, "step", broken)
