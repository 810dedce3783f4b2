"""``task.policy_view = "grasp"``: the policies condition on the grasp's shape in its frame, not on where it is."""

import numpy as np
import pytest

from grasping_test_helpers import make_task
from prefgrasp_grasping.policy_view import VIEW_DIM, grasp_view
from prefgrasp_grasping.task import GraspingConfig
from prefgrasp_scene.grasp import GRASP_TYPES

POSES = {"x": (-0.06, 0.06), "y": (-0.06, 0.06), "yaw": (-0.7854, 0.7854)}


def _moved(s, shift, yaw):
    c, k = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -k, 0.0], [k, c, 0.0], [0.0, 0.0, 1.0]])
    p_t, n_t, p_i, n_i = s[0:3], s[3:6], s[6:9], s[9:12]
    return np.concatenate([R @ p_t + shift, R @ n_t, R @ p_i + shift, R @ n_i])


def test_the_view_does_not_change_with_the_grasps_position_and_turn():
    s = np.array([-0.02, 0.0, 0.05, -1.0, 0.0, 0.0, 0.02, 0.0, 0.06, 1.0, 0.0, 0.0])
    moved = _moved(s, np.array([0.04, -0.03, 0.0]), 0.6)
    v, w = grasp_view(np.stack([s, moved]))
    assert v.shape == (VIEW_DIM,) and v == pytest.approx(w, abs=1e-12)
    assert v[0] == pytest.approx(np.hypot(0.04, 0.01)) and v[1:3] == pytest.approx([0.05, 0.06])
    lifted = s.copy()
    lifted[[2, 8]] += 0.03  # the same contacts higher above the table: a different view
    assert grasp_view(lifted[None])[0, 1:3] == pytest.approx([0.08, 0.09])


def test_policy_features_see_the_object_at_every_pose():
    """The same object at two random poses: s differs by centimetres, the view by almost nothing."""
    task = make_task(poses=POSES, omega_frame="grasp", policy_view="grasp", objects=["can"])
    k = GRASP_TYPES.index("power")
    view = task.policy_view(k)
    rng = np.random.default_rng(0)
    a, b = (task.candidates(task.context_for(task.library.get("can"), rng), k, 1, rng)[0].s for _ in range(2))
    assert np.linalg.norm(a[0:3] - b[0:3]) > 0.01
    va, vb = view(np.stack([a, b]))
    assert abs(va[0] - vb[0]) < 2e-3  # the width: the can's diameter either way
    assert make_task(poses=POSES, omega_frame="grasp", objects=["can"]).policy_view(k) is None  # default: s itself


def test_the_view_needs_motion_parameters_relative_to_the_grasp():
    with pytest.raises(ValueError, match='omega_frame = "grasp"'):
        GraspingConfig(policy_view="grasp")
