"""Helpers of the ICP tests: synthetic contacts and rollouts on the grasping task's objects (no simulator)."""

import numpy as np

from prefgrasp_core.interfaces import LocalContext, Rollout
from prefgrasp_scene.contacts import GraspContacts
from prefgrasp_scene.objects import box, cylinder

PINCH, POWER = 0, 1
POS, YAW = (0.1, -0.05, 0.0), 0.6


def side_grasp(obj, height, angle=0.0) -> GraspContacts:
    """Thumb and index on opposite sides of a cylinder- or box-like object at ``height``, radial outward normals."""
    r = obj.extents[0] / 2
    u = np.array([np.cos(angle), np.sin(angle), 0.0])
    return GraspContacts(
        ("thumb_distal", "index_distal"), np.array([r * u + [0, 0, height], -r * u + [0, 0, height]]), np.array([u, -u])
    )


def rollout(task, obj, contacts, *, option=POWER, index=0, success=True, valid=True, phase="learn", omega=None):
    """A rollout of ``option`` on ``obj`` carrying ``contacts`` the way the grasping task records them."""
    return Rollout(
        index=index,
        option=option,
        context=task.context_for(obj),
        local=LocalContext(s=np.zeros(12)),
        omega=np.zeros(10) if omega is None else np.asarray(omega, float),
        outcome=np.zeros(3),
        valid=valid,
        phase=phase,
        success=success,
        info={} if contacts is None else {"contacts": contacts.to_json()},
    )


# -- rigid transforms of object patches (registration tests) ---------------------------------------------------------
CAN = cylinder("t_can", "power", 0.033, 0.12, 0.25)
BOX = box("t_box", "pinch", (0.035, 0.035, 0.04), 0.05)
CENTRE = np.array([0.033, 0.0, 0.06])


def rotation(axis, degrees):
    """Rotation matrix (3, 3) of ``degrees`` about ``axis`` (Rodrigues)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = np.deg2rad(degrees)
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def patch(obj, n, seed, centre, radius=0.025):
    """The points of an ``n``-point outer-surface sample of ``obj`` within ``radius`` of ``centre``."""
    P, _ = obj.sample_outer_surface(n, np.random.default_rng(seed))
    return P[np.linalg.norm(P - centre, axis=1) < radius]


def pose_errors(T_est, T_true):
    """Rotation (deg) and translation (mm) error between two poses (4, 4)."""
    dR = T_est[:3, :3] @ T_true[:3, :3].T
    rot = np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
    return rot, 1000 * np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])


def moved(points, R, t):
    """points mapped by x -> R (x - mu) + mu + t, and the transform (4, 4) that maps them back."""
    mu = points.mean(axis=0)
    back = np.eye(4)
    back[:3, :3] = R.T
    back[:3, 3] = mu - R.T @ (mu + t)
    return (points - mu) @ R.T + mu + t, back


def _collinear():
    return np.column_stack([np.linspace(0, 0.05, 30), np.zeros(30), np.zeros(30)])


#: (cloud, what the refusal names): clouds every registration engine must refuse, as source and as target
INVALID_CLOUDS = [
    (np.zeros((0, 3)), "points"),
    (np.random.default_rng(0).normal(size=(5, 3)) * 0.01, "points"),
    (_collinear(), "degenerate"),
    (np.full((30, 3), 0.01), "degenerate"),
    (np.where(np.arange(90).reshape(30, 3) == 7, np.nan, np.random.default_rng(1).normal(size=(30, 3))), "NaN"),
    (np.ones((30, 2)), "shape"),
]
