"""A complete prefgrasp plugin in one file: a query scheme that compares the newest outcome with a random recent one.

To ship it, put it in a package with this in its ``pyproject.toml``::

    [project.entry-points.prefgrasp]
    random-recent = "my_package.plugin_example"

and select it in an experiment config with ``query = {type = "random-recent", window = 20}``.
``tests/test_plugin_example.py`` runs this file through the conformance kit. A complete installable plugin (package,
entry point, tests) to copy is ``examples/plugin_template``; the contract of every kind is ``docs/plugins.md``.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from prefgrasp_core import QueryScheme, hookimpl
from prefgrasp_core.config import StrictModel


class RandomRecentConfig(StrictModel):
    """Parameters, validated when the config is loaded (unknown keys, NaN and out-of-range values are refused)."""

    window: int = Field(20, ge=1, description="choose among the `window` most recent stored outcomes")


class RandomRecentScheme(QueryScheme):
    def __init__(self, config: RandomRecentConfig | None = None):
        self.config = config or RandomRecentConfig()

    def partner(self, new, candidates, view, rng: np.random.Generator):
        if not len(candidates):
            return None
        recent = list(candidates)[-self.config.window :]
        return recent[int(rng.integers(len(recent)))]


@hookimpl
def prefgrasp_register_query_schemes(register):
    # a lazy "module:attr" string would avoid importing anything until the scheme is used; a class works too
    register(
        "random-recent",
        RandomRecentScheme,
        config=RandomRecentConfig,
        summary="compare with a random one of the most recent outcomes",
    )
