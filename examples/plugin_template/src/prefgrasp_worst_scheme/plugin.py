"""Entry point of the plugin: registers its components and imports nothing else (registering must stay cheap)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_query_schemes(register):
    # lazy "module:attr" strings: the scheme's module is imported only when an experiment uses it
    register(
        "worst",
        "prefgrasp_worst_scheme.scheme:WorstScheme",
        config="prefgrasp_worst_scheme.scheme:WorstConfig",
        summary="compare with the stored outcome of lowest predicted reward",
    )
