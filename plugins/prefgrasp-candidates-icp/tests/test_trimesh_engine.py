"""The trimesh ICP engine: recovery of known rigid transforms, the shared starting poses and matching error, rigid
(never reflected or scaled) poses, refusal of degenerate clouds."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import prefgrasp_candidates_icp.registration as registration
from icp_fixtures import (
    BOX,
    CAN,
    CENTRE,
    INVALID_CLOUDS,
    moved as _moved,
    patch as _patch,
    pose_errors as _pose_errors,
    rotation as _rotation,
)
from prefgrasp_candidates_icp.registration import Match, matching_error, starting_poses, transform
from prefgrasp_candidates_icp.trimesh_engine import PointTarget, TrimeshRegistrar
from prefgrasp_core.errors import InvalidData


@pytest.fixture(scope="module")
def can_patch():
    return _patch(CAN, 6000, 0, CENTRE)


@pytest.mark.parametrize("axis, degrees, shift_mm", [((0.3, 0.5, 0.8), 10, 5), ((1, 0, 0), 25, 12), ((0, 0, 1), 40, 8)])
def test_recovers_known_transform_clean(can_patch, axis, degrees, shift_mm):
    """Source = the patch's own points moved: point-to-point ICP has the exact answer as its fixed point (reached:
    rotation error <= 1e-5 deg, translation error ~1e-13 mm, d ~1e-17 m)."""
    source, truth = _moved(can_patch, _rotation(axis, degrees), np.array([shift_mm, -shift_mm / 2, shift_mm / 3]) / 1e3)
    m = TrimeshRegistrar().register(source, can_patch)
    rot, trans = _pose_errors(m.pose, truth)
    print(
        f"clean {degrees} deg / {shift_mm} mm: rotation error {rot:.2e} deg, translation error {trans:.2e} mm, "
        f"d = {m.error:.1e} m"
    )
    assert rot < 1e-3 and trans < 1e-3
    assert m.overlap == 1.0 and m.error < 1e-9


def test_recovers_known_transform_noisy_resampled():
    """Source: an independent surface sample of an asymmetric region near a box corner, 0.5 mm Gaussian noise,
    moved by 15 deg / 8 mm (reached: rotation error 0.74 deg, translation error 0.35 mm; kiss-icp: 0.54 / 0.31)."""
    rng = np.random.default_rng(3)
    centre = np.array([0.01, 0.0175, 0.035])
    target = _patch(BOX, 8000, 0, centre, 0.022)
    region = _patch(BOX, 8000, 1, centre, 0.018)
    region = region + rng.normal(0.0, 0.0005, region.shape)
    source, truth = _moved(region, _rotation((0.2, 1, 0.1), 15), np.array([0.008, 0.003, -0.004]))
    m = TrimeshRegistrar().register(source, target)
    rot, trans = _pose_errors(m.pose, truth)
    print(
        f"noisy: rotation error {rot:.3f} deg, translation error {trans:.3f} mm, d = {m.error * 1000:.3f} mm, "
        f"overlap {m.overlap:.2f}"
    )
    assert rot < 2.0 and trans < 1.0
    assert m.overlap > 0.9


def test_error_ranks_true_match_below_wrong_one(can_patch):
    true_src, _ = _moved(_patch(CAN, 6000, 5, CENTRE, 0.02), _rotation((0, 0, 1), 20), np.array([0.004, 0, 0]))
    wrong_src = _patch(BOX, 6000, 5, np.array([0.0175, 0.0175, 0.04]), 0.02)  # a box corner: three planes
    reg = TrimeshRegistrar()
    good, bad = reg.register(true_src, can_patch), reg.register(wrong_src, can_patch)
    print(
        f"true match d = {good.error * 1000:.3f} mm (overlap {good.overlap:.2f}); "
        f"wrong template d = {bad.error * 1000:.3f} mm (overlap {bad.overlap:.2f})"
    )
    assert good.error < 0.5 * bad.error


def test_uses_the_shared_starting_poses_and_matching_error(can_patch, monkeypatch):
    """No initial poses: registration.starting_poses with the engine's n_yaw / principal, every start tried until
    one reaches good_error; the reported d, mean distance and overlap are registration.matching_error at the
    returned pose, which is the best over the starts."""
    source = _patch(BOX, 6000, 2, np.array([0.0175, 0.0, 0.03]), 0.02)  # a wrong shape: no start reaches good_error
    calls = []

    def spy(src, tgt, n_yaw, principal):
        calls.append((src.copy(), tgt.copy(), n_yaw, principal))
        return starting_poses(src, tgt, n_yaw, principal)

    monkeypatch.setattr(registration, "starting_poses", spy)  # the search over starts is shared by the engines
    reg = TrimeshRegistrar(0.003, n_yaw=3, principal=False)
    default = reg.register(source, can_patch)
    ((src, tgt, n_yaw, principal),) = calls
    assert np.array_equal(src, source) and np.array_equal(tgt, can_patch) and (n_yaw, principal) == (3, False)
    starts = starting_poses(source, can_patch, 3, False)
    singles = [reg.register(source, can_patch, initial_poses=[T0]) for T0 in starts]
    assert default.error == min(m.error for m in singles) > reg.good_error
    d, mean, overlap = matching_error(transform(default.pose, source), cKDTree(can_patch), 0.003)
    assert (default.error, default.mean_distance, default.overlap) == (d, mean, overlap)


def test_initial_pose_is_honoured_and_good_error_stops_the_search(can_patch):
    source, truth = _moved(can_patch, _rotation((0, 1, 0), 30), np.array([0.002, 0.0, 0.0]))
    reg = TrimeshRegistrar()
    m = reg.register(source, can_patch, initial_poses=[truth, np.eye(4)])
    assert isinstance(m, Match) and np.allclose(m.pose, truth, atol=1e-9)  # the exact start stays put; not replaced
    one_step = TrimeshRegistrar(max_iterations=1).align(source, reg.target(can_patch), np.eye(4))
    full = reg.align(source, reg.target(can_patch), np.eye(4))
    assert _pose_errors(full, truth)[0] < _pose_errors(one_step, truth)[0]  # iterations do refine


def test_poses_are_rigid_even_for_a_mirrored_scaled_source(can_patch):
    """trimesh's Procrustes allows reflection and scaling by default; the engine switches both off."""
    mirrored = can_patch * np.array([1.0, -1.0, 1.0]) * 1.1
    m = TrimeshRegistrar().register(mirrored, can_patch)
    R = m.pose[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(m.pose[3], [0, 0, 0, 1])


def test_same_input_same_result(can_patch):
    source, _ = _moved(_patch(CAN, 6000, 7, CENTRE, 0.02), _rotation((1, 1, 0), 12), np.array([0.003, 0, 0.001]))
    a = TrimeshRegistrar().register(source, can_patch)
    b = TrimeshRegistrar().register(source, PointTarget(can_patch))
    assert np.array_equal(a.pose, b.pose) and a.error == b.error


@pytest.mark.parametrize("cloud, what", INVALID_CLOUDS)
def test_degenerate_clouds_refused_as_source_and_target(can_patch, cloud, what):
    reg = TrimeshRegistrar()
    with pytest.raises(InvalidData, match=what):
        reg.register(cloud, can_patch)
    with pytest.raises(InvalidData, match=what):
        reg.register(can_patch, cloud)
    with pytest.raises(InvalidData, match=what):
        reg.target(cloud)


@pytest.mark.parametrize(
    "kwargs, what",
    [
        ({"inlier_radius": 0.0}, "inlier radius"),
        ({"inlier_radius": float("nan")}, "inlier radius"),
        ({"max_iterations": 0}, "iteration"),
        ({"convergence": -1.0}, "convergence"),
    ],
)
def test_bad_parameters_refused(kwargs, what):
    with pytest.raises(InvalidData, match=what):
        TrimeshRegistrar(**kwargs)
