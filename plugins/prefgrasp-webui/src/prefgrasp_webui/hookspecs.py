"""The web UI's own hook: a task plugin supplies the renderer of its task (added to the core's plugin manager).

A task plugin implements it beside its component hooks, marked optional so that the plugin loads where the web UI
is not installed::

    @hookimpl(optionalhook=True)
    def prefgrasp_webui_register_renderers(register):
        register("ballthrow", "prefgrasp_ballthrow.webui:BallThrowRenderer")

Being an ordinary hook of the ``prefgrasp`` plugin manager, it follows ``PREFGRASP_LOAD_PLUGINS`` and
``PREFGRASP_DISABLE_PLUGINS``: a disabled plugin's renderer is gone and its task is drawn by the generic renderer.
"""

from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("prefgrasp")

__all__ = ["hookspec", "prefgrasp_webui_register_renderers"]


@hookspec
def prefgrasp_webui_register_renderers(register):
    """Register renderers: ``register(task_name, renderer)`` with a zero-argument factory of the renderer (a class,
    or a lazy ``"module:attr"`` string). A renderer has ``drawer`` and ``question`` attributes and the methods
    ``scene(task)``, ``rollout(task, rollout)``, ``describe(task, rollout)`` and ``drawer_source()`` of
    :class:`prefgrasp_webui.renderers.Renderer` (it need not subclass it)."""
