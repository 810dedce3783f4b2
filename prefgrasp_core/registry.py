"""Typed registries of components, filled by plugin hooks.

Factories and config models may be given lazily as ``"module:attr"`` strings: nothing is imported until a component
is used, so ``import prefgrasp_core`` never imports a physics engine. Before importing, the declared requirements are
checked and a missing one raises :class:`~prefgrasp_core.errors.DependencyNotInstalled` with the pip command.
"""

from __future__ import annotations

import difflib
import importlib
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from .errors import DependencyNotInstalled, PluginNotFound, PluginNotInstalled, PrefGraspError

__all__ = ["Entry", "Registry", "ComponentRegistry", "resolve_object"]

_REQ = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(.*)$")


def resolve_object(ref: Any) -> Any:
    """Import ``"package.module:attr"``; any other object is returned unchanged."""
    if not isinstance(ref, str):
        return ref
    module, _, attr = ref.partition(":")
    if not attr:
        raise PrefGraspError(f"lazy reference {ref!r} must look like 'package.module:attribute'")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


@dataclass
class Entry:
    """One registered component."""

    kind: str
    name: str
    factory: Any
    config: Any = None
    requires: tuple[str, ...] = ()
    summary: str = ""
    distribution: str = "prefgrasp-core"
    version: str = ""
    install_hint: str = ""

    def check_requirements(self) -> None:
        """Raise DependencyNotInstalled naming the missing distribution and the command that installs it."""
        for req in self.requires:
            match = _REQ.match(req)
            dist = match.group(1) if match else req
            try:
                metadata.version(dist)
            except metadata.PackageNotFoundError:
                hint = self.install_hint or f"pip install '{req}'"
                raise DependencyNotInstalled(
                    f"{self.kind[:-1] if self.kind.endswith('s') else self.kind} {self.name!r} "
                    f"(from {self.distribution}) needs {req!r}, which is not installed. Install it with: {hint}"
                ) from None

    def load(self) -> Callable[..., Any]:
        self.check_requirements()
        try:
            return resolve_object(self.factory)
        except ImportError as exc:
            raise DependencyNotInstalled(
                f"{self.name!r} (from {self.distribution}) failed to import: {exc}. "
                f"Reinstall it: {self.install_hint or 'pip install ' + self.distribution}"
            ) from exc

    def config_model(self):
        if self.config is None:
            return None
        self.check_requirements()
        return resolve_object(self.config)


class Registry:
    """Components of one kind, by name."""

    def __init__(self, kind: str, known: dict[str, dict[str, Any]] | None = None):
        self.kind = kind
        self._entries: dict[str, Entry] = {}
        self._known = known or {}

    def add(self, entry: Entry) -> None:
        if entry.name in self._entries:
            other = self._entries[entry.name]
            raise PrefGraspError(
                f"{self.kind}: {entry.name!r} is registered twice, by {other.distribution} and by "
                f"{entry.distribution}; uninstall one of them or disable it with PREFGRASP_DISABLE_PLUGINS"
            )
        self._entries[entry.name] = entry

    def names(self) -> list[str]:
        return sorted(self._entries)

    def entries(self) -> list[Entry]:
        return [self._entries[n] for n in self.names()]

    def __contains__(self, name: str) -> bool:
        return name in self._entries

    def get(self, name: str) -> Entry:
        try:
            return self._entries[name]
        except KeyError:
            pass
        installed = ", ".join(f"{e.name} ({e.distribution})" for e in self.entries()) or "none"
        msg = f"no {self.kind[:-1]} named {name!r} is installed. Installed {self.kind}: {installed}."
        close = difflib.get_close_matches(name, self.names() + list(self._known), n=1)
        if close:
            msg += f" Did you mean {close[0]!r}?"
        known = self._known.get(name)
        if known:
            raise PluginNotInstalled(
                f"{self.kind[:-1]} {name!r} is provided by {known['distribution']}, which is not "
                f"installed. Install it with: {known['install']}. Installed {self.kind}: "
                f"{installed}."
            )
        if self._known:
            msg += " Run `prefgrasp plugins --available` to see plugins that can be installed."
        raise PluginNotFound(msg)


class ComponentRegistry:
    """One :class:`Registry` per component kind."""

    def __init__(self, kinds: Iterable[str], known: dict[str, dict[str, dict[str, Any]]] | None = None):
        known = known or {}
        self._by_kind = {kind: Registry(kind, known.get(kind)) for kind in kinds}

    def __getitem__(self, kind: str) -> Registry:
        try:
            return self._by_kind[kind]
        except KeyError:
            raise PrefGraspError(f"unknown component kind {kind!r}; kinds: {sorted(self._by_kind)}") from None

    def all_entries(self) -> list[Entry]:
        return [e for kind in self._by_kind for e in self._by_kind[kind].entries()]
