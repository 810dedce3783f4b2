"""Entry point: registers the ``ballthrow`` task and its analytic simulator, and (for the web UI, when it is
installed) the task's renderer (imports nothing heavy)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_tasks(register):
    register(
        "ballthrow",
        "prefgrasp_ballthrow.task:BallThrowTask",
        config="prefgrasp_ballthrow.task:BallThrowConfig",
        summary="throw a ball to a goal on a hilly landscape from the left or the right base (thesis §4.1)",
    )


@hookimpl
def prefgrasp_register_simulators(register):
    register(
        "ballthrow-analytic",
        "prefgrasp_ballthrow.task:BallThrowSimulator",
        summary="ballistic flight of the released ball, intersected with the landscape",
    )


@hookimpl(optionalhook=True)  # a hook of the web UI (prefgrasp_webui.hookspecs): optional where it is not installed
def prefgrasp_webui_register_renderers(register):
    register("ballthrow", "prefgrasp_ballthrow.webui:BallThrowRenderer")
