"""The coarse search (batched coarse alignment of all templates, then the engine's refinement of the best few): its
pieces, the registration accuracy the engine tests assert, and the generator's use of it."""

import numpy as np
import pytest

from icp_fixtures import BOX, CAN, CENTRE, POWER, moved, patch, pose_errors, rotation
from prefgrasp_candidates_icp.coarse import CoarseTemplates, farthest_points, kabsch_batch
from prefgrasp_candidates_icp.generator import ICPCandidates, ICPConfig
from prefgrasp_candidates_icp.registration import Registrar, starting_poses
from prefgrasp_candidates_icp.search import CoarseMatcher, CoarseSearch, ExhaustiveSearch
from prefgrasp_candidates_icp.templates import Template


def _template(points) -> Template:
    """A template of ``points`` (finger labels and contacts are not used by the registration)."""
    points = np.asarray(points, float)
    return Template(points, np.zeros(len(points), int), points[:2].copy(), np.eye(3)[:2].copy(), "test")


def test_kabsch_batch_recovers_rigid_transforms_and_ignores_zero_weights():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(3, 40, 3)) * 0.02
    Rs = np.stack([rotation(rng.normal(size=3), a) for a in (5, 60, 170)])
    ts = rng.normal(size=(3, 3)) * 0.01
    Z = X @ np.swapaxes(Rs, 1, 2) + ts[:, None]
    w = np.ones((3, 40))
    Z[:, :10] += 0.5  # outliers, weighted out
    w[:, :10] = 0.0
    R, t, ok = kabsch_batch(X, Z, w)
    assert ok.all()
    assert np.allclose(R, Rs, atol=1e-10) and np.allclose(t, ts, atol=1e-10)
    assert np.allclose(np.linalg.det(R), 1.0)
    mirrored = X * np.array([1, 1, -1])  # the best orthogonal fit is a reflection: still a proper rotation
    R, _, ok = kabsch_batch(X[:1], mirrored[:1], np.ones((1, 40)))
    assert ok[0] and np.linalg.det(R[0]) == pytest.approx(1.0)


def test_kabsch_batch_refuses_too_few_or_collinear_correspondences():
    X = np.zeros((2, 5, 3))
    X[:, :, 0] = np.arange(5)  # collinear
    w = np.array([[1, 1, 0, 0, 0], [1, 1, 1, 1, 1]], float)
    R, t, ok = kabsch_batch(X, X + 1.0, w)
    assert not ok.any() and np.allclose(R, np.eye(3)) and np.allclose(t, 0.0)


def test_farthest_points_spread_over_both_parts():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(200, 3)) * 0.005, rng.normal(size=(50, 3)) * 0.005 + [0.06, 0, 0]
    pts = np.vstack([a, b])
    idx = farthest_points(pts, 16)
    assert len(set(idx.tolist())) == 16 and np.array_equal(idx, farthest_points(pts, 16))
    assert 4 <= np.sum(idx >= 200) <= 12  # the small far part is not left out
    assert np.array_equal(farthest_points(pts[:5], 16), np.arange(5))


def test_prepared_starting_poses_are_the_registrations():
    tpls = [_template(patch(BOX, 4000, s, np.array([0.0175, 0, 0.02]))) for s in (0, 1)]
    target = patch(CAN, 4000, 0, CENTRE)
    prepared = CoarseTemplates.prepare(tpls, 32)
    assert prepared.points.shape == (2, 32, 3) and prepared.mask.all()
    got = prepared.starting_poses(target, 3, True)
    want = np.stack([np.stack(starting_poses(t.points, target, 3, True)) for t in tpls])
    assert np.allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("axis, degrees, shift_mm", [((0.3, 0.5, 0.8), 10, 5), ((1, 0, 0), 25, 12), ((0, 0, 1), 40, 8)])
