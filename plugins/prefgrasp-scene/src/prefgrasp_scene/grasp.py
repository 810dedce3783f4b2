"""Grasp types, motion parameters omega, local contexts s and the grasp protocol (thesis §4.2.1).

Motion parameters (Eq. in §4.2.1): ``omega = [x_pre (3), x_grasp (3), q_grasp (4)]`` in R^10 -- the pre-grasp and
grasp positions of the palm centre in the world frame (m) and the palm orientation (w, x, y, z) during the grasp.
The quaternion is *normalised before use* (the policies sample it freely, so its norm is not 1); NaN, inf or a norm
below 1e-9 raise InvalidData.

Local context (§4.2.1): ``s = [p_thumb (3), n_thumb (3), p_index (3), n_index (3)]`` in R^12 -- contact position
(world frame, m) and outward surface normal of the object at the thumb's and at the index finger's contact.

Protocol (a sequence of palm and finger targets with timings, identical on every backend):

====================  ========  ================================================================
phase                 duration  targets
====================  ========  ================================================================
``settle``            0.2 s     palm at x_pre with q_grasp, fingers in the type's pre-shape
``approach``          0.5 s     palm moves linearly x_pre -> x_grasp
``close``             0.5 s     fingers move linearly pre-shape -> the type's closed targets
``squeeze``           0.2 s     hold; contacts gamma_grasp counted (and contact points taken) at its end
``lift``              0.6 s     palm moves up by ``lift_height`` = 0.15 m
``hold``              0.5 s     hold in the air; contacts gamma_lift and the object pose at its end
====================  ========  ================================================================

The palm orientation is q_grasp throughout. The closed finger targets lie beyond contact for the objects a type is
meant for, so the position controllers squeeze (see :class:`~.hand.FingerGains`).

A rollout must start with the hand *outside* the object and the table: a backend refuses (InvalidRollout) a start
in which any hand link penetrates either by more than :data:`START_PENETRATION_TOLERANCE`. A simulator that
starts interpenetrated pushes the bodies apart with penalty forces, which can squeeze an object into the closing
fingers and "lift" it with a hand that could never have got there (samples of the initial pinch policy, made
for 4-cm objects, start inside the 21-cm bottle and "lift" it about two times in three). An approach that only
*passes through* the object is simulated: the hand then pushes the object, as a real one would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prefgrasp_core.errors import InvalidData

from .shapes import normalise_quat

__all__ = [
    "GRASP_TYPES",
    "FINGER_TARGETS",
    "GraspPose",
    "parse_omega",
    "make_omega",
    "LOCAL_CONTEXT_NAMES",
    "make_local_context",
    "split_local_context",
    "Timings",
    "GraspProtocol",
    "GraspSetup",
    "palm_quat_from_axes",
    "START_PENETRATION_TOLERANCE",
    "rollout_protocol",
]

GRASP_TYPES = ("pinch", "power", "medium_wrap")
START_PENETRATION_TOLERANCE = 0.005  # m; hand-object or hand-table overlap allowed at the start of a rollout

# Per finger (thumb, index, middle, ring, little) the angles of joints 1..3 (rad): (pre-shape, closed).
_T = {
    "pinch": {
        "thumb": ((0.5, 0.2, 0.1), (1.4, 0.8, 0.5)),
        "index": ((0.4, 0.2, 0.1), (1.3, 0.8, 0.6)),
        "middle": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        "ring": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        "little": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    },
    # power (large diameter): the thumb opposes, the fingers close to a ~7 cm cylinder and squeeze larger ones
    "power": {f: ((0.15, 0.1, 0.05), (1.2, 1.0, 0.8)) for f in ("thumb", "index", "middle", "ring", "little")},
    # medium wrap: the fingers curl tightly towards the palm, the thumb stays adducted (hardly flexed)
    "medium_wrap": {
        "thumb": ((0.2, 0.1, 0.0), (0.6, 0.3, 0.2)),
        **{f: ((0.3, 0.2, 0.1), (1.6, 1.7, 1.4)) for f in ("index", "middle", "ring", "little")},
    },
}
#: ``FINGER_TARGETS[type] = (preshape (15,), closed (15,))`` in the hand's joint order (thumb_j1 ... little_j3).
FINGER_TARGETS = {
    t: (
        np.array([a for f in ("thumb", "index", "middle", "ring", "little") for a in _T[t][f][0]]),
        np.array([a for f in ("thumb", "index", "middle", "ring", "little") for a in _T[t][f][1]]),
    )
    for t in GRASP_TYPES
}

LOCAL_CONTEXT_NAMES = tuple(f"{f}_{q}_{a}" for f in ("thumb", "index") for q in ("pos", "normal") for a in "xyz")


def palm_quat_from_axes(approach, fingers) -> np.ndarray:
    """Palm orientation (w, x, y, z) whose +z (palm normal) is ``approach`` and whose +x points along ``fingers``
    (made orthogonal to ``approach``)."""
    from .shapes import matrix_to_quat

    z = np.asarray(approach, float)
    z = z / np.linalg.norm(z)
    x = np.asarray(fingers, float)
    x = x - np.dot(x, z) * z
    n = np.linalg.norm(x)
    if n < 1e-9:
        raise InvalidData("finger direction must not be parallel to the approach direction")
    x = x / n
    return matrix_to_quat(np.column_stack([x, np.cross(z, x), z]))


@dataclass(frozen=True)
class GraspPose:
    """Parsed omega: ``pre`` (3,), ``grasp`` (3,), ``quat`` (4,) unit (w, x, y, z)."""

    pre: np.ndarray
    grasp: np.ndarray
    quat: np.ndarray


def parse_omega(omega) -> GraspPose:
    """Split omega (10,) into pre-grasp position, grasp position and the *normalised* orientation quaternion."""
    w = np.asarray(omega, dtype=float).reshape(-1)
    if w.shape != (10,):
        raise InvalidData(f"grasp motion parameters omega must have 10 entries (x_pre, x_grasp, q), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise InvalidData(f"grasp motion parameters omega contain NaN or inf: {w.tolist()}")
    return GraspPose(pre=w[:3].copy(), grasp=w[3:6].copy(), quat=normalise_quat(w[6:], "grasp orientation q_grasp"))


def make_omega(pre, grasp, quat) -> np.ndarray:
    return np.concatenate([np.asarray(pre, float), np.asarray(grasp, float), normalise_quat(quat)])


def make_local_context(thumb_pos, thumb_normal, index_pos, index_normal) -> np.ndarray:
    """s (12,) from the thumb's and the index finger's contact position and (normalised) normal."""
    parts = []
    for p, n in ((thumb_pos, thumb_normal), (index_pos, index_normal)):
        n = np.asarray(n, float)
        nn = np.linalg.norm(n)
        if not np.isfinite(nn) or nn < 1e-12:
            raise InvalidData(f"contact normal {n.tolist()} has no direction")
        parts += [np.asarray(p, float), n / nn]
    s = np.concatenate(parts)
    if not np.all(np.isfinite(s)):
        raise InvalidData(f"local context contains NaN or inf: {s.tolist()}")
    return s


def split_local_context(s) -> dict[str, np.ndarray]:
    s = np.asarray(s, float).reshape(-1)
    if s.shape != (12,):
        raise InvalidData(f"grasp local context s must have 12 entries, got {s.shape}")
    return {"thumb_pos": s[0:3], "thumb_normal": s[3:6], "index_pos": s[6:9], "index_normal": s[9:12]}


@dataclass(frozen=True)
class Timings:
    """Phase durations (s) and the lift height (m) of the grasp protocol."""

    settle: float = 0.2
    approach: float = 0.5
    close: float = 0.5
    squeeze: float = 0.2
    lift: float = 0.6
    hold: float = 0.5
    lift_height: float = 0.15

    PHASES = ("settle", "approach", "close", "squeeze", "lift", "hold")

    def phase_ends(self) -> dict[str, float]:
        t, out = 0.0, {}
        for name in self.PHASES:
            t += getattr(self, name)
            out[name] = t
        return out

    @property
    def duration(self) -> float:
        return sum(getattr(self, name) for name in self.PHASES)


class GraspProtocol:
    """Targets over time for one grasp: ``palm(t) -> (pos (3,), quat (4,))`` and ``fingers(t) -> (15,)``.

    ``open_fingers=True`` keeps the pre-shape throughout (a control that must not lift anything).
    """

    def __init__(self, pose: GraspPose, grasp_type: str, timings: Timings | None = None, *, open_fingers=False):
        if grasp_type not in GRASP_TYPES:
            raise InvalidData(f"unknown grasp type {grasp_type!r}; use one of {GRASP_TYPES}")
        self.pose = pose
        self.grasp_type = grasp_type
        self.timings = timings or Timings()
        self.ends = self.timings.phase_ends()
        self.preshape, closed = FINGER_TARGETS[grasp_type]
        self.closed = self.preshape.copy() if open_fingers else closed
        self.lifted = pose.grasp + np.array([0.0, 0.0, self.timings.lift_height])

    @staticmethod
    def _ramp(t, t0, t1) -> float:
        return float(np.clip((t - t0) / (t1 - t0), 0.0, 1.0)) if t1 > t0 else float(t >= t1)

    def palm(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        e = self.ends
        a = self._ramp(t, e["settle"], e["approach"])
        b = self._ramp(t, e["squeeze"], e["lift"])
        pos = self.pose.pre + a * (self.pose.grasp - self.pose.pre) + b * (self.lifted - self.pose.grasp)
        return pos, self.pose.quat

    def fingers(self, t: float) -> np.ndarray:
        e = self.ends
        c = self._ramp(t, e["approach"], e["close"])
        return self.preshape + c * (self.closed - self.preshape)

    @property
    def duration(self) -> float:
        return self.timings.duration


@dataclass(frozen=True)
class GraspSetup:
    """Everything a grasp backend needs besides omega: the object (an :class:`~.objects.ObjectSpec`), where it
    stands on the table (``object_pos`` (3,) of its frame's origin -- its base centre when it stands --, ``object_yaw``
    about +z, rad), the grasp type, the protocol timings, ``open_fingers`` (keep the pre-shape: a control grasp) and
    ``object_orientation``: the object's full orientation (w, x, y, z) where it does not stand upright (a lying
    object, :mod:`.rest_poses`; it then overrides ``object_yaw``), None for an upright object turned by
    ``object_yaw``."""

    object: object
    grasp_type: str
    object_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    object_yaw: float = 0.0
    timings: Timings = Timings()
    open_fingers: bool = False
    object_orientation: tuple[float, float, float, float] | None = None

    def __post_init__(self):
        if self.grasp_type not in GRASP_TYPES:
            raise InvalidData(f"unknown grasp type {self.grasp_type!r}; use one of {GRASP_TYPES}")
        pos = np.asarray(self.object_pos, float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)) or not np.isfinite(self.object_yaw):
            raise InvalidData(f"object pose must be finite: pos {self.object_pos}, yaw {self.object_yaw}")
        object.__setattr__(self, "object_pos", tuple(float(v) for v in pos))
        if self.object_orientation is not None:
            q = normalise_quat(np.asarray(self.object_orientation, float).reshape(-1), "object_orientation")
            object.__setattr__(self, "object_orientation", tuple(float(v) for v in q))

    def object_quat(self) -> np.ndarray:
        if self.object_orientation is not None:
            return np.asarray(self.object_orientation, float)
        return np.array([np.cos(self.object_yaw / 2), 0.0, 0.0, np.sin(self.object_yaw / 2)])


def rollout_protocol(setup, omega, backend: str) -> tuple[GraspPose, GraspProtocol]:
    """What every backend does first: refuse a setup that is not a :class:`GraspSetup`, parse omega (normalising the
    quaternion, refusing non-finite values) and build the protocol of the rollout."""
    if not isinstance(setup, GraspSetup):
        raise InvalidData(f"the {backend} grasp backend needs a GraspSetup, got {type(setup).__name__}")
    pose = parse_omega(omega)
    return pose, GraspProtocol(pose, setup.grasp_type, setup.timings, open_fingers=setup.open_fingers)
