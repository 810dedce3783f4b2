"""The five-fingered hand as data: a floating palm and 5 fingers x 3 revolute joints (15 finger joints).

The thesis used a DLR/HIT II hand (5 fingers, 3 joints each). No such model ships on the package index, so the
project describes its own hand of primitive collision shapes, about 1.2x human size, from which URDF and MJCF are
emitted (:mod:`.urdf`, :mod:`.mjcf`).

Palm frame (the frame the motion parameters omega place in the world)::

    origin   centre of the palm box
    +x       from the wrist towards the finger roots
    +z       palm normal, out of the palm's inner face: the side the fingers close towards
    +y       = z cross x

Geometry: the palm is a box of half-extents (0.05, 0.045, 0.015) m. Index, middle, ring and little finger are rooted
on the distal edge (x = +0.05) at y = +0.0315, +0.0105, -0.0105, -0.0315 and point along +x; the thumb is rooted on
the inner face behind the palm centre, at (-0.02, +0.0315, +0.01), in line with the index finger; it points along -x
and opposes the fingers (a thumb in fixed opposition, so that index and thumb tips meet in a pinch). Each finger has
three flexion joints (proximal, middle, distal) whose positive direction curls the finger towards +z; phalanges are
capsules (radii 9.5, 9, 8.5 mm; lengths per finger in ``FINGER_LENGTHS``). There is no abduction joint (a
simplification of the DLR/HIT II, whose fourth joint per finger is coupled anyway).

Actuation (chosen once here, used by every backend): every finger joint is position controlled,
``tau = kp (q_target - q) - kv qdot`` with kp = 1.0 N m/rad, kv = 0.03 N m s/rad, |tau| <= 0.6 N m, joint armature
0.001 kg m^2. The hand is gravity-compensated and its palm follows the task-space target of the grasp protocol
through a stiff 6-DoF coupling (each backend implements it: a weld to a kinematic target in MuJoCo, a constraint
elsewhere). Hand links do not collide with each other. Friction between hand and object is the *object's*
friction coefficient (each backend must make the effective coefficient equal to it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .shapes import IDENTITY_QUAT, Shape, quat_from_axis_angle

__all__ = ["Joint", "Link", "FingerGains", "HandSpec", "default_hand", "forward_kinematics", "FINGERS", "PHALANGES"]

FINGERS = ("thumb", "index", "middle", "ring", "little")
PHALANGES = ("proximal", "middle", "distal")


@dataclass(frozen=True)
class Joint:
    """A revolute joint about ``axis`` (unit, in the child link's frame) with limits in rad."""

    name: str
    axis: tuple[float, float, float]
    lower: float
    upper: float


@dataclass(frozen=True)
class Link:
    """A rigid link. ``pos``/``quat`` place its frame in the parent's frame at joint angle 0."""

    name: str
    parent: str | None
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    joint: Joint | None
    shapes: tuple[Shape, ...]
    mass: float

    def inertia_diagonal(self) -> tuple[float, float, float]:
        """Diagonal inertia (kg m^2) of the link's solid-box bounding approximation about its centre of mass."""
        lo, hi = self.bounds()
        ext = hi - lo
        m = self.mass
        return (
            m * (ext[1] ** 2 + ext[2] ** 2) / 12,
            m * (ext[0] ** 2 + ext[2] ** 2) / 12,
            m * (ext[0] ** 2 + ext[1] ** 2) / 12,
        )

    def centre_of_mass(self) -> np.ndarray:
        lo, hi = self.bounds()
        return (lo + hi) / 2

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        meshes = [s.to_trimesh(sections=8) for s in self.shapes]
        lo = np.min([m.bounds[0] for m in meshes], axis=0)
        hi = np.max([m.bounds[1] for m in meshes], axis=0)
        return lo, hi


@dataclass(frozen=True)
class FingerGains:
    """Position control of every finger joint: tau = kp (q* - q) - kv qdot, clipped to +-max_torque."""

    kp: float = 1.0
    kv: float = 0.03
    max_torque: float = 0.6
    armature: float = 0.001


@dataclass(frozen=True)
class HandSpec:
    """The hand: ``links[0]`` is the palm (the floating base); the other 15 links carry one finger joint each."""

    links: tuple[Link, ...]
    gains: FingerGains = field(default_factory=FingerGains)
    name: str = "prefgrasp_hand"

    @property
    def palm(self) -> Link:
        return self.links[0]

    @property
    def joints(self) -> tuple[Joint, ...]:
        return tuple(link.joint for link in self.links if link.joint is not None)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(link.name for link in self.links)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def joint_limits(self) -> np.ndarray:
        """(n_joints, 2) lower and upper limits (rad)."""
        return np.array([[j.lower, j.upper] for j in self.joints])

    def link(self, name: str) -> Link:
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(name)

    def fingertip_links(self) -> dict[str, str]:
        return {f: f"{f}_distal" for f in FINGERS}


PALM_HALF = (0.05, 0.045, 0.015)
THUMB_ROOT = (-0.02, 0.0315, 0.01)  # on the inner face, behind the palm centre, in line with the index finger
FINGER_Y = {"index": 0.0315, "middle": 0.0105, "ring": -0.0105, "little": -0.0315}
FINGER_LENGTHS = {
    "thumb": (0.040, 0.030, 0.025),
    "index": (0.045, 0.030, 0.025),
    "middle": (0.048, 0.032, 0.025),
    "ring": (0.045, 0.030, 0.025),
    "little": (0.038, 0.025, 0.022),
}
PHALANX_RADII = (0.0095, 0.009, 0.0085)
JOINT_LIMITS = ((-0.2, 1.6), (0.0, 1.7), (0.0, 1.5))
PHALANX_DENSITY = 1100.0  # kg/m^3: plastic-ish phalanges
PALM_MASS = 0.4


def _finger_links(finger: str) -> list[Link]:
    """Three phalanges of one finger, each a capsule from its joint to the next joint."""
    sign = -1.0 if finger == "thumb" else 1.0  # thumb points along -x of the palm
    root = THUMB_ROOT if finger == "thumb" else (PALM_HALF[0], FINGER_Y[finger], 0.0)
    axis = (0.0, 1.0, 0.0) if finger == "thumb" else (0.0, -1.0, 0.0)  # positive angle curls towards +z
    along = quat_from_axis_angle((0, 1, 0), sign * np.pi / 2)  # capsule z axis -> +-x
    links, parent, pos = [], "palm", root
    for i, (phalanx, length, radius, (lo, hi)) in enumerate(
        zip(PHALANGES, FINGER_LENGTHS[finger], PHALANX_RADII, JOINT_LIMITS)
    ):
        capsule = Shape("capsule", (radius, length / 2), pos=(sign * length / 2, 0.0, 0.0), quat=tuple(along))
        name = f"{finger}_{phalanx}"
        links.append(
            Link(
                name=name,
                parent=parent,
                pos=tuple(float(v) for v in pos),
                quat=IDENTITY_QUAT,
                joint=Joint(f"{finger}_j{i + 1}", axis, lo, hi),
                shapes=(capsule,),
                mass=float(PHALANX_DENSITY * capsule.volume()),
            )
        )
        parent, pos = name, (sign * length, 0.0, 0.0)
    return links


def default_hand() -> HandSpec:
    """The project's five-fingered hand (see the module docstring for its geometry and gains)."""
    palm = Link(
        name="palm",
        parent=None,
        pos=(0.0, 0.0, 0.0),
        quat=IDENTITY_QUAT,
        joint=None,
        shapes=(Shape("box", PALM_HALF),),
        mass=PALM_MASS,
    )
    links = [palm]
    for finger in FINGERS:
        links.extend(_finger_links(finger))
    return HandSpec(links=tuple(links))


def forward_kinematics(hand: HandSpec, q, palm_pos, palm_quat) -> dict[str, np.ndarray]:
    """World transforms (4, 4) of every link for finger joint angles ``q`` (n_joints,) and a palm pose."""
    from .shapes import quat_to_matrix

    q = np.asarray(q, float).reshape(-1)
    if q.shape != (hand.n_joints,):
        raise ValueError(f"q must have {hand.n_joints} entries, got {q.shape}")
    angles = dict(zip(hand.joint_names, q))
    T = {}
    for link in hand.links:
        local = np.eye(4)
        local[:3, :3] = quat_to_matrix(link.quat)
        local[:3, 3] = link.pos
        if link.joint is not None:
            rot = np.eye(4)
            rot[:3, :3] = quat_to_matrix(quat_from_axis_angle(link.joint.axis, angles[link.joint.name]))
            local = local @ rot
        if link.parent is None:
            base = np.eye(4)
            base[:3, :3] = quat_to_matrix(palm_quat)
            base[:3, 3] = palm_pos
            T[link.name] = base @ local
        else:
            T[link.name] = T[link.parent] @ local
    return T
