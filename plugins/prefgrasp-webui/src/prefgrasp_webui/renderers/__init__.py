"""Per-task renderers: how a rollout becomes an animation in the page.

A renderer has a Python half and a JavaScript half:

* Python (:class:`Renderer`): ``scene(task)`` — JSON that is the same for every rollout of a run (a landscape, a
  table); ``rollout(task, rollout)`` — JSON frames of one rollout, with ``duration`` in seconds of animation time;
  ``describe(task, rollout)`` — caption lines under the animation; ``question`` — the question's wording.
* JavaScript (``drawer_source()``, served as ``/drawers/<drawer>.js``): registers a drawer with
  ``PrefGrasp.registerDrawer(name, {draw(ctx, view)})``; ``view`` holds ``width``, ``height``, ``scene``, this side's
  ``frames``, both sides' frames as ``sides`` (for a common scale) and the animation time ``t`` (seconds).

Both return numbers and numpy arrays freely: the web UI passes them through :func:`to_json_frames` before sending.

Lookup by task name: the renderer a plugin registers through the web UI's hook
``prefgrasp_webui_register_renderers`` (:mod:`prefgrasp_webui.hookspecs`, added to the core's plugin manager, so the
``PREFGRASP_LOAD_PLUGINS`` / ``PREFGRASP_DISABLE_PLUGINS`` switches cover renderers too; the ball-throw plugin ships
its renderer this way), else :class:`GenericRenderer` (outcome features as bars, and the rollout's ``frames`` drawn
as a 2-D path when they are an ``(n, 2)`` array).
"""

from __future__ import annotations

import math
import re
from importlib import resources
from typing import Any

import numpy as np

from prefgrasp_core.errors import PrefGraspError
from prefgrasp_core.registry import resolve_object

from .. import hookspecs

__all__ = ["Renderer", "GenericRenderer", "get_renderer", "registered_renderers", "to_json_frames"]

_DRAWER_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]*$")


def to_json_frames(x: Any, digits: int = 4) -> Any:
    """Arrays and numbers as JSON lists/floats rounded to ``digits``; non-finite numbers become ``None``."""
    if isinstance(x, dict):
        return {str(k): to_json_frames(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_json_frames(v, digits) for v in x]
    if isinstance(x, np.ndarray):
        return to_json_frames(x.tolist(), digits)
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return round(float(x), digits) if math.isfinite(x) else None
    return x


class Renderer:
    """Base renderer; subclasses set ``drawer`` and override what they draw."""

    drawer = "generic"
    question = "Which rollout is better?"

    def scene(self, task) -> dict[str, Any]:
        return {}

    def rollout(self, task, rollout) -> dict[str, Any]:
        return {"duration": 0.0}

    def describe(self, task, rollout) -> list[str]:
        names = tuple(getattr(task, "option_names", ()) or ())
        outcome_names = tuple(getattr(task, "outcome_names", ()) or ())
        option = names[rollout.option] if rollout.option < len(names) else f"option {rollout.option}"
        feats = ", ".join(
            f"{outcome_names[j] if j < len(outcome_names) else f'o{j}'} {float(v):.3g}"
            for j, v in enumerate(np.ravel(rollout.outcome))
        )
        return [f"{option} · rollout {rollout.index}", f"context {rollout.context.key}", feats]

    def drawer_source(self) -> str:
        """The JS drawer; the default reads ``static/drawers/<drawer>.js`` of this package."""
        return resources.files("prefgrasp_webui").joinpath("static", "drawers", f"{self.drawer}.js").read_text("utf-8")


class GenericRenderer(Renderer):
    """Any task: outcome features as bars (common scale across the two sides) and an optional 2-D path."""

    def rollout(self, task, rollout) -> dict[str, Any]:
        path = None
        frames = getattr(rollout, "frames", None)
        if frames is not None:
            arr = np.asarray(frames, dtype=float) if not isinstance(frames, dict) else None
            if arr is not None and arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] >= 2:
                path = arr if np.all(np.isfinite(arr)) else None
        names = list(getattr(task, "outcome_names", ()) or ())
        outcome = np.ravel(rollout.outcome)
        names += [f"o{j}" for j in range(len(names), outcome.size)]
        return to_json_frames(
            {
                "duration": 1.0 if path is not None else 0.0,
                "outcome": outcome,
                "outcome_names": names[: outcome.size],
                "path": path,
            }
        )


def check_drawer_name(name: str) -> str:
    if not isinstance(name, str) or not _DRAWER_NAME.match(name):
        raise PrefGraspError(f"renderer drawer name {name!r} must be lower-case letters, digits, '-' or '_'")
    return name


def _add_hookspecs(pluggy_manager) -> None:
    """Add the web UI's hook to a core plugin manager once (its plugins' implementations are verified then)."""
    caller = getattr(pluggy_manager.hook, "prefgrasp_webui_register_renderers", None)
    if caller is None or not caller.has_spec():
        pluggy_manager.add_hookspecs(hookspecs)


def registered_renderers(plugin_manager=None) -> dict[str, tuple[Any, str]]:
    """``{task name: (renderer factory, plugin name)}`` from the hook, over ``plugin_manager`` (a
    :class:`prefgrasp_core.plugins.PluginManager`; default: the process-wide one)."""
    if plugin_manager is None:
        from prefgrasp_core.plugins import get_plugin_manager

        plugin_manager = get_plugin_manager()
    _add_hookspecs(plugin_manager.pm)
    found: dict[str, tuple[Any, str]] = {}
    for impl in plugin_manager.pm.hook.prefgrasp_webui_register_renderers.get_hookimpls():

        def register(task_name: str, factory: Any, _plugin=impl.plugin_name) -> None:
            if task_name in found:
                raise PrefGraspError(
                    f"plugins {found[task_name][1]!r} and {_plugin!r} both register a web renderer "
                    f"for task {task_name!r}; disable one with PREFGRASP_DISABLE_PLUGINS"
                )
            found[task_name] = (factory, _plugin)

        impl.function(register=register)
    return found


def get_renderer(task_name: str, plugin_manager=None) -> Renderer:
    """The renderer a plugin registers for ``task_name`` (see :func:`registered_renderers`), else the generic one."""
    factory, plugin = registered_renderers(plugin_manager).get(task_name, (None, ""))
    if factory is None:
        return GenericRenderer()
    try:
        renderer = resolve_object(factory)()
    except ImportError as exc:
        raise PrefGraspError(
            f"the web renderer of task {task_name!r} ({factory}, plugin {plugin!r}) failed to import: {exc}"
        ) from exc
    check_drawer_name(renderer.drawer)
    return renderer
