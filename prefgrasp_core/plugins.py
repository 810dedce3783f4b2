"""The plugin manager: built-ins and entry-point plugins (group ``prefgrasp``) fill one component registry.

Switches (environment variables):

* ``PREFGRASP_LOAD_PLUGINS`` — comma-separated allow-list of entry-point names; set but empty loads no entry-point
  plugin at all (the way out when an installed plugin breaks at import). Built-ins always load.
* ``PREFGRASP_DISABLE_PLUGINS`` — comma-separated entry-point names never to load.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterable
from importlib import metadata
from typing import Any

import pluggy

from . import hookspecs
from .errors import PrefGraspError
from .known_plugins import known_by_kind
from .registry import ComponentRegistry, Entry

__all__ = [
    "BoundRegister",
    "DEFAULT_PLUGINS",
    "ENTRY_POINT_GROUP",
    "PluginManager",
    "get_plugin_manager",
    "get_registry",
    "reset",
]

ENTRY_POINT_GROUP = "prefgrasp"
DEFAULT_PLUGINS = ("prefgrasp_core.builtins",)


def _env_list(name: str) -> list[str] | None:
    raw = os.environ.get(name)
    if raw is None:
        return None
    return [item.strip() for item in raw.split(",") if item.strip()]


class PluginManager:
    """A pluggy manager plus the distribution each plugin came from."""

    def __init__(self, load_entrypoints: bool = True, extra_plugins: Iterable[Any] = ()):
        self.pm = pluggy.PluginManager("prefgrasp")
        self.pm.add_hookspecs(hookspecs)
        self.distributions: dict[str, tuple[str, str]] = {}
        self.failed: dict[str, str] = {}
        for modname in DEFAULT_PLUGINS:
            self.register(
                importlib.import_module(modname),
                name=modname,
                distribution=("prefgrasp-core", _version("prefgrasp-core")),
            )
        if load_entrypoints:
            self._load_entrypoints()
        for plugin in extra_plugins:
            self.register(plugin)
        self.pm.check_pending()

    def register(self, plugin: Any, name: str | None = None, distribution: tuple[str, str] | None = None) -> str:
        name = self.pm.register(plugin, name=name)
        if name is None:
            raise PrefGraspError(f"plugin {plugin!r} is already registered")
        self.distributions[name] = distribution or ("(in-process)", "")
        return name

    def _load_entrypoints(self) -> None:
        allow = _env_list("PREFGRASP_LOAD_PLUGINS")
        deny = set(_env_list("PREFGRASP_DISABLE_PLUGINS") or [])
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            if (allow is not None and ep.name not in allow) or ep.name in deny:
                continue
            if self.pm.get_plugin(ep.name) is not None:
                continue
            dist = (ep.dist.name, ep.dist.version) if ep.dist is not None else ("?", "")
            try:
                plugin = ep.load()
            except Exception as exc:  # a broken plugin must not take the framework down; report it
                self.failed[ep.name] = f"{dist[0]}: {type(exc).__name__}: {exc}"
                continue
            self.register(plugin, name=ep.name, distribution=dist)

    def build_registry(self) -> ComponentRegistry:
        """Call every ``prefgrasp_register_<kind>`` hook through pluggy and collect what is registered.

        Each entry must record the distribution it comes from, and a pluggy hook call passes the same arguments to
        every implementation. So the hook is called once per implementing plugin, through
        ``pm.subset_hook_caller`` with the other *implementers* removed, and a :class:`BoundRegister` bound to that
        plugin's distribution. Plugins that only wrap the hook (``wrapper=True`` / ``hookwrapper=True``) are kept in
        every subset, so tracing, hookwrappers and ``pm.add_hookcall_monitoring`` see each registration call.
        Plugins are called in pluggy's registration order (built-ins first), as ``get_hookimpls`` lists them.
        """
        registry = ComponentRegistry(hookspecs.KINDS, known=known_by_kind())
        for kind in hookspecs.KINDS:
            hook_name = f"prefgrasp_register_{kind}"
            impls = getattr(self.pm.hook, hook_name).get_hookimpls()
            implementers = [impl.plugin for impl in impls if not (impl.hookwrapper or impl.wrapper)]
            for impl in impls:
                if impl.hookwrapper or impl.wrapper:
                    continue
                others = [p for p in implementers if p is not impl.plugin]
                dist, version = self.distributions.get(impl.plugin_name, ("?", ""))
                self.pm.subset_hook_caller(hook_name, remove_plugins=others)(
                    register=BoundRegister(registry, kind, dist, version)
                )
        return registry


class BoundRegister:
    """The :class:`~prefgrasp_core.hookspecs.Register` callback of one plugin for one kind."""

    def __init__(self, registry: ComponentRegistry, kind: str, distribution: str, version: str):
        self.registry, self.kind, self.distribution, self.version = registry, kind, distribution, version

    def __call__(
        self,
        name: str,
        factory: Any,
        *,
        config: Any = None,
        requires: Iterable[str] = (),
        summary: str = "",
        install_hint: str = "",
    ) -> None:
        self.registry[self.kind].add(
            Entry(
                kind=self.kind,
                name=name,
                factory=factory,
                config=config,
                requires=tuple(requires),
                summary=summary,
                distribution=self.distribution,
                version=self.version,
                install_hint=install_hint,
            )
        )

    def __repr__(self) -> str:
        return f"<register {self.kind} from {self.distribution}>"


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "dev"


_CACHE: dict[str, Any] = {}


def get_plugin_manager() -> PluginManager:
    if "pm" not in _CACHE:
        _CACHE["pm"] = PluginManager()
    return _CACHE["pm"]


def get_registry() -> ComponentRegistry:
    """The process-wide registry: built-ins plus every allowed entry-point plugin (built once, cached)."""
    if "registry" not in _CACHE:
        _CACHE["registry"] = get_plugin_manager().build_registry()
    return _CACHE["registry"]


def reset() -> None:
    """Forget the cached manager and registry (after installing a plugin, or in tests)."""
    _CACHE.clear()
