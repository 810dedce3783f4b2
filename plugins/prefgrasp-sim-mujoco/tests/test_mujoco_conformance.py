"""The MuJoCo backend through the core's simulator and grasp-backend conformance checks."""

from prefgrasp_scene.testing.grasp_checks import GraspSimulatorChecks
from prefgrasp_sim_mujoco.backend import MujocoGraspSimulator

_SIM = MujocoGraspSimulator()  # shared: the compiled model is cached, rollouts start from a fresh MjData


class TestMujocoGraspSimulator(GraspSimulatorChecks):
    def make_simulator(self):
        return _SIM

    def make_other_simulator(self):
        return MujocoGraspSimulator()

    def break_the_engine(self, sim, setup, monkeypatch, how):
        m = sim.model_for(setup).model
        if how == "workspace":  # a sideways "gravity" of 1000 g throws the object off the table
            m.opt.gravity[:] = [1e4, 0.0, 0.0]
        else:  # absurdly stiff finger servos: MuJoCo blows up (and would reset silently)
            m.actuator_gainprm[:, 0] = 1e9
            m.actuator_biasprm[:, 1] = -1e9
            m.actuator_forcerange[:] = [-1e12, 1e12]
