"""Entry point: registers the ``mujoco`` grasp simulator and depth camera (imports nothing heavy)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_simulators(register):
    register(
        "mujoco",
        "prefgrasp_sim_mujoco.backend:MujocoGraspSimulator",
        config="prefgrasp_sim_mujoco.backend:MujocoConfig",
        requires=("mujoco>=3.2", "trimesh>=4"),
        summary="grasp rollouts of the neutral five-fingered hand scene in MuJoCo (deterministic, CPU)",
        install_hint="pip install prefgrasp-sim-mujoco",
    )


@hookimpl
def prefgrasp_register_depth_cameras(register):
    register(
        "mujoco",
        "prefgrasp_sim_mujoco.camera:MujocoDepthCamera",
        config="prefgrasp_sim_mujoco.depth:DepthCameraConfig",
        requires=("mujoco>=3.2",),
        summary="partial cloud of an object on the table from pinhole cameras, MuJoCo off-screen on the CPU",
        install_hint="pip install prefgrasp-sim-mujoco",
    )
