"""Outcome features, contact counts, the lift flag and the true reward of a grasp (thesis §4.2.1, Eq. 4.6).

Contact count gamma (defined once here, every backend reports it this way): the number of *distinct hand links*
(palm and the 15 phalanges, at most 16) that have at least one contact with the object at that instant. Engines
differ in how many contact points they create per touching pair (MuJoCo: up to 4 per mesh pair, PyBullet: up to
4 per manifold, PhysX: patch-dependent), so counting points would not mean the same thing on every backend.

Lift flag delta_lift: the thesis counts V-REP contact *points* and sets delta = 1 when gamma_lift > 5. With
distinct links, a pinch touches the object with two links (thumb and index tips) and still holds it, so the
threshold is gamma_lift >= 2 (:data:`MIN_LIFT_LINKS`: the fewest links that can oppose each other), AND the object
must have risen with the hand: its vertical displacement at the end of the hold is at least half the lift height
(:data:`MIN_RISE_FRACTION`), which rules out an object that is merely touched, dragged or pinned on the table.

Outcome features o = phi(tau) in R^3 (§4.2.1), measured at the end of the hold relative to the object's pose
before the hand touched it (end of the settle phase):

    o1 = horizontal displacement ||(p_lift - p_0)_xy||      (m)
    o2 = vertical displacement   (p_lift - p_0)_z            (m)
    o3 = orientation change      angle(q_0, q_lift)          (rad, in [0, pi])

True reward (Eq. 4.6):

    R = c1 delta_lift + 1/2 log(gamma_grasp gamma_lift) - c2 angle(q_grasp, q_lift),   log(0) := 0

with c1 = 3.0 and c2 = 1.0 per rad. The thesis writes ||q_grasp - q_lift||_2 for the orientation change between
the end of closing and the end of lifting; here it is the rotation angle (sign-invariant for quaternions, in rad):
a deviation in units only. c1 is larger than the largest contact term (1/2 log 16^2 = 2.77), so a lifted grasp
always beats an unlifted one with the same orientation change. The thesis does not give c1, c2.

Success = lifted and held = delta_lift (it is measured after the hold phase in the air).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prefgrasp_core.errors import InvalidData

from .shapes import quat_angle

__all__ = [
    "C1",
    "C2",
    "MIN_LIFT_LINKS",
    "MIN_RISE_FRACTION",
    "OUTCOME_NAMES",
    "GraspSummary",
    "outcome_features",
    "lift_flag",
    "true_reward",
    "contact_term",
    "SUMMARY_KEYS",
]

C1 = 3.0
C2 = 1.0
MIN_LIFT_LINKS = 2
MIN_RISE_FRACTION = 0.5
OUTCOME_NAMES = ("horizontal_displacement", "vertical_displacement", "orientation_change")

#: Keys of the trajectory summary every grasp backend returns (positions (3,), quaternions (4,) w-first, counts).
SUMMARY_KEYS = (
    "object_pos_start",
    "object_quat_start",
    "object_pos_grasp",
    "object_quat_grasp",
    "object_pos_lift",
    "object_quat_lift",
    "contacts_grasp",
    "contacts_lift",
    "lift_height",
)


@dataclass(frozen=True)
class GraspSummary:
    """What the outcome needs from a grasp rollout (see :data:`SUMMARY_KEYS`)."""

    object_pos_start: np.ndarray
    object_quat_start: np.ndarray
    object_pos_grasp: np.ndarray
    object_quat_grasp: np.ndarray
    object_pos_lift: np.ndarray
    object_quat_lift: np.ndarray
    contacts_grasp: int
    contacts_lift: int
    lift_height: float

    @classmethod
    def from_trajectory(cls, traj) -> GraspSummary:
        missing = [k for k in SUMMARY_KEYS if k not in traj]
        if missing:
            raise InvalidData(f"grasp trajectory lacks {missing}; a grasp backend must report {SUMMARY_KEYS}")
        vals = {}
        for k in SUMMARY_KEYS:
            v = np.asarray(traj[k], float)
            if not np.all(np.isfinite(v)):
                raise InvalidData(f"grasp trajectory entry {k!r} is not finite: {v.tolist()}")
            vals[k] = v
        for k in ("contacts_grasp", "contacts_lift"):
            vals[k] = int(vals[k])
            if vals[k] < 0:
                raise InvalidData(f"{k} must be >= 0")
        vals["lift_height"] = float(vals["lift_height"])
        return cls(**vals)


def outcome_features(summary: GraspSummary) -> np.ndarray:
    """o (3,) = [horizontal displacement, vertical displacement, orientation change] (see module docstring)."""
    d = summary.object_pos_lift - summary.object_pos_start
    return np.array(
        [float(np.hypot(d[0], d[1])), float(d[2]), quat_angle(summary.object_quat_start, summary.object_quat_lift)]
    )


def lift_flag(summary: GraspSummary) -> bool:
    """delta_lift: at least :data:`MIN_LIFT_LINKS` links touch after the hold and the object rose with the hand."""
    rise = float(summary.object_pos_lift[2] - summary.object_pos_start[2])
    return bool(summary.contacts_lift >= MIN_LIFT_LINKS and rise >= MIN_RISE_FRACTION * summary.lift_height)


def contact_term(gamma_grasp: int, gamma_lift: int) -> float:
    """1/2 log(gamma_grasp gamma_lift) with log(0) := 0."""
    prod = int(gamma_grasp) * int(gamma_lift)
    return 0.5 * float(np.log(prod)) if prod > 0 else 0.0


def true_reward(summary: GraspSummary, c1: float = C1, c2: float = C2) -> float:
    """Eq. 4.6: c1 delta_lift + 1/2 log(gamma_grasp gamma_lift) - c2 angle(q_grasp, q_lift)."""
    return float(
        c1 * lift_flag(summary)
        + contact_term(summary.contacts_grasp, summary.contacts_lift)
        - c2 * quat_angle(summary.object_quat_grasp, summary.object_quat_lift)
    )
