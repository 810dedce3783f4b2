"""Emit the hand, the table and objects as URDF: collision geometry and inertials only, no ``<visual>``.

SAPIEN asks for a render device for every ``<visual>`` element, so none is written; PyBullet, SAPIEN and MuJoCo all
load these files. Capsules use the ``<capsule radius length>`` element that PyBullet and SAPIEN understand (length
= the cylinder part, along z). Mesh pieces are written as Wavefront OBJ files next to the URDF.

The hand's root link is the palm: load it with a free base and drive it with a constraint (the palm drive of
:mod:`.hand`). Objects are single links with one ``<collision>`` per convex piece and their total mass.
"""

from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr

import numpy as np

from .hand import HandSpec, default_hand
from .objects import ObjectSpec, Table
from .shapes import Shape, quat_to_matrix

__all__ = ["hand_urdf", "object_urdf", "table_urdf", "write_scene_urdfs"]


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.atleast_1d(values))


def _rpy(quat) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (fixed-axis x, y, z) of a unit quaternion."""
    R = quat_to_matrix(quat)
    pitch = float(np.arcsin(-np.clip(R[2, 0], -1, 1)))
    if abs(R[2, 0]) < 1 - 1e-9:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    return roll, pitch, yaw


def _origin(pos, quat) -> str:
    return f'<origin xyz="{_f(pos)}" rpy="{_f(_rpy(quat))}"/>'


def _geometry(shape: Shape, mesh_file: str | None) -> str:
    if shape.kind == "box":
        return f'<box size="{_f(2 * np.asarray(shape.size))}"/>'
    if shape.kind == "sphere":
        return f'<sphere radius="{shape.size[0]:.9g}"/>'
    if shape.kind == "cylinder":
        return f'<cylinder radius="{shape.size[0]:.9g}" length="{2 * shape.size[1]:.9g}"/>'
    if shape.kind == "capsule":
        return f'<capsule radius="{shape.size[0]:.9g}" length="{2 * shape.size[1]:.9g}"/>'
    return f"<mesh filename={quoteattr(mesh_file)}/>"


def _write_obj(shape: Shape, path: str) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        for v in np.asarray(shape.vertices, float):
            fh.write(f"v {v[0]:.9g} {v[1]:.9g} {v[2]:.9g}\n")
        for f in np.asarray(shape.faces, np.int64) + 1:
            fh.write(f"f {f[0]} {f[1]} {f[2]}\n")


def _link(name, shapes, mass, com, inertia, mesh_dir: str | None, prefix: str) -> list[str]:
    lines = [
        f'  <link name="{name}">',
        "    <inertial>",
        f'      <origin xyz="{_f(com)}" rpy="0 0 0"/>',
        f'      <mass value="{mass:.9g}"/>',
        f'      <inertia ixx="{inertia[0]:.9g}" ixy="0" ixz="0" iyy="{inertia[1]:.9g}" iyz="0" '
        f'izz="{inertia[2]:.9g}"/>',
        "    </inertial>",
    ]
    for i, shape in enumerate(shapes):
        mesh_file = None
        if shape.kind == "mesh":
            if mesh_dir is None:
                raise ValueError("mesh pieces need a directory to write their OBJ files to")
            mesh_file = f"{prefix}_{i}.obj"
            _write_obj(shape, os.path.join(mesh_dir, mesh_file))
        lines += [
            "    <collision>",
            "      " + _origin(shape.pos, shape.quat),
            f"      <geometry>{_geometry(shape, mesh_file)}</geometry>",
            "    </collision>",
        ]
    lines.append("  </link>")
    return lines


def hand_urdf(hand: HandSpec | None = None) -> str:
    """The hand: palm root link, 15 revolute finger joints with limits and the actuator torque limit as effort."""
    hand = hand or default_hand()
    lines = ['<?xml version="1.0"?>', f'<robot name="{hand.name}">']
    for link in hand.links:
        lines += _link(link.name, link.shapes, link.mass, link.centre_of_mass(), link.inertia_diagonal(), None, "")
    for link in hand.links[1:]:
        j = link.joint
        lines += [
            f'  <joint name="{j.name}" type="revolute">',
            f'    <parent link="{link.parent}"/>',
            f'    <child link="{link.name}"/>',
            "    " + _origin(link.pos, link.quat),
            f'    <axis xyz="{_f(j.axis)}"/>',
            f'    <limit lower="{j.lower}" upper="{j.upper}" effort="{hand.gains.max_torque}" velocity="10"/>',
            "  </joint>",
        ]
    lines.append("</robot>")
    return "\n".join(lines)


def object_urdf(obj: ObjectSpec, mesh_dir: str) -> str:
    """One link with a collision per convex piece; mesh pieces are written to ``mesh_dir`` as OBJ files.

    Inertia: that of a solid box of the object's bounding extents and mass about the bounding-box centre (an
    approximation; MuJoCo computes the exact inertia of the pieces from the MJCF instead)."""
    com = np.asarray(obj.bounds.mean(axis=0))
    ext = obj.extents
    m = obj.mass
    inertia = (
        m * (ext[1] ** 2 + ext[2] ** 2) / 12,
        m * (ext[0] ** 2 + ext[2] ** 2) / 12,
        m * (ext[0] ** 2 + ext[1] ** 2) / 12,
    )
    lines = ['<?xml version="1.0"?>', f'<robot name="{obj.name}">']
    lines += _link(obj.name, obj.shapes, obj.mass, com, inertia, mesh_dir, obj.name)
    lines.append("</robot>")
    return "\n".join(lines)


def table_urdf(table: Table | None = None) -> str:
    table = table or Table()
    lines = ['<?xml version="1.0"?>', '<robot name="table">']
    lines += _link("table", [table.shape()], 10.0, table.shape().pos, (1.0, 1.0, 1.0), None, "table")
    lines.append("</robot>")
    return "\n".join(lines)


def write_scene_urdfs(
    directory: str, obj: ObjectSpec | None = None, hand: HandSpec | None = None, table: Table | None = None
) -> dict[str, str]:
    """Write ``hand.urdf``, ``table.urdf`` and (if given) ``<object>.urdf`` with its meshes; return their paths."""
    os.makedirs(directory, exist_ok=True)
    paths = {"hand": os.path.join(directory, "hand.urdf"), "table": os.path.join(directory, "table.urdf")}
    with open(paths["hand"], "w", encoding="utf-8") as fh:
        fh.write(hand_urdf(hand))
    with open(paths["table"], "w", encoding="utf-8") as fh:
        fh.write(table_urdf(table))
    if obj is not None:
        paths["object"] = os.path.join(directory, f"{obj.name}.urdf")
        with open(paths["object"], "w", encoding="utf-8") as fh:
            fh.write(object_urdf(obj, directory))
    return paths
