"""Entry point: registers the ``pybullet`` grasp simulator (imports nothing heavy)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_simulators(register):
    register(
        "pybullet",
        "prefgrasp_sim_pybullet.backend:PyBulletGraspSimulator",
        config="prefgrasp_sim_pybullet.backend:PyBulletConfig",
        requires=("pybullet>=3.2", "trimesh>=4"),
        summary="grasp rollouts of the neutral five-fingered hand scene in PyBullet (DIRECT, deterministic, CPU)",
        install_hint="pip install prefgrasp-sim-pybullet",
    )
