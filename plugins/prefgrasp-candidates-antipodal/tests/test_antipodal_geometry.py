"""The geometric pieces: the opposite point along a ray, friction-cone angles, the thumb/index labelling, the terms
of d and the hand's opening -- against closed forms and a brute-force reference."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from prefgrasp_candidates_antipodal.geometry import (
    cone_angles,
    hand_opening,
    opposite_points,
    opposition_angle,
    score_terms,
    thumb_first,
)
from prefgrasp_scene.hand import FINGER_LENGTHS, FINGER_Y, PALM_HALF, PHALANX_RADII, THUMB_ROOT, default_hand

X, Y, Z = np.eye(3)


def _plane(z, normal_z, spacing=0.002, half=0.02):
    g = np.arange(-half, half + 1e-12, spacing)
    pts = np.array([(x, y, z) for x in g for y in g])
    return pts, np.tile([0.0, 0.0, normal_z], (len(pts), 1))


def _cloud(*planes):
    P = np.concatenate([p for p, _ in planes])
    N = np.concatenate([n for _, n in planes])
    return P, N, cKDTree(P)


def test_opposite_point_of_a_slab_is_straight_across():
    P, N, tree = _cloud(_plane(0.0, -1.0), _plane(0.03, 1.0))
    origins = np.array([[0.0, 0.0, 0.0], [0.004, -0.006, 0.0], [0.0011, 0.0, 0.0]])
    dirs = np.tile(Z, (3, 1))
    j = opposite_points(P, N, tree, origins, dirs, radius=0.0015, t_max=0.1, t_min=0.001)
    assert np.allclose(P[j[0]], [0, 0, 0.03]) and np.allclose(P[j[1]], [0.004, -0.006, 0.03])
    assert np.allclose(P[j[2]], [0.002, 0.0, 0.03])  # the grid point nearest to the line x = 1.1 mm


def test_first_exit_wins_and_entries_and_far_or_backward_points_are_ignored():
    # along +z: an entry surface (normal -z) at 1 cm, an exit at 2 cm, another exit at 4 cm
    P, N, tree = _cloud(_plane(0.0, -1.0), _plane(0.01, -1.0), _plane(0.02, 1.0), _plane(0.04, 1.0))
    j = opposite_points(P, N, tree, np.zeros((1, 3)), Z[None], radius=0.0015, t_max=0.1, t_min=0.001)
    assert np.allclose(P[j[0]], [0, 0, 0.02])
    j = opposite_points(P, N, tree, np.zeros((1, 3)), Z[None], radius=0.0015, t_max=0.015, t_min=0.001)
    assert j[0] == -1  # the first exit lies beyond t_max
    j = opposite_points(P, N, tree, np.zeros((1, 3)), -Z[None], radius=0.0015, t_max=0.1, t_min=0.001)
    assert j[0] == -1  # nothing behind the origin


def _brute_force(P, N, origins, dirs, radius, t_max, t_min):
    out = []
    for o, d in zip(origins, dirs):
        v = P - o
        t = v @ d
        perp = np.linalg.norm(v - t[:, None] * d, axis=1)
        ok = (perp <= radius) & (t > t_min) & (t <= t_max) & (N @ d > 0)
        if not ok.any():
            out.append(-1)
            continue
        ok &= t <= t[ok].min() + 2 * radius
        idx = np.flatnonzero(ok)
        out.append(int(idx[np.lexsort((idx, perp[idx]))[0]]))
    return np.array(out)


def test_opposite_points_match_a_brute_force_reference():
    """The k-d tree's ball cover of the line misses nothing: same answers as checking every point."""
    rng = np.random.default_rng(0)
    P = rng.uniform(-0.05, 0.05, (3000, 3))
    N = rng.normal(size=(3000, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    origins = rng.uniform(-0.05, 0.05, (200, 3))
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    got = opposite_points(P, N, cKDTree(P), origins, dirs, radius=0.004, t_max=0.08, t_min=0.002)
    want = _brute_force(P, N, origins, dirs, 0.004, 0.08, 0.002)
    assert (got >= 0).sum() > 100 and np.array_equal(got, want)


def _tilted(normal, degrees, about=Y):
    a = np.radians(degrees)
    K = np.array([[0, -about[2], about[1]], [about[2], 0, -about[0]], [-about[1], about[0], 0]])
    return (np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K) @ normal


def test_cone_and_opposition_angles_closed_form():
    pa, pb = np.array([[0.0, 0, 0]]), np.array([[0.04, 0, 0]])
    na, nb = -X[None], _tilted(X, 30)[None]
    th_a, th_b = cone_angles(pa, na, pb, nb)
    assert th_a[0] == pytest.approx(0.0, abs=1e-7) and th_b[0] == pytest.approx(np.radians(30))
    assert opposition_angle(na, nb)[0] == pytest.approx(np.radians(30))
    # the pair's axis itself tilted by 10 deg against two exactly opposed normals: both cones see 10 deg
    pb2 = np.array([[0.04 * np.cos(np.radians(10)), 0, 0.04 * np.sin(np.radians(10))]])
    th_a, th_b = cone_angles(pa, na, pb2, X[None])
    assert np.allclose([th_a[0], th_b[0]], np.radians(10)) and opposition_angle(na, X[None])[0] == pytest.approx(0)


def test_thumb_first_follows_the_axis_order_and_breaks_ties():
    axes = np.stack([Y, X, Z])  # a side grasp: thumb on the -y side
    pa = np.zeros((4, 3))
    pb = np.array([[0.01, 0.03, 0.0], [0.01, -0.03, 0.0], [-0.03, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert thumb_first(pa, pb, axes).tolist() == [True, False, False, True]
    assert thumb_first(pb[:3], pa[:3], axes).tolist() == [False, True, True]


def _score(pt, nt, pi, ni, alpha=np.pi / 4, **kw):
    args = dict(alpha=alpha, nominal_width=0.04, axis=X, height_band=(0.4, 0.6), base_z=0.0, height=0.1) | kw
    return score_terms(np.atleast_2d(pt), np.atleast_2d(nt), np.atleast_2d(pi), np.atleast_2d(ni), **args)


def test_score_terms_closed_form_and_antipodal_pair_ranks_below_skewed_one():
    good = _score([0, 0, 0.05], -X, [0.04, 0, 0.05], X)
    assert all(v[0] == pytest.approx(0.0, abs=1e-7) for v in good.values())
    skewed = _score([0, 0, 0.05], -X, [0.04, 0, 0.05], _tilted(X, 30))
    assert skewed["antipodal"][0] == pytest.approx(30 / 45)
    assert skewed["width"][0] == pytest.approx(0.0, abs=1e-12) and skewed["direction"][0] == pytest.approx(0, abs=1e-7)
    assert good["antipodal"][0] < skewed["antipodal"][0]
    wide = _score([0, 0, 0.05], -X, [0.05, 0, 0.05], X)
    assert wide["width"][0] == pytest.approx(0.25)
    turned = _score([0, 0, 0.05], -Y, [0, 0.04, 0.05], Y)  # axis along y, canonical x: perpendicular
    assert turned["direction"][0] == pytest.approx(1.0)
    half = _score([0, 0, 0.05], -X, [0.04 * np.cos(np.pi / 8), 0.04 * np.sin(np.pi / 8), 0.05], X)
    assert half["direction"][0] == pytest.approx(0.25)
    low = _score([0, 0, 0.02], -X, [0.04, 0, 0.03], X)  # mean height 0.25 H, band starts at 0.4 H
    high = _score([0, 0, 0.09], -X, [0.04, 0, 0.09], X, base_z=0.01)  # 0.8 H above the base
    assert low["height"][0] == pytest.approx(0.15) and high["height"][0] == pytest.approx(0.2)


def test_hand_opening_of_straight_fingers_closed_form():
    """Joint angles 0: thumb and index are straight, along -x and +x of the palm from their roots."""
    hand = default_hand()
    thumb_tip = np.array(THUMB_ROOT) - [sum(FINGER_LENGTHS["thumb"]), 0, 0]
    index_tip = np.array([PALM_HALF[0], FINGER_Y["index"], 0.0]) + [sum(FINGER_LENGTHS["index"]), 0, 0]
    want = np.linalg.norm(index_tip - thumb_tip) - 2 * PHALANX_RADII[2]
    assert hand_opening(hand, np.zeros(hand.n_joints)) == pytest.approx(want, abs=1e-12)
    curled = np.tile([1.0, 1.0, 1.0], 5)
    assert hand_opening(hand, curled) < want
