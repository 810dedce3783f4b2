"""Motion parameters relative to the grasp location (``omega_frame = "grasp"``)."""

import numpy as np
import pytest

from prefgrasp_core.interfaces import LocalContext
from prefgrasp_grasping.grasp_frame import align_quaternions, from_world, grasp_frame, to_world
from prefgrasp_grasping.task import GraspingTask
from prefgrasp_scene.grasp import parse_omega
from prefgrasp_scene.shapes import quat_angle, quat_multiply, quat_to_matrix


def _s(thumb, index):
    return np.concatenate([thumb, [-1.0, 0, 0], index, [1.0, 0, 0]])


def _omega(rng):
    q = rng.normal(size=4)
    return np.concatenate([rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1, q / np.linalg.norm(q)])


def test_from_world_and_to_world_are_inverse():
    rng = np.random.default_rng(0)
    for _ in range(20):
        s = _s(rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1)
        w = _omega(rng)
        back = to_world(s, from_world(s, w))
        np.testing.assert_allclose(back[:6], w[:6], atol=1e-12)
        assert quat_angle(back[6:], w[6:]) < 1e-6


def test_the_frame_is_orthonormal_upright_and_points_from_thumb_to_index():
    o, R = grasp_frame(_s([0.1, 0.0, 0.05], [0.1, 0.04, 0.07]))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R[:, 2], [0, 0, 1])
    np.testing.assert_allclose(R[:, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(o, [0.1, 0.02, 0.06])
    _, R = grasp_frame(_s([0.0, 0.0, 0.0], [0.0, 0.0, 0.05]))  # one contact above the other: world x
    np.testing.assert_allclose(R[:, 0], [1, 0, 0])


def test_a_turned_and_moved_grasp_has_the_same_relative_parameters():
    """Moving and turning contacts and hand together about +z leaves omega in the grasp frame unchanged."""
    rng = np.random.default_rng(1)
    s, w = _s([0.02, -0.02, 0.05], [0.02, 0.02, 0.05]), _omega(rng)
    yaw, shift = 0.6, np.array([0.05, -0.03, 0.0])
    Rz = quat_to_matrix([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])

    def move(p):
        return Rz @ p + shift

    s2 = np.concatenate([move(s[0:3]), Rz @ s[3:6], move(s[6:9]), Rz @ s[9:12]])
    pose = parse_omega(w)
    w2 = np.concatenate(
        [move(pose.pre), move(pose.grasp), quat_multiply([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], pose.quat)]
    )
    a, b = from_world(s, w), from_world(s2, w2)
    np.testing.assert_allclose(a[:6], b[:6], atol=1e-12)
    assert quat_angle(a[6:], b[6:]) < 1e-6


def test_align_quaternions_puts_every_quaternion_in_one_hemisphere():
    W = np.zeros((3, 10))
    W[:, 6:] = [[1, 0, 0, 0], [-0.99, 0.1, 0, 0], [0.9, 0, 0.1, 0]]
    out = align_quaternions(W)
    assert np.all(out[:, 6:] @ out[0, 6:] > 0)
    np.testing.assert_allclose(out[1, 6:], [0.99, -0.1, 0, 0])


def test_grasp_frame_task_executes_the_demonstrations_where_the_world_frame_task_does():
    """The demonstrations in the grasp frame are the world ones, re-expressed: mapped back they are identical, and the
    hand executes exactly them."""
    world = GraspingTask({"objects": ["can"], "simulator": "mujoco"})
    grasp = GraspingTask({"objects": ["can"], "simulator": "mujoco", "omega_frame": "grasp"})
    for k in range(3):
        for (c1, l1, w1), (_, l2, w2) in zip(world.demonstrations(k), grasp.demonstrations(k), strict=True):
            assert not np.allclose(w1, w2)
            back = grasp.world_omega(l2, w2)
            np.testing.assert_allclose(back[:6], w1[:6], atol=1e-12)
            assert quat_angle(back[6:], w1[6:]) < 1e-6
            assert grasp.is_feasible(c1, l2, k, w2) == world.is_feasible(c1, l1, k, w1)


def test_grasp_frame_needs_the_local_context():
    task = GraspingTask({"objects": ["can"], "simulator": "mujoco", "omega_frame": "grasp"})
    with pytest.raises(Exception, match="local context"):
        task.world_omega(None, np.zeros(10))
    assert task.world_omega(
        LocalContext(s=_s([0, -0.02, 0.05], [0, 0.02, 0.05])), _omega(np.random.default_rng(0))
    ).shape == (10,)


@pytest.mark.parametrize("name", ["can", "small_box", "rod"])
def test_in_the_grasp_frame_the_initial_policy_follows_a_moved_and_turned_object(name):
    """The initial policy's mean, learnt from demonstrations at the nominal pose only, lifts the object at another
    pose in the grasp frame; in the world frame the same demonstrations miss it there."""
    results = {}
    for frame in ("world", "grasp"):
        task = GraspingTask({"objects": [name], "simulator": "mujoco", "omega_frame": frame})
        obj = task.library.get(name)
        k = task.option_names.index(obj.grasp_type)
        ctx = task.context_for(obj)
        ctx = type(ctx)(key=ctx.key, features=ctx.features.copy(), info=dict(ctx.info))
        ctx.features[[0, 1, 3]] = [0.05, -0.04, 0.6]
        local = task.candidates(ctx, k, 1, np.random.default_rng(0))[0]
        mean, _ = task.initial_policy(k)
        r = task.execute(0, ctx, local, k, mean)
        results[frame] = bool(r.valid and r.success)
    assert results == {"world": False, "grasp": True}
