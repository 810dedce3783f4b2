"""Emit the grasp scene (table, object, hand) as MJCF: collision geometry only, meshes inline.

The palm is a free body coupled to a kinematic (``mocap``) target body by a weld equality; the grasp protocol moves
the target. Hand bodies are gravity-compensated (``gravcomp=1``). Collision filtering: hand geoms have
``contype=2, conaffinity=1``, table and object ``contype=1, conaffinity=3``, so hand links never collide with each
other but touch the table and the object. Object geoms carry ``priority=1`` so that their friction is the
coefficient of every contact they take part in (see :mod:`.hand`).
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from .hand import HandSpec, Link, default_hand
from .objects import ObjectSpec, Table
from .shapes import IDENTITY_QUAT, Shape

__all__ = ["scene_mjcf", "WELD_SOLREF", "TIMESTEP"]

TIMESTEP = 0.002
WELD_SOLREF = (0.01, 1.0)
HAND_FRICTION = (1.0, 0.005, 0.0001)
TORSIONAL, ROLLING = 0.005, 0.0001
FLOOR_DEPTH = 0.75  # a floor under the table catches objects pushed off it


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.atleast_1d(values))


def _geom(shape: Shape, name: str, attrs: str, meshes: list[str]) -> str:
    base = f'name="{name}" pos="{_f(shape.pos)}" quat="{_f(shape.quat)}" {attrs}'
    if shape.kind == "mesh":
        mesh_name = f"{name}_mesh"
        meshes.append(
            f'<mesh name="{mesh_name}" vertex="{_f(np.ravel(shape.vertices))}" '
            f'face="{" ".join(str(int(i)) for i in np.ravel(shape.faces))}"/>'
        )
        return f'<geom type="mesh" mesh="{mesh_name}" {base}/>'
    return f'<geom type="{shape.kind}" size="{_f(shape.size)}" {base}/>'


def _hand_body(hand: HandSpec, link: Link, children: dict, meshes: list[str], indent: str) -> list[str]:
    lines = [f'{indent}<body name="{link.name}" pos="{_f(link.pos)}" quat="{_f(link.quat)}" gravcomp="1">']
    inner = indent + "  "
    if link.joint is None:
        lines.append(f'{inner}<freejoint name="palm_free"/>')
    else:
        j = link.joint
        lines.append(
            f'{inner}<joint name="{j.name}" type="hinge" axis="{_f(j.axis)}" range="{j.lower} {j.upper}" '
            f'armature="{hand.gains.armature}" limited="true"/>'
        )
    lines.append(
        f'{inner}<inertial pos="{_f(link.centre_of_mass())}" mass="{link.mass:.9g}" '
        f'diaginertia="{_f(link.inertia_diagonal())}"/>'
    )
    for i, shape in enumerate(link.shapes):
        lines.append(
            inner
            + _geom(
                shape,
                f"{link.name}_geom{i}",
                f'contype="2" conaffinity="1" condim="4" friction="{_f(HAND_FRICTION)}"',
                meshes,
            )
        )
    for child in children.get(link.name, []):
        lines += _hand_body(hand, child, children, meshes, inner)
    lines.append(f"{indent}</body>")
    return lines


def scene_mjcf(
    obj: ObjectSpec | None,
    hand: HandSpec | None = None,
    *,
    table: Table | None = None,
    object_pos=(0.0, 0.0, 0.0),
    object_quat=IDENTITY_QUAT,
    palm_pos=(0.0, 0.0, 0.5),
    palm_quat=IDENTITY_QUAT,
    timestep: float = TIMESTEP,
) -> str:
    """The MJCF text of table + object (free body ``object``) + hand (free body ``palm``, target ``palm_target``).

    Finger actuators are ``position`` actuators named like their joints, with the hand's gains and torque limit.
    """
    hand = hand or default_hand()
    table = table or Table()
    meshes: list[str] = []
    body: list[str] = []
    tshape = table.shape()
    body.append(
        f'    <geom name="floor" type="plane" size="2 2 0.1" pos="0 0 {table.top_z - FLOOR_DEPTH}" '
        'contype="1" conaffinity="3"/>'
    )
    body.append(
        "    "
        + _geom(
            tshape,
            "table",
            f'contype="1" conaffinity="3" condim="3" friction="{table.friction} {TORSIONAL} {ROLLING}"',
            meshes,
        )
    )
    if obj is not None:
        body.append(f'    <body name="object" pos="{_f(object_pos)}" quat="{_f(object_quat)}">')
        body.append('      <freejoint name="object_free"/>')
        for i, (shape, m) in enumerate(zip(obj.shapes, obj.piece_masses())):
            body.append(
                "      "
                + _geom(
                    shape,
                    f"object_geom{i}",
                    f'mass="{m:.9g}" contype="1" conaffinity="3" '
                    f'condim="4" priority="1" friction="{obj.friction} {TORSIONAL} {ROLLING}"',
                    meshes,
                )
            )
        body.append("    </body>")
    body.append(f'    <body name="palm_target" mocap="true" pos="{_f(palm_pos)}" quat="{_f(palm_quat)}"/>')
    children: dict[str, list[Link]] = {}
    for link in hand.links[1:]:
        children.setdefault(link.parent, []).append(link)
    palm = hand.palm
    palm_placed = Link(palm.name, None, tuple(palm_pos), tuple(palm_quat), None, palm.shapes, palm.mass)
    body += _hand_body(hand, palm_placed, children, meshes, "    ")
    g = hand.gains
    actuators = [
        f'    <position name="{j.name}" joint="{j.name}" kp="{g.kp}" kv="{g.kv}" '
        f'ctrlrange="{j.lower} {j.upper}" forcerange="{-g.max_torque} {g.max_torque}"/>'
        for j in hand.joints
    ]
    name = quoteattr(f"prefgrasp_{obj.name if obj is not None else 'empty'}")
    return "\n".join(
        [
            f"<mujoco model={name}>",
            '  <compiler angle="radian" autolimits="true"/>',
            f'  <option timestep="{timestep}" integrator="implicitfast" cone="elliptic" impratio="10"/>',
            '  <visual><headlight ambient="0.4 0.4 0.4" diffuse="0.7 0.7 0.7"/></visual>',
            "  <asset>",
            *("    " + m for m in meshes),
            "  </asset>",
            "  <worldbody>",
            *body,
            "  </worldbody>",
            "  <equality>",
            f'    <weld name="palm_drive" body1="palm_target" body2="palm" relpose="0 0 0 1 0 0 0" '
            f'solref="{_f(WELD_SOLREF)}"/>',
            "  </equality>",
            "  <actuator>",
            *actuators,
            "  </actuator>",
            "</mujoco>",
        ]
    )
