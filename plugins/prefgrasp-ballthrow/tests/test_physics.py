"""Tests of the ball-throwing physics (thesis §4.1.1, Eqs. 4.1–4.5) and of the best-throw oracle."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from prefgrasp_ballthrow import optimum
from prefgrasp_ballthrow.physics import (
    BASES,
    ENERGY_SCALE,
    LANDSCAPE_FLOOR,
    MASS,
    PARAM_BOUNDS,
    C,
    G,
    forward_kinematics,
    jacobian,
    landscape,
    outcome,
    release_state,
    throw,
    tip_velocity,
    true_reward,
)
from prefgrasp_core.errors import InvalidData

HALF_PI = 0.5 * math.pi


def _random_omegas(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return PARAM_BOUNDS[:, 0] + (PARAM_BOUNDS[:, 1] - PARAM_BOUNDS[:, 0]) * rng.random((n, 6))


def _flat(level: float):
    return lambda x: np.zeros_like(np.asarray(x, dtype=float)) + level


# --- kinematics -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("q", "offset"),
    [
        ((0.0, 0.0, 0.0), (0.6, 0.0)),  # straight along +x
        ((HALF_PI, 0.0, 0.0), (0.0, 0.6)),  # straight up
        ((math.pi, 0.0, 0.0), (-0.6, 0.0)),  # straight along −x
        ((0.0, math.pi, math.pi), (0.2, 0.0)),  # folded back and forth
        ((HALF_PI, -HALF_PI, -HALF_PI), (0.2, 0.0)),  # up, right, down
        ((HALF_PI, HALF_PI, 0.0), (-0.4, 0.2)),  # up, then two links to the left
    ],
)
@pytest.mark.parametrize("option", [0, 1])
def test_forward_kinematics_hand_computed_poses(option, q, offset):
    expected = np.asarray(BASES[option]) + np.asarray(offset)
    np.testing.assert_allclose(forward_kinematics(option, q), expected, atol=1e-12)


def test_forward_kinematics_batches():
    q = _random_omegas(0, 5)[:, :3]
    batched = forward_kinematics(1, q)
    assert batched.shape == (5, 2)
    for qi, pi in zip(q, batched):
        np.testing.assert_allclose(forward_kinematics(1, qi), pi, atol=1e-14)


def test_tip_velocity_matches_finite_differences_of_fk():
    h = 1e-6
    for omega in _random_omegas(1, 10):
        q, qdot = omega[:3], omega[3:]
        fd = (forward_kinematics(0, q + h * qdot) - forward_kinematics(0, q - h * qdot)) / (2 * h)
        np.testing.assert_allclose(tip_velocity(0, q, qdot), fd, rtol=1e-7, atol=1e-7)


def test_jacobian_columns_match_finite_differences():
    q = np.array([0.7, -0.4, 1.1])
    h = 1e-6
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd = (forward_kinematics(1, q + e) - forward_kinematics(1, q - e)) / (2 * h)
        np.testing.assert_allclose(jacobian(q)[:, j], fd, atol=1e-8)


def test_release_state_agrees_with_kinematics():
    for option in (0, 1):
        for omega in _random_omegas(2, 5):
            p0, v0 = release_state(option, omega)
            np.testing.assert_allclose(p0, forward_kinematics(option, omega[:3]), atol=1e-14)
            np.testing.assert_allclose(v0, tip_velocity(option, omega[:3], omega[3:]), atol=1e-12)


# --- landscape --------------------------------------------------------------------------------


def test_landscape_shape_and_key_values():
    xs = np.linspace(-20.0, 30.0, 501)
    np.testing.assert_allclose(landscape(xs), [landscape(float(x)) for x in xs], atol=1e-12)
    assert landscape(xs.reshape(-1, 3)).shape == (167, 3)
    assert np.all(landscape(xs) >= LANDSCAPE_FLOOR)
    assert landscape(-4.0) <= -0.8 and landscape(16.0) <= -0.8  # arms stand on pedestals
    assert landscape(-100.0) == pytest.approx(-1.0, abs=1e-12)  # flat far away
    assert landscape(100.0) == pytest.approx(-1.0, abs=1e-12)
    assert landscape(2.6) == pytest.approx(0.44, abs=0.01)  # the goal of the thesis's Fig. 4.1


def test_the_arm_never_reaches_into_the_ground():
    for option in (0, 1):
        p = forward_kinematics(option, _random_omegas(3, 2000)[:, :3])
        assert np.all(p[:, 1] > landscape(p[:, 0]) + 0.1)


# --- throws -----------------------------------------------------------------------------------


def test_hit_point_is_first_contact_on_landscape_and_parabola():
    for option in (0, 1):
        for omega in _random_omegas(4, 25):
            th = throw(option, omega, goal_x=5.0)
            assert th.t_hit > 0.0
            assert abs(th.hit[1] - landscape(th.hit[0])) < 1e-6
            t = th.t_hit
            on_parabola = th.release_pos + th.release_vel * t - np.array([0.0, 0.5 * G * t * t])
            np.testing.assert_allclose(th.hit, on_parabola, atol=1e-12)
            path = th.path(400)
            np.testing.assert_allclose(path[0], th.release_pos)
            np.testing.assert_allclose(path[-1], th.hit, atol=1e-12)
            assert np.all(path[1:-1, 1] > landscape(path[1:-1, 0]))  # no earlier contact


def test_throw_reports_goal_distance_speed_and_angle():
    omega = np.array([2.3, -0.5, -0.5, -8.0, 4.0, 3.0])
    th = throw(0, omega, goal_x=3.0)
    np.testing.assert_allclose(th.goal, [3.0, landscape(3.0)])
    assert th.distance == pytest.approx(float(np.linalg.norm(th.goal - th.hit)))
    assert th.speed == pytest.approx(float(np.linalg.norm(th.release_vel)))
    assert th.angle == pytest.approx(math.atan2(th.release_vel[1], th.release_vel[0]))
    np.testing.assert_allclose(outcome(th), [th.distance, th.speed])
    assert throw(0, omega).distance is None
    with pytest.raises(InvalidData):
        outcome(throw(0, omega))


@pytest.mark.parametrize("height_above_ground", [0.0, 0.37, 2.0])
def test_range_on_flat_ground_matches_closed_form(height_above_ground):
    omega = np.array([2.2, -0.3, 0.4, -6.0, -2.0, 5.0])
    p0, v0 = release_state(0, omega)
    ground = _flat(float(p0[1]) - height_above_ground)
    th = throw(0, omega, ground=ground)
    speed, beta = th.speed, th.angle
    vy = speed * math.sin(beta)
    flight = (vy + math.sqrt(vy * vy + 2 * G * height_above_ground)) / G
    expected_range = speed * math.cos(beta) * flight
    if height_above_ground == 0.0:  # the textbook form v² sin 2β / g
        expected_range = speed**2 * math.sin(2 * beta) / G
    assert th.hit[0] - p0[0] == pytest.approx(expected_range, rel=1e-9, abs=1e-9)
    assert th.hit[1] == pytest.approx(float(p0[1]) - height_above_ground, abs=1e-9)


def test_release_below_the_ground_hits_immediately():
    omega = np.array([1.0, 0.2, 0.3, 5.0, 5.0, 5.0])
    th = throw(1, omega, goal_x=8.0, ground=_flat(3.0))
    assert th.t_hit == 0.0
    np.testing.assert_allclose(th.hit, th.release_pos)
    assert th.distance == pytest.approx(float(np.hypot(8.0 - th.hit[0], 3.0 - th.hit[1])))


def test_release_on_the_ground_moving_into_it_hits_immediately():
    omega = np.array([0.0, 0.0, 0.0, -5.0, 0.0, 0.0])  # straight arm along +x, swinging down
    p0, v0 = release_state(0, omega)
    np.testing.assert_allclose(v0, [0.0, -3.0], atol=1e-12)
    th = throw(0, omega, ground=_flat(float(p0[1])))
    assert th.t_hit == 0.0


def test_a_hill_blocks_a_flat_throw():
    # upright right arm spinning at 15 rad/s: horizontal release at 9 m/s towards −x, 0.6 m up;
    # on flat ground it would land at x ≈ 10.9, but the hill at x = 12.6 is in the way
    omega = np.array([HALF_PI, 0.0, 0.0, 15.0, 0.0, 0.0])
    np.testing.assert_allclose(release_state(1, omega)[1], [-9.0, 0.0], atol=1e-12)
    flat_hit = throw(1, omega, ground=_flat(LANDSCAPE_FLOOR)).hit
    assert flat_hit[0] == pytest.approx(16.0 - 9.0 * math.sqrt(2 * 1.6 / G), abs=1e-9)
    hit = throw(1, omega).hit
    assert 12.0 < hit[0] < 13.2 and hit[1] > -0.5


@pytest.mark.parametrize(
    "bad",
    [
        [np.nan, 0, 0, 0, 0, 0],
        [0, 0, 0, np.inf, 0, 0],
        [0, 0, 0, 0, 0],
        np.zeros((2, 6)),
    ],
)
def test_bad_motion_parameters_are_refused(bad):
    with pytest.raises(InvalidData):
        throw(0, bad)


def test_bad_option_and_goal_are_refused():
    omega = np.zeros(6)
    for option in (2, -1, True, 0.0, "left"):
        with pytest.raises(InvalidData):
            throw(option, omega)
    with pytest.raises(InvalidData):
        throw(0, omega, goal_x=float("nan"))
    with pytest.raises(InvalidData):
        forward_kinematics(0, [np.nan, 0.0, 0.0])


# --- reward -----------------------------------------------------------------------------------


def test_true_reward_closed_form():
    assert ENERGY_SCALE * 0.5 * MASS == pytest.approx(1.0 / 16.0)
    assert true_reward(1.0, 4.0) == pytest.approx(-1.0 - 1.0 + C)
    assert true_reward(0.0, 0.0) == pytest.approx(C)
    d, v = np.array([0.5, 2.0, 3.0]), np.array([8.0, 0.0, 10.0])
    np.testing.assert_allclose(true_reward(d, v), -d - ENERGY_SCALE * 0.5 * MASS * v**2 + C)
    for bad in ((-1.0, 1.0), (1.0, -1.0), (np.nan, 1.0), (1.0, np.inf)):
        with pytest.raises(InvalidData):
            true_reward(*bad)


# --- best throws ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def best_at():
    results: dict[tuple[int, float], tuple[float, np.ndarray]] = {}

    def get(option: int, s: float):
        if (option, s) not in results:
            results[(option, s)] = optimum.best_throw(option, s)
        return results[(option, s)]

    return get


@pytest.mark.parametrize(("option", "s"), [(0, 2.5), (1, 2.5), (0, 9.5), (1, 9.5), (1, 6.0)])
def test_best_throw_is_reached_by_its_omega(best_at, option, s):
    reward, omega = best_at(option, s)
    assert omega.shape == (6,)
    assert np.all(omega >= PARAM_BOUNDS[:, 0]) and np.all(omega <= PARAM_BOUNDS[:, 1])
    th = throw(option, omega, goal_x=s)
    assert true_reward(th.distance, th.speed) == pytest.approx(reward, abs=1e-12)
    # far better than not throwing at all (dropping the ball from the same pose)
    drop = throw(option, np.concatenate([omega[:3], np.zeros(3)]), goal_x=s)
    assert reward > true_reward(drop.distance, drop.speed) + 1.0


def test_best_throw_is_deterministic(best_at):
    reward, omega = best_at(0, 2.5)
    again = optimum.best_throw(0, 2.5)
    assert again[0] == reward
    np.testing.assert_array_equal(again[1], omega)


def test_the_near_option_is_better_at_the_ends(best_at):
    assert best_at(0, 2.5)[0] > best_at(1, 2.5)[0] + 1.0
    assert best_at(1, 9.5)[0] > best_at(0, 9.5)[0] + 1.0


def test_options_are_not_equally_good_at_the_middle(best_at):
    # the crossing context is not s = 6: there the left option is still clearly better
    assert best_at(0, 6.0)[0] - best_at(1, 6.0)[0] > 0.2


def test_best_rewards_of_the_better_option_have_the_thesis_scale(best_at):
    for s in (2.5, 9.5):
        assert 1.0 < max(best_at(0, s)[0], best_at(1, s)[0]) < 5.0


# --- cache ------------------------------------------------------------------------------------


@pytest.fixture
def fake_best_throw(monkeypatch):
    calls: list[tuple[int, float]] = []

    def fake(option, s):
        calls.append((option, s))
        return 10.0 * option + s, np.zeros(6)

    monkeypatch.setattr(optimum, "best_throw", fake)
    return calls


def test_cache_round_trip(tmp_path, fake_best_throw):
    contexts = np.array([2.0, 3.1234567, 2.0])
    first = optimum.best_rewards(contexts, cache_dir=tmp_path)
    np.testing.assert_allclose(first, [[2.0, 12.0], [3.123457, 13.123457], [2.0, 12.0]])
    assert len(fake_best_throw) == 4  # each distinct (rounded) context once per option
    files = list(tmp_path.glob("*.json"))
    assert len(files) == 1
    stored = json.loads(files[0].read_text())
    assert stored["physics"] == optimum.physics_fingerprint()
    assert set(stored["rewards"]) == {"2.000000", "3.123457"}
    assert not list(tmp_path.glob("*.tmp"))  # the temporary file was renamed into place

    second = optimum.best_rewards(contexts, cache_dir=tmp_path)
    np.testing.assert_array_equal(second, first)
    assert len(fake_best_throw) == 4  # nothing recomputed
    np.testing.assert_array_equal(optimum.correct_option(contexts, cache_dir=tmp_path), [1, 1, 1])


@pytest.mark.parametrize("garbage", ["{not json", "[1, 2]", '{"physics": 3}', ""])
def test_corrupt_cache_is_ignored_and_rewritten(tmp_path, fake_best_throw, garbage):
    optimum.best_rewards([4.0], cache_dir=tmp_path)
    (path,) = tmp_path.glob("*.json")
    path.write_text(garbage)
    again = optimum.best_rewards([4.0], cache_dir=tmp_path)
    np.testing.assert_allclose(again, [[4.0, 14.0]])
    assert len(fake_best_throw) == 4  # recomputed after the corruption
    assert json.loads(path.read_text())["rewards"] == {"4.000000": [4.0, 14.0]}


def test_cache_directory_from_environment(tmp_path, monkeypatch, fake_best_throw):
    monkeypatch.setenv("PREFGRASP_CACHE_DIR", str(tmp_path / "envcache"))
    optimum.best_rewards([5.0])
    assert len(list((tmp_path / "envcache").glob("*.json"))) == 1


def test_best_rewards_refuses_bad_contexts(tmp_path):
    for bad in ([], [np.nan], [[2.0, 3.0]]):
        with pytest.raises(InvalidData):
            optimum.best_rewards(bad, cache_dir=tmp_path)
