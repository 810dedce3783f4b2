"""Collision shapes shared by the hand, the table and the objects (backend-neutral).

A :class:`Shape` is a primitive (box, sphere, capsule, cylinder) or a *convex* mesh, placed in the frame of the link
or object that owns it. Every backend turns shapes into its own geometry; nothing here imports a simulator.

Conventions: sizes are half-extents / radii / half-lengths in metres; capsules and cylinders lie along their local z
axis; quaternions are ``(w, x, y, z)`` and unit norm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from prefgrasp_core.errors import InvalidData

__all__ = [
    "Shape",
    "quat_from_axis_angle",
    "quat_multiply",
    "quat_to_matrix",
    "quat_angle",
    "normalise_quat",
    "IDENTITY_QUAT",
]

IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)
ShapeKind = Literal["box", "sphere", "capsule", "cylinder", "mesh"]


def normalise_quat(q, name: str = "quaternion") -> np.ndarray:
    """Return q / ||q|| as float64 ``(w, x, y, z)``; NaN, inf or (near) zero norm raise InvalidData."""
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (4,):
        raise InvalidData(f"{name} must have 4 entries (w, x, y, z), got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InvalidData(f"{name} contains NaN or inf: {q.tolist()}")
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise InvalidData(f"{name} has zero norm ({q.tolist()}): it names no orientation")
    return q / norm


def quat_from_axis_angle(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a * b (rotate by b, then by a)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_to_matrix(q) -> np.ndarray:
    """(3, 3) rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = normalise_quat(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_angle(a, b) -> float:
    """Rotation angle (rad, in [0, pi]) between two orientations: 2 acos |<a, b>| (sign-invariant)."""
    a, b = normalise_quat(a), normalise_quat(b)
    return float(2.0 * np.arccos(np.clip(abs(float(np.dot(a, b))), 0.0, 1.0)))


@dataclass(frozen=True)
class Shape:
    """One collision shape in its owner's frame.

    ``size``: box (hx, hy, hz) half-extents; sphere (r,); capsule and cylinder (r, half_length) along local z;
    mesh: unused (``vertices`` (n, 3) and ``faces`` (m, 3) of a convex, watertight mesh instead).
    """

    kind: ShapeKind
    size: tuple[float, ...] = ()
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = IDENTITY_QUAT
    vertices: np.ndarray | None = field(default=None, compare=False, repr=False)
    faces: np.ndarray | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        expected = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2, "mesh": 0}
        if self.kind not in expected:
            raise InvalidData(f"unknown shape kind {self.kind!r}; use one of {sorted(expected)}")
        size = np.asarray(self.size, float)
        if size.shape != (expected[self.kind],) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InvalidData(f"{self.kind} needs {expected[self.kind]} positive finite sizes, got {self.size}")
        if self.kind == "mesh":
            if self.vertices is None or self.faces is None or len(self.faces) < 4:
                raise InvalidData("a mesh shape needs vertices and at least 4 faces")
        object.__setattr__(self, "quat", tuple(float(v) for v in normalise_quat(self.quat, "shape orientation")))

    def volume(self) -> float:
        if self.kind == "box":
            return float(8 * np.prod(self.size))
        if self.kind == "sphere":
            return float(4 / 3 * np.pi * self.size[0] ** 3)
        if self.kind == "capsule":
            r, h = self.size
            return float(np.pi * r * r * 2 * h + 4 / 3 * np.pi * r**3)
        if self.kind == "cylinder":
            r, h = self.size
            return float(np.pi * r * r * 2 * h)
        return float(self.to_trimesh(local=True).volume)

    def to_trimesh(self, local: bool = False, sections: int = 32):
        """This shape as a watertight trimesh, in the owner's frame (``local=True``: in the shape's own frame)."""
        import trimesh

        if self.kind == "box":
            mesh = trimesh.creation.box(extents=2 * np.asarray(self.size))
        elif self.kind == "sphere":
            mesh = trimesh.creation.icosphere(subdivisions=3, radius=self.size[0])
        elif self.kind == "capsule":
            mesh = trimesh.creation.capsule(height=2 * self.size[1], radius=self.size[0], count=[sections, sections])
        elif self.kind == "cylinder":
            mesh = trimesh.creation.cylinder(radius=self.size[0], height=2 * self.size[1], sections=sections)
        else:
            mesh = trimesh.Trimesh(np.asarray(self.vertices, float), np.asarray(self.faces, np.int64), process=False)
        if not local:
            T = np.eye(4)
            T[:3, :3] = quat_to_matrix(self.quat)
            T[:3, 3] = self.pos
            mesh = mesh.copy()
            mesh.apply_transform(T)
        return mesh
