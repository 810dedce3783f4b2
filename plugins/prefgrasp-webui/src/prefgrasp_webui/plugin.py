"""Entry point: registers the ``web`` oracle (imports nothing but the core's hook marker)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_oracles(register):
    register(
        "web",
        "prefgrasp_webui.oracle:WebOracle",
        config="prefgrasp_webui.oracle:WebOracleConfig",
        summary="a person answers in the browser: the two rollouts animated side by side (local HTTP server)",
    )
