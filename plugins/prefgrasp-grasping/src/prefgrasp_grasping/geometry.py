"""Cheap geometry on the object's convex pieces: ray hits (for candidate contacts) and penetration depths (for the
feasibility check of §3.3.2). numpy only; every piece is convex, so each is an intersection of half-spaces."""

from __future__ import annotations

import numpy as np

from prefgrasp_scene.hand import HandSpec, forward_kinematics
from prefgrasp_scene.shapes import quat_to_matrix

__all__ = ["PlacedObject", "hand_sample_points"]


class PlacedObject:
    """An object's convex pieces as half-spaces ``n . x <= c`` in the world frame: its origin at ``pos``, turned by
    ``yaw`` about +z or, given, by the full orientation ``quat`` (w, x, y, z) (a lying object)."""

    def __init__(self, obj, pos=(0.0, 0.0, 0.0), yaw: float = 0.0, quat=None):
        self.obj = obj
        R = quat_to_matrix([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)] if quat is None else quat)
        self.rotation = R
        self.planes = []
        for shape in obj.shapes:
            mesh = shape.to_trimesh(sections=24)
            normals = mesh.face_normals @ R.T
            points = mesh.triangles[:, 0] @ R.T + np.asarray(pos, float)
            self.planes.append((normals, np.einsum("ij,ij->i", normals, points)))

    def ray_hit(self, origin, direction) -> tuple[np.ndarray, np.ndarray] | None:
        """First entry point (3,) and outward normal (3,) of the ray origin + t direction (t >= 0), or None."""
        o, d = np.asarray(origin, float), np.asarray(direction, float)
        d = d / np.linalg.norm(d)
        best = None
        for normals, c in self.planes:
            nd = normals @ d
            t = (c - normals @ o) / np.where(np.abs(nd) < 1e-12, np.nan, nd)
            entering, leaving = nd < -1e-12, nd > 1e-12
            parallel_out = (np.abs(nd) <= 1e-12) & (normals @ o > c)
            if np.any(parallel_out) or not np.any(entering):
                continue
            k = np.flatnonzero(entering)[np.argmax(t[entering])]
            t_in = t[k]
            t_out = np.min(t[leaving]) if np.any(leaving) else np.inf
            if t_in <= t_out and t_in >= 0 and (best is None or t_in < best[0]):
                best = (t_in, normals[k])
        if best is None:
            return None
        return o + best[0] * d, best[1].copy()

    def penetration(self, points, radii) -> float:
        """Largest depth (m) by which spheres at ``points`` (n, 3) with ``radii`` (n,) reach into a piece.

        Uses the half-space bound max_i (n_i . x - c_i), which never overestimates the distance to a convex piece,
        so the depth is conservative (it may report a touch near an edge that a sphere just misses)."""
        pts = np.asarray(points, float)
        r = np.asarray(radii, float)
        depth = -np.inf
        for normals, c in self.planes:
            signed = np.max(pts @ normals.T - c, axis=1)  # (n,) lower bound of the distance
            depth = max(depth, float(np.max(r - signed)))
        return depth


def hand_sample_points(
    hand: HandSpec, q, palm_pos=(0.0, 0.0, 0.0), palm_quat=(1.0, 0.0, 0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spheres covering the hand at a pose: centres (n, 3), radii (n,), and the palm box's 8 corners (8, 3).

    Capsules are covered by 4 spheres along their axis; the palm box by a 3 x 3 grid of spheres of half its
    thickness on its mid-plane. With the default palm pose, everything is in the palm frame."""
    T = forward_kinematics(hand, q, palm_pos, palm_quat)
    centres, radii = [], []
    for link in hand.links[1:]:
        for shape in link.shapes:
            r, h = shape.size
            axis = quat_to_matrix(shape.quat)[:, 2]
            for a in np.linspace(-h, h, 4):
                local = np.asarray(shape.pos) + a * axis
                centres.append(T[link.name][:3, :3] @ local + T[link.name][:3, 3])
                radii.append(r)
    palm = hand.palm.shapes[0]
    hx, hy, hz = palm.size
    Tp = T[hand.palm.name]
    for x in np.linspace(-hx + hz, hx - hz, 3):
        for y in np.linspace(-hy + hz, hy - hz, 3):
            centres.append(Tp[:3, :3] @ np.array([x, y, 0.0]) + Tp[:3, 3])
            radii.append(hz)
    corners = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = corners @ Tp[:3, :3].T + Tp[:3, 3]
    return np.asarray(centres), np.asarray(radii), corners
