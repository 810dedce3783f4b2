"""The ``antipodal`` generator on the grasping task's objects (no simulator needed): contacts on the surface with
outward normals, antipodal pairs of boxes and cylinders, widths, the thumb/index convention of the scripted grasps,
the matching error's ranking, determinism, refusals and the plugin registration."""

import importlib.metadata
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from pydantic import ValidationError

import prefgrasp_candidates_antipodal.plugin as antipodal_plugin
from prefgrasp_candidates_antipodal.generator import (
    DEFAULT_GRASP_TYPES,
    LABEL_AXES,
    AntipodalCandidates,
    AntipodalConfig,
)
from prefgrasp_candidates_antipodal.geometry import thumb_first
from prefgrasp_core.errors import ConfigError, InvalidData
from prefgrasp_core.interfaces import GlobalContext
from prefgrasp_core.testing import CandidateGeneratorChecks, isolated_registry
from prefgrasp_scene.grasp import GRASP_TYPES
from prefgrasp_scene.objects import revolved

pytest.importorskip("prefgrasp_grasping")
from prefgrasp_grasping.scripted import CANDIDATE_HEIGHTS, approach_kind
from prefgrasp_grasping.task import NOMINAL_APERTURE, GraspingConfig, GraspingTask

PINCH, POWER, WRAP = range(3)
POS, YAW = (0.1, -0.05, 0.0), 0.6
#: each known object, its own grasp type and the width across which that type grasps it (m)
KNOWN = {
    "small_box": (PINCH, 0.035),
    "small_cylinder": (PINCH, 0.036),
    "bottle": (POWER, 0.066),
    "can": (POWER, 0.066),
    "rod": (WRAP, 0.032),
    "bar": (WRAP, 0.030),
}

_TASKS = {}


def _task(moved=False):
    if moved not in _TASKS:
        cfg = dict(object_pos=POS, object_yaw=YAW) if moved else {}
        _TASKS[moved] = GraspingTask(GraspingConfig(include_extras=False, **cfg), simulator=object())
    return _TASKS[moved]


@pytest.fixture(scope="module")
def task():
    return _task()


@pytest.fixture(scope="module")
def moved_task():
    return _task(moved=True)


@pytest.fixture(scope="module")
def gen():
    return AntipodalCandidates()


def _generate(gen, task, name, option, n=5, seed=0):
    return gen.generate(task, task.context_for(task.library.get(name)), option, n, np.random.default_rng(seed))


def _contacts(c):
    s = c.s
    return s[0:3], s[3:6], s[6:9], s[9:12]


class TestAntipodalConformance(CandidateGeneratorChecks):
    def make_generator(self):
        return AntipodalCandidates()

    def make_task(self):
        return _task()


def test_defaults_agree_with_the_grasping_task():
    for gtype, spec in DEFAULT_GRASP_TYPES.items():
        assert spec.nominal_aperture == NOMINAL_APERTURE[gtype] and spec.approach == approach_kind(gtype)
        if spec.approach == "side":
            assert spec.height_band == CANDIDATE_HEIGHTS[gtype]


