"""Hand-fixed grasps: the demonstrations' omega (thesis §4.2.2) and the contacts s they aim at.

Two canonical approaches, both parameterised by a yaw psi about +z (psi = 0 is the canonical direction):

* side grasps (power, medium wrap): the palm faces +x (rotated by psi), the fingers point along +y, the palm centre
  sits ``gap`` in front of the object's surface at height ``height_frac`` x object height, shifted by ``offset``
  against the finger direction (towards the thumb) so that the object lies between thumb and fingers; the pre-grasp
  is ``back`` behind the grasp along the approach. Thumb contact on the -y side, index contact on the +y side.
* top grasps (pinch): the palm faces down, the fingers point along +x (rotated by psi); the pinch point (palm-frame
  (px, 0.0315, depth): where thumb and index tips meet) is placed at the object's pinch height; the pre-grasp is
  ``back`` above. Thumb contact on the -x side, index contact on the +x side.

For an object lying on its side (:mod:`prefgrasp_scene.rest_poses`) the approaches follow its axis u (its own +z, now
horizontal): a side grasp with ``axis = u`` is the standing one turned with the object -- heights along u from its
origin, the approach at psi = 0 straight down (psi turns it about u), the fingers across u -- so the power and the
medium wrap come from above with the fingers across the long axis; a top grasp with ``height`` (the lying object's
top) and psi across u pinches it across its short axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prefgrasp_core.errors import InvalidData
from prefgrasp_scene.grasp import make_local_context, make_omega, palm_quat_from_axes
from prefgrasp_scene.hand import FINGER_Y, PALM_HALF
from prefgrasp_scene.shapes import quat_to_matrix

from .geometry import PlacedObject

__all__ = ["SideGrasp", "TopGrasp", "scripted_grasp", "DEMO_VARIANTS", "CANDIDATE_HEIGHTS", "approach_kind"]


def approach_kind(grasp_type: str) -> str:
    return "top" if grasp_type == "pinch" else "side"


def _contacts(placed: PlacedObject, centre, axis) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Surface points and normals where rays along +-axis through ``centre`` enter the object (thumb: -axis side)."""
    far = 1.0
    thumb = placed.ray_hit(centre - far * axis, axis)
    index = placed.ray_hit(centre + far * axis, -axis)
    if thumb is None or index is None:
        return None
    return thumb[0], thumb[1], index[0], index[1]


@dataclass(frozen=True)
class SideGrasp:
    height_frac: float = 0.4
    offset: float = 0.015
    gap: float = 0.005
    back: float = 0.08
    yaw: float = 0.0
    axis: tuple[float, float, float] | None = None  # the object's axis u where it lies (unit, horizontal); None: +z

    def plan(self, placed: PlacedObject, base) -> tuple[np.ndarray, np.ndarray]:
        """(omega, s) with ``base`` the object's origin (its base centre when it stands)."""
        base = np.asarray(base, float)
        if self.axis is None:
            u = np.array([0.0, 0.0, 1.0])
            d = np.array([np.cos(self.yaw), np.sin(self.yaw), 0.0])
            f = np.array([-np.sin(self.yaw), np.cos(self.yaw), 0.0])
        else:
            u = np.asarray(self.axis, float) / np.linalg.norm(self.axis)
            down = np.array([0.0, 0.0, -1.0])
            d = np.cos(self.yaw) * down + np.sin(self.yaw) * np.cross(u, down)
            f = np.cross(u, d)
        centre = base + self.height_frac * placed.obj.height * u
        front = placed.ray_hit(centre - d, d)
        cont = _contacts(placed, centre, f)
        if front is None or cont is None:
            raise InvalidData(f"object {placed.obj.name!r} has no surface at height fraction {self.height_frac}")
        depth = float(np.dot(centre - front[0], d))
        grasp = centre - (depth + PALM_HALF[2] + self.gap) * d - self.offset * f
        omega = make_omega(grasp - self.back * d, grasp, palm_quat_from_axes(d, f))
        return omega, make_local_context(*cont)


@dataclass(frozen=True)
class TopGrasp:
    depth: float = 0.09
    px: float = 0.018
    back: float = 0.08
    yaw: float = 0.0
    height: float | None = None  # m, the object's top above ``base`` where it lies; None: its height standing

    def pinch_height(self, height: float) -> float:
        return max(height / 2, height - 0.025)

    def plan(self, placed: PlacedObject, base) -> tuple[np.ndarray, np.ndarray]:
        base = np.asarray(base, float)
        a = np.array([np.cos(self.yaw), np.sin(self.yaw), 0.0])
        q = palm_quat_from_axes([0.0, 0.0, -1.0], a)
        R = quat_to_matrix(q)
        top = placed.obj.height if self.height is None else self.height
        point = base + np.array([0.0, 0.0, self.pinch_height(top)])
        grasp = point - R @ np.array([self.px, FINGER_Y["index"], self.depth])
        cont = _contacts(placed, point, a)
        if cont is None:
            raise InvalidData(f"object {placed.obj.name!r} has no surface at its pinch height")
        return make_omega(grasp + [0.0, 0.0, self.back], grasp, q), make_local_context(*cont)


def scripted_grasp(grasp_type: str, **params):
    return TopGrasp(**params) if approach_kind(grasp_type) == "top" else SideGrasp(**params)


#: Six hand-fixed variants per grasp type; with two known objects each, 12 demonstrations per type (§4.2.2).
DEMO_VARIANTS = {
    "pinch": [dict(depth=d, px=p) for d in (0.085, 0.09, 0.095) for p in (0.016, 0.02)],
    "power": [dict(height_frac=h, offset=o) for h in (0.4, 0.5, 0.6) for o in (0.01, 0.02)],
    "medium_wrap": [dict(height_frac=h, offset=o) for h in (0.3, 0.4, 0.5) for o in (0.01, 0.02)],
}

#: Height fractions (side grasps) and pinch depths (top grasps, m) the placeholder candidates are drawn from.
CANDIDATE_HEIGHTS = {"pinch": (0.085, 0.095), "power": (0.35, 0.65), "medium_wrap": (0.25, 0.55)}
