"""How an object rests on the table: standing (its own frame, +z up) or lying on its side where that is stable.

The lying pose of an object is found by :func:`trimesh.poses.compute_stable_poses` on the convex hull of its pieces
(uniform density): among the stable resting poses in which the object's own +z axis lies within
:data:`MAX_LYING_TILT` of the horizontal, the most probable one, if its probability is at least
:data:`MIN_LYING_PROBABILITY` (a sphere or a near-sphere has no face to lie on: none). The pose is then turned about
the vertical so that the object's +z axis points along the world's +x: a lying object's yaw turns its long axis away
from +x.

A rest pose is a rotation ``quat`` (w, x, y, z) applied to the object's frame before the pose's yaw about +z, and the
``offset`` (3,) of the object's origin from its *resting base centre* (the centre of the rotated object's bounding box
in x and y, its lowest point in z) in the rotated frame: an object resting at ``pos`` (the base centre on the table)
with yaw psi has its origin at ``pos + R_z(psi) offset`` and the orientation ``q_z(psi) * quat``. Standing is the
identity with a zero offset (the object frame's base centre is the origin, as everywhere else).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shapes import matrix_to_quat, normalise_quat, quat_multiply, quat_to_matrix

__all__ = ["RestPose", "STANDING", "lying_pose", "rest_pose", "placement", "MAX_LYING_TILT", "MIN_LYING_PROBABILITY"]

MAX_LYING_TILT = np.deg2rad(6.0)  # rad, the object's +z axis at most this far from the horizontal when it lies
MIN_LYING_PROBABILITY = 0.01  # trimesh's probability of the lying pose (the share of random drops that end in it)


@dataclass(frozen=True)
class RestPose:
    """``quat`` (4,): orientation of the object before the yaw; ``offset`` (3,): its origin relative to the resting
    base centre, in the rotated frame (m); ``height``: its top above the table (m; None: standing, the object's
    own height)."""

    quat: np.ndarray
    offset: np.ndarray
    height: float | None = None

    @property
    def standing(self) -> bool:
        return bool(np.allclose(self.quat, [1.0, 0.0, 0.0, 0.0]))


STANDING = RestPose(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))


def rest_pose(obj, quat) -> RestPose:
    """The rest pose of ``obj`` with orientation ``quat`` (before the yaw); the identity is :data:`STANDING`."""
    q = normalise_quat(np.asarray(quat, float), "rest orientation")
    if np.allclose(q, STANDING.quat):
        return STANDING
    key = ("rest", tuple(np.round(q, 12)))
    if key not in obj._cache:
        verts = np.asarray(obj.mesh().vertices, float) @ quat_to_matrix(q).T
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        base = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        obj._cache[key] = RestPose(q, -base, float(hi[2] - lo[2]))
    return obj._cache[key]


def lying_pose(obj) -> RestPose | None:
    """The object's stable lying pose (see the module's docstring), or None if it has none; cached on the object."""
    if "lying" not in obj._cache:
        from trimesh.poses import compute_stable_poses

        transforms, probs = compute_stable_poses(obj.mesh().convex_hull)
        best = None
        for T, p in zip(transforms, probs):
            R = np.asarray(T, float)[:3, :3]
            if abs(R[2, 2]) <= np.sin(MAX_LYING_TILT) and p >= MIN_LYING_PROBABILITY and (best is None or p > best[1]):
                best = (R, p)
        if best is None:
            obj._cache["lying"] = None
        else:
            R = best[0]
            axis = R[:, 2]
            turn = -np.arctan2(axis[1], axis[0])  # the object's +z onto the world's +x
            Rz = np.array([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0.0, 0.0, 1.0]])
            obj._cache["lying"] = rest_pose(obj, matrix_to_quat(Rz @ R))
    return obj._cache["lying"]


def placement(rest: RestPose, pos, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) of the object's origin and its orientation (4,) when it rests in ``rest`` with its base
    centre at ``pos`` and turned by ``yaw`` about +z."""
    qz = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    if rest.standing:
        return np.asarray(pos, float), qz
    return np.asarray(pos, float) + quat_to_matrix(qz) @ rest.offset, normalise_quat(quat_multiply(qz, rest.quat))