def _to_object_frame(p, n, pos, yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return (np.atleast_2d(p) - np.asarray(pos)) @ R, np.atleast_2d(n) @ R


@pytest.mark.parametrize("moved", [False, True])
@pytest.mark.parametrize("name", ["small_box", "can", "small_ball", "bottle", "mug"])
def test_contacts_on_the_surface_with_outward_normals(gen, moved, name):
    t = _task(moved)
    obj = t.library.get(name)
    pos, yaw = (POS, YAW) if moved else ((0, 0, 0), 0.0)
    worst = 0.0
    for option in range(3):
        for c in _generate(gen, t, name, option):
            pt, nt, pi, ni = _contacts(c)
            for p, nrm in ((pt, nt), (pi, ni)):
                p_obj, n_obj = _to_object_frame(p, nrm, pos, yaw)
                _, dist, face = trimesh.proximity.closest_point_naive(obj.mesh(), p_obj)
                worst = max(worst, float(dist[0]))
                assert abs(np.linalg.norm(nrm) - 1) < 1e-9
                assert obj.mesh().face_normals[face[0]] @ n_obj[0] > 0.99  # the normal of the face it lies on
                if obj.category != "mug":  # convex: outward = away from the centroid
                    assert n_obj[0] @ (p_obj[0] - obj.mesh().centroid) > 0
    print(f"{name}: largest distance of a contact to the mesh {worst * 1e6:.3f} um")
    assert worst < 1e-5


def test_same_seed_same_candidates_across_instances(moved_task):
    a = _generate(AntipodalCandidates(), moved_task, "bottle", POWER, seed=3)
    b = _generate(AntipodalCandidates(), moved_task, "bottle", POWER, seed=3)
    c = _generate(AntipodalCandidates(), moved_task, "bottle", POWER, seed=4)
    assert [x.s.tolist() for x in a] == [y.s.tolist() for y in b]
    assert [x.matching_error for x in a] == [y.matching_error for y in b] and [x.info for x in a] == [y.info for y in b]
    assert [x.s.tolist() for x in a] != [z.s.tolist() for z in c]
    assert [x.matching_error for x in a] == sorted(x.matching_error for x in a)


def test_cloud_and_tree_are_cached_per_object(task):
    g = AntipodalCandidates({"seed": 2})
    obj = task.library.get("can")
    first = g.cloud(obj)
    _generate(g, task, "can", POWER)
    _generate(g, task, "can", PINCH)
    assert g.cloud(obj) is first and list(g._clouds) == ["can"]
    assert not np.array_equal(AntipodalCandidates({"seed": 3}).cloud(obj).points, first.points)


def test_box_pairs_are_face_to_face(gen, task):
    """Pinch on the 35 x 35 x 40 mm box: opposite side faces 35 mm apart, thumb on -x, index on +x."""
    for c in _generate(gen, task, "small_box", PINCH):
        pt, nt, pi, ni = _contacts(c)
        assert nt @ ni < -1 + 1e-9
        assert np.allclose(nt, -np.eye(3)[0], atol=1e-9) and np.allclose(ni, np.eye(3)[0], atol=1e-9)
        assert abs((pi - pt) @ ni) == pytest.approx(0.035, abs=1e-9)
        assert c.info["terms"]["antipodal"] < 0.2


def test_cylinder_pairs_run_across_the_diameter(gen, task):
    """Power on the can (radius 33 mm): horizontal opposed normals, the axis passes (near) the can's axis."""
    radius = gen.cloud(task.library.get("can")).spacing
    for c in _generate(gen, task, "can", POWER):
        pt, nt, pi, ni = _contacts(c)
        assert nt @ ni < -0.98 and abs(nt[2]) < 1e-9 and abs(ni[2]) < 1e-9
        u = (pi - pt) / np.linalg.norm(pi - pt)
        off_axis = np.linalg.norm(np.cross(u, -pt)[2])  # distance of the axis line from the can's z axis (in xy)
        assert off_axis < radius + 1e-3
        assert 0.0655 < c.info["width"] < 0.0663
        assert pt[1] < 0 < pi[1]  # side approach: thumb on the -y side


@pytest.mark.parametrize("name", sorted(KNOWN))
def test_best_candidate_spans_the_dimension_the_type_grasps(gen, task, name):
    option, width = KNOWN[name]
    best = _generate(gen, task, name, option)[0]
    print(
        f"{name} ({GRASP_TYPES[option]}): best width {best.info['width'] * 1000:.1f} mm, d = "
        f"{best.matching_error:.3f}, terms {best.info['terms']}"
    )
    assert abs(best.info["width"] - width) < 0.002
    assert best.matching_error < 0.25


def test_own_type_scores_better_than_a_badly_sized_type(gen, task):
    """d follows the width mismatch as the placeholder's does: the can suits power, not pinch or medium wrap."""
    d = [_generate(gen, task, "can", k)[0].matching_error for k in range(3)]
    assert d[POWER] < 0.2 and d[PINCH] > 0.8 and d[WRAP] > 0.8


def test_widths_within_the_type_range(task):
    g = AntipodalCandidates({"min_width_ratio": 0.8, "max_width_ratio": 1.2})
    for name in KNOWN:
        for option in range(3):
            lo, hi = g.width_range(task, GRASP_TYPES[option])
            try:
                cands = _generate(g, task, name, option)
            except InvalidData as exc:
                assert name in str(exc) and GRASP_TYPES[option] in str(exc) and "width outside" in str(exc)
                continue
            assert all(lo <= c.info["width"] <= hi for c in cands)
            assert lo == pytest.approx(0.8 * NOMINAL_APERTURE[GRASP_TYPES[option]])
    with pytest.raises(InvalidData, match="'can'.*'pinch'"):  # 66 mm does not fit [28, 42] mm
        _generate(g, task, "can", PINCH)


def test_thumb_index_convention_matches_the_scripted_grasps(task):
    """The labelling rule puts the thumb where every demonstration and placeholder candidate has it."""
    for option, gtype in enumerate(GRASP_TYPES):
        axes = LABEL_AXES[DEFAULT_GRASP_TYPES[gtype].approach]
        S = [local.s for _, local, _ in task.demonstrations(option)]
        S += [
            c.s for c in task.candidates(task.context_for(task.library.get("can")), option, 5, np.random.default_rng(0))
        ]
        S = np.array(S)
        assert thumb_first(S[:, 0:3], S[:, 6:9], axes).all()
        assert not thumb_first(S[:, 6:9], S[:, 0:3], axes).any()


def test_world_frame_labelling_on_a_turned_object(gen, moved_task):
    for c in _generate(gen, moved_task, "bar", WRAP):
        pt, _, pi, _ = _contacts(c)
        assert (pi - pt)[1] > 0
    for c in _generate(gen, moved_task, "small_box", PINCH):
        pt, _, pi, _ = _contacts(c)
        assert (pi - pt)[0] > 0


def test_contacts_keep_clear_of_the_table(task):
    g = AntipodalCandidates()
    cands = _generate(g, task, "matchbox", PINCH, n=20)  # 20 mm tall
    assert min(min(c.s[2], c.s[8]) for c in cands) >= g.table_clearance(task) == pytest.approx(0.0085)
    with pytest.raises(InvalidData, match="table"):
        _generate(AntipodalCandidates({"table_clearance": 0.021}), task, "matchbox", PINCH)


class _OneObjectTask:
    """A minimal task presenting one object (no hand, no table: the generator's fallbacks)."""

    option_names = GRASP_TYPES
    context_dim = 12

    def __init__(self, obj):
        self.obj = obj

    def object_for(self, context):
        return self.obj

    def context(self):
        return GlobalContext(key=self.obj.name, features=np.concatenate([np.zeros(4), self.obj.extents]))


def test_friction_cone_separates_a_cylinder_from_a_tapered_one(task):
    """A frustum (radius 30 -> 10 mm over 100 mm) tilts its wall normals by b = atan(0.2) up, so opposite walls
    meet at 2b = 22.6 deg: inside a 30-deg cone, outside a 15-deg one (refused). The pair's axis can split the
    opposition between the two cones but not undo it: 2b / 2 <= max cone angle <= 30 deg."""
    cone = _OneObjectTask(revolved("t_cone", "power", [(0.0, 0.03), (0.1, 0.01)], 0.2))
    mu30 = {"friction": float(np.tan(np.radians(30))), "n_samples": 200}
    cands = AntipodalCandidates(mu30).generate(cone, cone.context(), POWER, 5, np.random.default_rng(0))
    two_b = np.degrees(2 * np.arctan(0.2))
    for c in cands:
        _, nt, _, ni = _contacts(c)
        opposition = np.degrees(np.arccos(-nt @ ni))
        assert opposition == pytest.approx(two_b, abs=0.5)  # facets of a 24-gon: slightly less than 2b
        worst = max(c.info["cone_angles_deg"])
        assert opposition / 2 - 1e-9 <= worst <= 30 + 1e-9
        assert c.info["terms"]["antipodal"] == pytest.approx(worst / 30)
    can = AntipodalCandidates(mu30).generate(
        task, task.context_for(task.library.get("can")), POWER, 5, np.random.default_rng(0)
    )
    assert max(c.info["terms"]["antipodal"] for c in can) < min(c.info["terms"]["antipodal"] for c in cands)
    with pytest.raises(InvalidData, match="(?s)'t_cone'.*'power'.*friction cones"):
        AntipodalCandidates({"friction": float(np.tan(np.radians(15)))}).generate(
            cone, cone.context(), POWER, 5, np.random.default_rng(0)
        )


def test_unknown_options_and_bad_contexts_refused(gen, task):
    ctx = task.context_for(task.library.get("can"))
    for option in (3, -1, 1.0, "power"):
        with pytest.raises(InvalidData, match="grasp types"):
            gen.generate(task, ctx, option, 2, np.random.default_rng(0))
    bad = GlobalContext(key="can", features=np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(InvalidData, match="finite"):
        gen.generate(task, bad, POWER, 2, np.random.default_rng(0))
    only_pinch = AntipodalCandidates({"grasp_types": {"pinch": DEFAULT_GRASP_TYPES["pinch"].model_dump()}})
    with pytest.raises(InvalidData, match="'power'"):
        only_pinch.generate(task, ctx, POWER, 2, np.random.default_rng(0))

    class NoObjects:
        name, option_names, context_dim = "toy", GRASP_TYPES, 12

    with pytest.raises(ConfigError, match="object"):
        gen.generate(NoObjects(), ctx, POWER, 2, np.random.default_rng(0))


def test_config_is_strict():
    for bad in (
        {"n_sampels": 10},
        {"n_samples": 0},
        {"friction": 0.0},
        {"width_weight": -0.1},
        {"density": float("nan")},
        {"min_width_ratio": 1.0, "max_width_ratio": 0.9},
        {"grasp_types": {"pinch": {"approach": "top", "nominal_aperture": 0.03, "height_band": (0.6, 0.5)}}},
        {"grasp_types": {"pinch": {"approach": "below", "nominal_aperture": 0.03, "height_band": (0, 1)}}},
        {"line_radius": -0.001},
        {"table_clearance": -0.01},
    ):
        with pytest.raises(ValidationError):
            AntipodalConfig(**bad)


def test_plugin_registers_antipodal():
    entry = isolated_registry([antipodal_plugin])["candidate_generators"].get("antipodal")
    assert entry.load() is AntipodalCandidates and entry.config_model() is AntipodalConfig
    assert tuple(entry.requires) == () and entry.install_hint == "pip install prefgrasp-candidates-antipodal"
    eps = [ep for ep in importlib.metadata.entry_points(group="prefgrasp") if ep.name == "antipodal"]
    assert [ep.value for ep in eps] == ["prefgrasp_candidates_antipodal.plugin"]


def test_plugin_module_imports_nothing_heavy():
    code = (
        "import sys, prefgrasp_candidates_antipodal.plugin; "
        "print([m for m in ('prefgrasp_candidates_antipodal.generator', 'scipy.spatial', 'trimesh') "
        "if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
