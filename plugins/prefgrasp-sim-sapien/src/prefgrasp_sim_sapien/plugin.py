"""Entry point: registers the ``sapien`` grasp simulator (imports nothing heavy)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_simulators(register):
    register(
        "sapien",
        "prefgrasp_sim_sapien.backend:SapienGraspSimulator",
        config="prefgrasp_sim_sapien.backend:SapienConfig",
        requires=("sapien>=3.0", "trimesh>=4"),
        summary="grasp rollouts of the neutral five-fingered hand scene in SAPIEN (PhysX on the CPU, physics "
        "only, deterministic)",
        install_hint="pip install prefgrasp-sim-sapien",
    )
