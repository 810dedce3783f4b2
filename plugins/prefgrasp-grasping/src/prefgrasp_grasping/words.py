"""Grasp rollouts and contexts in words, with units, for a person (the web page's captions, the terminal oracle)."""

from __future__ import annotations

import numpy as np

from prefgrasp_scene.grasp import GRASP_TYPES

__all__ = ["grasp_summary", "context_words"]


def context_words(task, context) -> str:
    """ "the bottle at x 0.00 m, y 0.00 m, turned 0°" from a global context's features [x, y, z, yaw, ...]
    ("the rod lying at ..." where it lies on its side)."""
    (x, y, _), yaw = task.pose_of(context)
    lying = " lying" if not task.rest_of(context).standing else ""
    name = str(context.key).replace("_", " ")
    return f"the {name}{lying} at x {x:.2f} m, y {y:.2f} m, turned {np.degrees(yaw):.0f}°"


def grasp_summary(task, rollout) -> list[str]:
    """A rollout in words with units: grasp type, object, lifted or not, displacement (mm) and turn (degrees)."""
    gtype = GRASP_TYPES[rollout.option].replace("_", " ")
    obj = str(rollout.context.key).replace("_", " ")
    lines = [f"{gtype} grasp of the {obj} · rollout {rollout.index}"]
    if not rollout.valid:
        why = (rollout.info or {}).get("error", "not simulated")
        return [*lines, f"not executed: {why}"]
    o = np.ravel(rollout.outcome)
    info = rollout.info or {}
    lifted = info.get("lifted", rollout.success)
    lines.append(
        f"{'lifted and held' if lifted else 'not lifted'} · object rose {1000 * o[1]:.0f} mm "
        f"of the hand's {1000 * task.timings.lift_height:.0f} mm"
    )
    lines.append(f"slid {1000 * o[0]:.0f} mm sideways · turned {np.degrees(o[2]):.0f}°")
    if "contacts_grasp" in info:
        lines.append(f"hand links touching: {info['contacts_grasp']} after closing, {info['contacts_lift']} lifted")
    return lines
