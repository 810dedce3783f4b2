"""Renderers: the ball-throw frames against the task's physics, the generic fallback, the lookup by task name."""

import json

import numpy as np
import pytest

from prefgrasp_ballthrow import physics
from prefgrasp_ballthrow.task import BallThrowTask
from prefgrasp_core.errors import PrefGraspError
from prefgrasp_core.interfaces import GlobalContext, LocalContext, Rollout
from prefgrasp_webui.renderers import GenericRenderer, check_drawer_name, get_renderer, to_json_frames
from prefgrasp_webui.renderers.ballthrow import BallThrowRenderer, arm_points, windup_duration


@pytest.fixture(scope="module")
def task():
    return BallThrowTask()


def rollout(task, option=0, goal=4.0, seed=0):
    rng = np.random.default_rng(seed)
    ctx = task._context(goal)
    mean, cov = task.initial_policy(option)
    return task.execute(3, ctx, task.candidates(ctx, option, 1, rng)[0], option, rng.multivariate_normal(mean, cov))


def test_arm_points_end_in_forward_kinematics_with_the_link_lengths():
    rng = np.random.default_rng(1)
    q = rng.uniform(-2, 2, size=(5, 3))
    for option in (0, 1):
        pts = arm_points(option, q)
        assert pts.shape == (5, 4, 2)
        np.testing.assert_allclose(pts[:, 0], np.broadcast_to(physics.BASES[option], (5, 2)))
        np.testing.assert_allclose(pts[:, -1], physics.forward_kinematics(option, q), atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=1), axis=2),
                                   np.broadcast_to(physics.LINK_LENGTHS, (5, 3)), atol=1e-12)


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
    replayed = Rollout(index=r.index, option=r.option, context=r.context, local=r.local, omega=r.omega.copy(),
                       outcome=r.outcome.copy())
    renderer = BallThrowRenderer()
    assert replayed.frames is None
    assert renderer.rollout(task, replayed) == renderer.rollout(task, r)


def test_scene_and_frames_are_strict_json(task):
    renderer = BallThrowRenderer()
    payload = {"scene": renderer.scene(task), "frames": renderer.rollout(task, rollout(task, seed=5))}
    json.dumps(payload, allow_nan=False)
    ground = np.asarray(payload["scene"]["ground"])
    np.testing.assert_allclose(ground[:, 1], physics.landscape(ground[:, 0]), atol=1e-4)
    assert "registerDrawer(\"ballthrow\"" in renderer.drawer_source()
    assert renderer.describe(task, rollout(task, seed=5))[0].startswith("left arm")


def test_lookup_by_task_name():
    assert isinstance(get_renderer("ballthrow"), BallThrowRenderer)
    generic = get_renderer("no-such-task")
    assert type(generic) is GenericRenderer and "registerDrawer(\"generic\"" in generic.drawer_source()
    with pytest.raises(PrefGraspError):
        check_drawer_name("../app")


def test_generic_renderer_bars_and_optional_path():
    class Toy:
        name, option_names, outcome_names = "toy", ("a", "b"), ("lift", "slip")

    ctx = GlobalContext(key="mug", features=np.zeros(1))
    base = dict(index=0, option=1, context=ctx, local=LocalContext(s=np.zeros(1)), omega=np.zeros(2),
                outcome=np.array([0.5, 2.0]))
    out = GenericRenderer().rollout(Toy(), Rollout(**base, frames=np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.5]])))
    assert out["outcome"] == [0.5, 2.0] and out["outcome_names"] == ["lift", "slip"]
    assert out["path"] == [[0.0, 0.0], [1.0, 2.0], [2.0, 0.5]] and out["duration"] > 0
    nopath = GenericRenderer().rollout(Toy(), Rollout(**base, frames={"video": "x"}))
    assert nopath["path"] is None and nopath["duration"] == 0
    caption = GenericRenderer().describe(Toy(), Rollout(**base))
    assert caption[0].startswith("b ") and "context mug" in caption[1] and "slip 2" in caption[2]


def test_to_json_frames_rounds_and_drops_non_finite():
    assert to_json_frames({"a": np.array([1.23456789, np.nan]), "b": np.int64(3), "c": (np.float32(2.5),)}) == \
        {"a": [1.2346, None], "b": 3, "c": [2.5]}
    assert windup_duration(np.zeros(3)) > 0
