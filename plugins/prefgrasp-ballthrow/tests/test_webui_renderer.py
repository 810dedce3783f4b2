"""The task's web renderer: the arm's swing and the ball's flight against the task's physics."""

import json

import numpy as np
import pytest

from prefgrasp_ballthrow import physics
from prefgrasp_ballthrow.task import BallThrowTask
from prefgrasp_ballthrow.webui import BallThrowRenderer, arm_points, windup_duration
from prefgrasp_core.interfaces import Rollout


@pytest.fixture(scope="module")
def task():
    return BallThrowTask()


def rollout(task, option=0, goal=4.0, seed=0):
    rng = np.random.default_rng(seed)
    ctx = task._context(goal)
    mean, cov = task.initial_policy(option)
    return task.execute(3, ctx, task.candidates(ctx, option, 1, rng)[0], option, rng.multivariate_normal(mean, cov))


def plain(x):
    """Frames as plain lists and floats (what the web UI's JSON conversion sees, before rounding)."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    return np.asarray(x).tolist() if isinstance(x, (np.ndarray, np.generic)) else x


def test_arm_points_end_in_forward_kinematics_with_the_link_lengths():
    rng = np.random.default_rng(1)
    q = rng.uniform(-2, 2, size=(5, 3))
    for option in (0, 1):
        pts = arm_points(option, q)
        assert pts.shape == (5, 4, 2)
        np.testing.assert_allclose(pts[:, 0], np.broadcast_to(physics.BASES[option], (5, 2)))
        np.testing.assert_allclose(pts[:, -1], physics.forward_kinematics(option, q), atol=1e-12)
        np.testing.assert_allclose(
            np.linalg.norm(np.diff(pts, axis=1), axis=2), np.broadcast_to(physics.LINK_LENGTHS, (5, 3)), atol=1e-12
        )


def test_windup_ends_in_the_release_state(task):
    r = rollout(task, option=1, goal=7.0, seed=4)
    frames = BallThrowRenderer().rollout(task, r)
    p0, v0 = physics.release_state(r.option, r.omega)
    arm = np.asarray(frames["arm"])
    assert frames["arm_t"][-1] == pytest.approx(frames["release_t"], abs=1e-4)
    np.testing.assert_allclose(arm[-1, -1], p0, atol=1e-4)  # tip at the release point
    # the swing's tip velocity at release is J(q) q_dot (central finite difference of the constant-q_dot swing)
    h = 1e-6
    q, qdot = r.omega[:3], r.omega[3:]
    tips = arm_points(r.option, np.stack([q - h * qdot, q + h * qdot]))[:, -1]
    np.testing.assert_allclose((tips[1] - tips[0]) / (2 * h), v0, rtol=1e-6, atol=1e-6)
    swing = np.abs(np.cumsum(qdot)).max() * frames["release_t"]
    assert swing <= 1.2 + 1e-3 or frames["release_t"] == pytest.approx(0.08, abs=1e-4)
    assert windup_duration(np.zeros(3)) > 0


def test_flight_is_the_tasks_recorded_path(task):
    r = rollout(task, option=0, goal=5.0, seed=2)
    frames = BallThrowRenderer().rollout(task, r)
    th = physics.throw(0, r.omega, goal_x=5.0)
    ball = np.asarray(frames["ball"])
    np.testing.assert_allclose(ball, th.path(60), atol=1e-4)
    np.testing.assert_allclose(ball[0], th.release_pos, atol=1e-4)
    np.testing.assert_allclose(frames["hit"], th.hit, atol=1e-4)
    t = np.asarray(frames["ball_t"])
    assert np.all(np.diff(t) > 0) and t[0] == pytest.approx(frames["release_t"], abs=1e-4)
    assert frames["duration"] == pytest.approx(frames["release_t"] + th.t_hit, abs=1e-4)
    assert frames["distance"] == pytest.approx(th.distance, abs=1e-4)
    assert frames["goal"] == pytest.approx([5.0, physics.landscape(5.0)], abs=1e-4)


def test_a_replayed_rollout_without_frames_draws_the_same(task):
    r = rollout(task, seed=3)
    replayed = Rollout(
        index=r.index, option=r.option, context=r.context, local=r.local, omega=r.omega.copy(), outcome=r.outcome.copy()
    )
    renderer = BallThrowRenderer()
    assert replayed.frames is None
    assert plain(renderer.rollout(task, replayed)) == plain(renderer.rollout(task, r))


def test_scene_frames_and_drawer(task):
    renderer = BallThrowRenderer()
    payload = plain({"scene": renderer.scene(task), "frames": renderer.rollout(task, rollout(task, seed=5))})
    json.dumps(payload, allow_nan=False)
    ground = np.asarray(payload["scene"]["ground"])
    np.testing.assert_allclose(ground[:, 1], physics.landscape(ground[:, 0]), atol=1e-12)
    assert renderer.drawer == "ballthrow" and 'registerDrawer("ballthrow"' in renderer.drawer_source()
    assert renderer.describe(task, rollout(task, seed=5))[0].startswith("left arm")


def test_the_plugin_registers_the_renderer_under_the_task_name_without_importing_it():
    import prefgrasp_ballthrow.plugin as plugin

    found = []
    plugin.prefgrasp_webui_register_renderers(register=lambda name, factory: found.append((name, factory)))
    assert found == [("ballthrow", "prefgrasp_ballthrow.webui:BallThrowRenderer")]