def test_coarse_search_recovers_known_transform_clean(axis, degrees, shift_mm):
    """The engine test's clean cases (test_icp_registration), through the coarse search: the same accuracy."""
    target = patch(CAN, 6000, 0, CENTRE)
    source, truth = moved(target, rotation(axis, degrees), np.array([shift_mm, -shift_mm / 2, shift_mm / 3]) / 1000)
    reg = Registrar(0.002)
    j, m = CoarseSearch().matcher(reg, [_template(source)]).best(reg.target(target))
    rot, trans = pose_errors(m.pose, truth)
    print(f"coarse search, clean {degrees} deg / {shift_mm} mm: {rot:.4f} deg, {trans:.4f} mm, d = {m.error:.2e} m")
    assert j == 0 and rot < 0.05 and trans < 0.05
    assert m.overlap == 1.0 and m.error < 1e-4


def test_coarse_search_recovers_known_transform_noisy_resampled():
    """The engine test's noisy case: an independent resample of an asymmetric box-corner region, 0.5 mm noise."""
    rng = np.random.default_rng(3)
    centre = np.array([0.01, 0.0175, 0.035])
    target = patch(BOX, 8000, 0, centre, 0.022)
    region = patch(BOX, 8000, 1, centre, 0.018)
    region = region + rng.normal(0.0, 0.0005, region.shape)
    source, truth = moved(region, rotation((0.2, 1, 0.1), 15), np.array([0.008, 0.003, -0.004]))
    reg = Registrar(0.002)
    _, m = CoarseSearch().matcher(reg, [_template(source)]).best(reg.target(target))
    rot, trans = pose_errors(m.pose, truth)
    print(f"coarse search, noisy: {rot:.3f} deg, {trans:.3f} mm, d = {m.error * 1000:.3f} mm, overlap {m.overlap:.2f}")
    assert rot < 2.0 and trans < 1.0
    assert m.overlap > 0.9


def test_coarse_search_picks_the_true_template_and_scores_it_like_the_exhaustive_search():
    target = patch(CAN, 6000, 0, CENTRE)
    true_src, _ = moved(patch(CAN, 6000, 5, CENTRE, 0.02), rotation((0, 0, 1), 20), np.array([0.004, 0, 0]))
    wrong = [patch(BOX, 6000, 5, c, 0.02) for c in ([0.0175, 0.0175, 0.04], [0.0, 0.0175, 0.02], [0.0175, 0, 0.0])]
    tpls = [_template(p) for p in wrong[:2] + [true_src] + wrong[2:]]
    reg = Registrar(0.002)
    tgt = reg.target(target)
    j, coarse = CoarseSearch(refine=1).matcher(reg, tpls).best(tgt)
    k, exhaustive = ExhaustiveSearch().matcher(reg, tpls).best(tgt)
    print(f"true template: coarse d = {coarse.error * 1000:.3f} mm, exhaustive d = {exhaustive.error * 1000:.3f} mm")
    assert j == k == 2
    assert coarse.error <= exhaustive.error + 1e-4


def test_matcher_prepares_the_templates_once_per_template_version(task, power_db, monkeypatch):
    calls = []
    real = CoarseTemplates.prepare.__func__

    def counted(cls, templates, points):
        calls.append(len(templates))
        return real(cls, templates, points)

    monkeypatch.setattr(CoarseTemplates, "prepare", classmethod(counted))
    gen = ICPCandidates(ICPConfig(n_patches=1, pool_size=2), databases={"power": power_db})
    for name in ("can", "jar", "bottle"):
        gen.generate(task, task.context_for(task.library.get(name)), POWER, 1, np.random.default_rng(0))
    assert calls == [3]


def test_search_config_is_a_discriminated_union_with_a_name_shorthand():
    from pydantic import ValidationError

    assert ICPConfig().search == CoarseSearch() and isinstance(ICPConfig(search="exhaustive").search, ExhaustiveSearch)
    assert ICPConfig(search={"type": "coarse", "refine": 3}).search.refine == 3
    with pytest.raises(ValidationError, match="refine"):
        ICPConfig(search={"type": "exhaustive", "refine": 3})
    with pytest.raises(ValidationError):
        ICPConfig(search={"type": "coarse", "points": 2})
    with pytest.raises(ValidationError, match="'coarse', 'exhaustive'"):
        ICPConfig(search="fast")


def test_coarse_matcher_is_the_default_of_the_generator(task, power_db):
    gen = ICPCandidates(ICPConfig(n_patches=1), databases={"power": power_db})
    lib = gen._library(task, "power")
    assert isinstance(gen._matcher(gen._state(task), "power", lib), CoarseMatcher)
