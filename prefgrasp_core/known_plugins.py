"""Reads ``registry.toml``, the checked index of first-party and known plugins.

The file is looked up at ``$PREFGRASP_REGISTRY``, else at the source tree's root (editable installs and checkouts),
else in the copy shipped as package data (``prefgrasp_core/data/registry.toml``, for installs from an index; a test
keeps it byte-equal to the top-level file). Entry points remain the runtime truth; this index only tells users what
else exists and how to install it.
"""

from __future__ import annotations

import importlib
import os
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from .errors import ConfigError

__all__ = [
    "KnownPlugin",
    "PACKAGED_REGISTRY",
    "SOURCE_REGISTRY",
    "load_known_plugins",
    "known_by_kind",
    "registry_path",
    "resolve_conformance_class",
]

#: the top-level registry.toml of a source checkout (absent when the core is installed from an index)
SOURCE_REGISTRY = Path(__file__).resolve().parent.parent / "registry.toml"
#: the copy of the top-level registry.toml shipped with the core
PACKAGED_REGISTRY = Path(__file__).resolve().parent / "data" / "registry.toml"


class KnownPlugin(BaseModel):
    model_config = ConfigDict(extra="forbid")

    distribution: str
    path: str | None = None
    summary: str = ""
    provides: dict[str, list[str]] = Field(default_factory=dict)
    entry_point: str
    #: conformance classes the plugin's tests subclass: names in :mod:`prefgrasp_core.testing` or "module:Class"
    conformance: list[str] = Field(default_factory=list)
    #: "kind:name" -> why that component is not run through its kind's conformance class
    unchecked: dict[str, str] = Field(default_factory=dict)
    notes: str = ""
    #: source paths of libraries it depends on that no package index has (installed in the same pip call, first)
    needs: list[str] = Field(default_factory=list)

    @property
    def install(self) -> str:
        target = self.path or self.distribution
        return "pip install " + " ".join([*self.needs, target])

    def conformance_classes(self) -> list[type]:
        """The classes named in ``conformance`` (imports :mod:`prefgrasp_core.testing`, hence pytest)."""
        return [resolve_conformance_class(name) for name in self.conformance]


def resolve_conformance_class(name: str) -> type:
    """``"TaskChecks"`` (a name in :mod:`prefgrasp_core.testing`) or ``"package.module:Class"`` -> the class."""
    from .registry import resolve_object

    try:
        if ":" in name:
            return resolve_object(name)
        return getattr(importlib.import_module("prefgrasp_core.testing"), name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(
            f"conformance class {name!r} does not exist ({exc}); use a name exported by "
            "prefgrasp_core.testing or 'package.module:Class'"
        ) from None


def registry_path() -> Path | None:
    env = os.environ.get("PREFGRASP_REGISTRY")
    if env:
        return Path(env)
    if SOURCE_REGISTRY.exists():
        return SOURCE_REGISTRY
    return PACKAGED_REGISTRY if PACKAGED_REGISTRY.exists() else None


@lru_cache(maxsize=4)
def _load(path: str | None) -> tuple[KnownPlugin, ...]:
    if path is None:
        return ()
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read the plugin index {path}: {exc}") from exc
    plugins = []
    for i, raw in enumerate(data.get("plugin", [])):
        try:
            plugins.append(KnownPlugin(**raw))
        except Exception as exc:
            raise ConfigError(f"{path}: [[plugin]] #{i + 1} is invalid: {exc}") from exc
    return tuple(plugins)


def load_known_plugins() -> tuple[KnownPlugin, ...]:
    path = registry_path()
    return _load(str(path) if path else None)


def known_by_kind() -> dict[str, dict[str, dict[str, Any]]]:
    """{kind: {component name: {"distribution", "install"}}} from the index."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for plugin in load_known_plugins():
        for kind, names in plugin.provides.items():
            for name in names:
                out.setdefault(kind, {})[name] = {"distribution": plugin.distribution, "install": plugin.install}
    return out
