"""Entry point: registers the ``ray`` executor (imports nothing heavy: Ray is imported when trials are run)."""

from prefgrasp_core import hookimpl

#: the Ray this plugin is tested with (pinned in its pyproject.toml as well)
RAY_REQUIREMENT = "ray==2.60.0"


@hookimpl
def prefgrasp_register_executors(register):
    register(
        "ray",
        "prefgrasp_executor_ray.executor:RayExecutor",
        config="prefgrasp_executor_ray.config:RayExecutorConfig",
        requires=(RAY_REQUIREMENT,),
        summary="trials x variants as Ray tasks: a local cluster started for the run, or an existing one",
    )
