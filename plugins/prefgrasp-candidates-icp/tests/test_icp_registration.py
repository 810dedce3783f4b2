"""The kiss-icp wrapper: recovery of known rigid transforms, the matching error, refusal of degenerate clouds."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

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
from prefgrasp_candidates_icp.registration import Registrar, check_cloud, matching_error, starting_poses, transform
from prefgrasp_core.errors import InvalidData


@pytest.mark.parametrize("axis, degrees, shift_mm", [((0.3, 0.5, 0.8), 10, 5), ((1, 0, 0), 25, 12), ((0, 0, 1), 40, 8)])
def test_recovers_known_transform_clean(axis, degrees, shift_mm):
    target = _patch(CAN, 6000, 0, CENTRE)
    source, truth = _moved(target, _rotation(axis, degrees), np.array([shift_mm, -shift_mm / 2, shift_mm / 3]) / 1000)
    m = Registrar(0.002).register(source, target)
    rot, trans = _pose_errors(m.pose, truth)
    print(
        f"clean {degrees} deg / {shift_mm} mm: rotation error {rot:.4f} deg, translation error {trans:.4f} mm, "
        f"d = {m.error:.2e} m"
    )
    assert rot < 0.05 and trans < 0.05
    assert m.overlap == 1.0 and m.error < 1e-4


def test_recovers_known_transform_noisy_resampled():
    """Source: an independent surface sample of an asymmetric region (near a box corner, off its diagonal, so no
    proper rotation maps it onto itself), 0.5 mm Gaussian noise, moved by 15 deg / 8 mm."""
    rng = np.random.default_rng(3)
    centre = np.array([0.01, 0.0175, 0.035])
    target = _patch(BOX, 8000, 0, centre, 0.022)
    region = _patch(BOX, 8000, 1, centre, 0.018)
    region = region + rng.normal(0.0, 0.0005, region.shape)
    source, truth = _moved(region, _rotation((0.2, 1, 0.1), 15), np.array([0.008, 0.003, -0.004]))
    m = Registrar(0.002).register(source, target)
    rot, trans = _pose_errors(m.pose, truth)
    print(
        f"noisy: rotation error {rot:.3f} deg, translation error {trans:.3f} mm, d = {m.error * 1000:.3f} mm, "
        f"overlap {m.overlap:.2f}"
    )
    assert rot < 2.0 and trans < 1.0
    assert m.overlap > 0.9


def test_matching_error_closed_form_on_a_plane():
    g = np.arange(0.0, 0.03, 0.001)
    plane = np.array([(x, y, 0.0) for x in g for y in g])
    tree = cKDTree(plane)
    r = 0.004
    d, mean, overlap = matching_error(plane + [0, 0, 0.001], tree, r)
    assert d == pytest.approx(0.001) and mean == pytest.approx(0.001) and overlap == 1.0
    d, mean, overlap = matching_error(plane + [0, 0, 0.01], tree, r)  # no point within r: the worst score
    assert d == pytest.approx(2 * r) and overlap == 0.0
    half = plane + np.where(plane[:, :1] < 0.015, 0.0, 0.01) * np.array([0, 0, 1.0])  # half on, half off
    d, _, overlap = matching_error(half, tree, r)
    assert overlap == pytest.approx(np.mean(plane[:, 0] < 0.015))
    assert d == pytest.approx((1 - overlap) * 2 * r)


def test_error_ranks_true_match_below_wrong_one():
    target = _patch(CAN, 6000, 0, CENTRE)
    true_src, _ = _moved(_patch(CAN, 6000, 5, CENTRE, 0.02), _rotation((0, 0, 1), 20), np.array([0.004, 0, 0]))
    corner = np.array([0.0175, 0.0175, 0.04])
    wrong_src = _patch(BOX, 6000, 5, corner, 0.02)  # a box corner: three planes
    reg = Registrar(0.002)
    good, bad = reg.register(true_src, target), reg.register(wrong_src, target)
    print(
        f"true match d = {good.error * 1000:.3f} mm (overlap {good.overlap:.2f}); "
        f"wrong template d = {bad.error * 1000:.3f} mm (overlap {bad.overlap:.2f})"
    )
    assert good.error < 0.5 * bad.error


def test_far_away_source_scores_worst_not_best():
    target = _patch(CAN, 6000, 0, CENTRE)
    reg = Registrar(0.002)
    far = target + [1.0, 0, 0]
    m = reg.register(far, target, initial_poses=[np.eye(4)])
    assert m.error == pytest.approx(2 * reg.inlier_radius) and m.overlap == 0.0


@pytest.mark.parametrize("cloud, what", INVALID_CLOUDS)
def test_degenerate_clouds_refused_as_source_and_target(cloud, what):
    good = _patch(CAN, 6000, 0, CENTRE)
    reg = Registrar(0.002)
    with pytest.raises(InvalidData, match=what):
        check_cloud(cloud, "cloud")
    with pytest.raises(InvalidData):
        reg.register(cloud, good)
    with pytest.raises(InvalidData):
        reg.register(good, cloud)


def test_empty_overlap_inputs_score_worst():
    r = 0.004
    tree = cKDTree(np.random.default_rng(0).normal(size=(20, 3)))
    assert matching_error(np.zeros((0, 3)), tree, r)[0] == pytest.approx(2 * r)
    assert matching_error(np.zeros((4, 3)), cKDTree(np.zeros((0, 3))), r)[0] == pytest.approx(2 * r)


def test_starting_poses_put_centroids_together_and_are_rigid():
    src, tgt = _patch(BOX, 4000, 0, np.array([0.0175, 0, 0.02])), _patch(CAN, 4000, 0, CENTRE)
    poses = starting_poses(src, tgt, n_yaw=3, principal=True)
    assert len(poses) == 7
    for T in poses:
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-10) and np.linalg.det(T[:3, :3]) > 0
        assert np.allclose(transform(T, src).mean(axis=0), tgt.mean(axis=0), atol=1e-12)
