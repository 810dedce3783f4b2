"""Hand-fixed grasps on library objects for backend tests: every grasp backend is checked with the same grasps.

Import it explicitly (``from prefgrasp_scene.testing.grasps import side_omega``).
"""

import numpy as np

from ..grasp import GraspSetup, make_omega, palm_quat_from_axes
from ..hand import FINGER_Y, PALM_HALF
from ..outcome import GraspSummary, lift_flag

__all__ = ["side_omega", "top_omega", "grasp"]


def side_omega(obj, height_frac=0.45, offset=0.015, gap=0.005, back=0.08, shift=(0.0, 0.0, 0.0)):
    """Palm facing +x at the object's -x surface, fingers along +y (power / medium wrap)."""
    r = obj.extents[0] / 2
    g = np.array([-(r + PALM_HALF[2] + gap), -offset, height_frac * obj.height]) + shift
    return make_omega(g - [back, 0, 0], g, palm_quat_from_axes([1, 0, 0], [0, 1, 0]))


def top_omega(obj, depth=0.09, px=0.018, back=0.08, shift=(0.0, 0.0, 0.0)):
    """Palm facing down, thumb and index tips meeting at the object's centre line (pinch)."""
    g = np.array([-px, FINGER_Y["index"], obj.height / 2 + depth]) + shift
    return make_omega(g + [0, 0, back], g, palm_quat_from_axes([0, 0, -1], [1, 0, 0]))


def grasp(sim, obj, grasp_type, omega, **kw):
    traj = sim.execute(GraspSetup(obj, grasp_type, **kw), omega)
    summary = GraspSummary.from_trajectory(traj)
    return summary, lift_flag(summary), traj
