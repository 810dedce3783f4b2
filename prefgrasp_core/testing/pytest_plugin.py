"""pytest plugin (entry point ``pytest11``): fixtures for testing prefgrasp plugins.

Each fixture builds its registry with :func:`~prefgrasp_core.testing.isolated_registry`: installed entry-point plugins
are never loaded, so a plugin's tests see the core's built-ins plus exactly the plugin modules they pass.
"""

from __future__ import annotations

import pytest

from .registries import isolated_registry


@pytest.fixture
def prefgrasp_registry():
    """A registry with the core's built-ins only: installed plugins are not loaded."""
    return isolated_registry()


@pytest.fixture
def prefgrasp_plugin_registry():
    """A factory: ``prefgrasp_plugin_registry(plugin, ...)`` -> registry with built-ins plus those plugins."""
    return lambda *plugins: isolated_registry(plugins)


@pytest.fixture
def prefgrasp_use_registry(monkeypatch):
    """Make the process-wide registry (used by run_experiment) an isolated one with the given plugins."""
    from .. import plugins as plugin_module

    def use(*plugins):
        reg = isolated_registry(plugins)
        monkeypatch.setitem(plugin_module._CACHE, "registry", reg)
        return reg

    yield use
    plugin_module.reset()
