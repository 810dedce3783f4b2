"""Helpers of the ICP tests: synthetic contacts and rollouts on the grasping task's objects (no simulator)."""

import numpy as np

from prefgrasp_core.interfaces import LocalContext, Rollout
from prefgrasp_core.scene.contacts import GraspContacts

PINCH, POWER = 0, 1
POS, YAW = (0.1, -0.05, 0.0), 0.6


def side_grasp(obj, height, angle=0.0) -> GraspContacts:
    """Thumb and index on opposite sides of a cylinder- or box-like object at ``height``, radial outward normals."""
    r = obj.extents[0] / 2
    u = np.array([np.cos(angle), np.sin(angle), 0.0])
    return GraspContacts(("thumb_distal", "index_distal"), np.array([r * u + [0, 0, height], -r * u + [0, 0, height]]),
                         np.array([u, -u]))


def rollout(task, obj, contacts, *, option=POWER, index=0, success=True, valid=True, phase="learn", omega=None):
    """A rollout of ``option`` on ``obj`` carrying ``contacts`` the way the grasping task records them."""
    return Rollout(index=index, option=option, context=task.context_for(obj), local=LocalContext(s=np.zeros(12)),
                   omega=np.zeros(10) if omega is None else np.asarray(omega, float), outcome=np.zeros(3),
                   valid=valid, phase=phase, success=success,
                   info={} if contacts is None else {"contacts": contacts.to_json()})
