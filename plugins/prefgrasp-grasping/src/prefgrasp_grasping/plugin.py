"""Entry point: registers the ``grasping`` task and, for the web UI when it is installed, its 3-D renderer (imports
nothing heavy)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_tasks(register):
    register(
        "grasping",
        "prefgrasp_grasping.task:GraspingTask",
        config="prefgrasp_grasping.task:GraspingConfig",
        requires=("trimesh>=4",),
        install_hint="pip install prefgrasp-grasping",
        summary="grasp and lift library objects with a five-fingered hand: pinch, power, medium wrap "
        "(thesis §4.2); runs on a grasp simulator backend, default mujoco",
    )


@hookimpl(optionalhook=True)  # a hook of the web UI (prefgrasp_webui.hookspecs): optional where it is not installed
def prefgrasp_webui_register_renderers(register):
    register("grasping", "prefgrasp_grasping.webui:GraspRenderer")
