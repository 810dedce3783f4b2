"""Registries for tests that never autoload installed plugins."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from ..plugins import PluginManager
from ..registry import ComponentRegistry

__all__ = ["isolated_registry"]


def isolated_registry(plugins: Iterable[Any] = ()) -> ComponentRegistry:
    """Built-ins plus exactly ``plugins`` (modules or objects with hookimpls); no entry points are loaded."""
    return PluginManager(load_entrypoints=False, extra_plugins=plugins).build_registry()
