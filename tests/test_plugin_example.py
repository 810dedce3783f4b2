"""The README's plugin example: registered through the hook, validated config, and the conformance kit."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from prefgrasp_core.config import parse_config, resolve_components
from prefgrasp_core.errors import ConfigError
from prefgrasp_core.testing import QuerySchemeChecks

spec = importlib.util.spec_from_file_location(
    "plugin_example", Path(__file__).resolve().parents[1] / "examples" / "plugin_example.py"
)
plugin_example = importlib.util.module_from_spec(spec)
spec.loader.exec_module(plugin_example)


class TestRandomRecent(QuerySchemeChecks):
    def make_scheme(self):
        return plugin_example.RandomRecentScheme()


def test_registered_and_configured(prefgrasp_plugin_registry):
    from prefgrasp_core import hookimpl

    class Task:
        @hookimpl
        def prefgrasp_register_tasks(register):
            register("dummy", "x:y")

    reg = prefgrasp_plugin_registry(plugin_example, Task)
    cfg = parse_config({"task": {"type": "dummy"}, "query": {"type": "random-recent", "window": 5}})
    entry, params = resolve_components(cfg, reg)["query"]
    scheme = entry.load()(params)
    picks = {scheme.partner(99, list(range(50)), None, np.random.default_rng(i)) for i in range(50)}
    assert picks <= set(range(45, 50)) and len(picks) > 1
    with pytest.raises(ConfigError, match="window"):
        resolve_components(
            parse_config({"task": {"type": "dummy"}, "query": {"type": "random-recent", "window": 0}}), reg
        )
