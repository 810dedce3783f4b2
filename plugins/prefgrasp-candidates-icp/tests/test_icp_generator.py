"""Algorithm 2: candidates from synthetic contact databases on the grasping task's objects (no simulator needed)."""

import numpy as np
import pytest
from pydantic import ValidationError

import prefgrasp_candidates_icp.generator as generator_module
import prefgrasp_candidates_icp.plugin as icp_plugin
from icp_fixtures import POS, POWER, YAW
from prefgrasp_candidates_icp.generator import ICPCandidates, ICPConfig, templates_from_database
from prefgrasp_core.errors import InvalidData
from prefgrasp_core.testing import isolated_registry
from prefgrasp_scene.contact_db import ContactDatabase


def _generator(db, **cfg):
    return ICPCandidates(ICPConfig(n_patches=4, **cfg), databases={"power": db})


def _object_frame(s, pos=(0, 0, 0), yaw=0.0):
    c, si = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -si, 0], [si, c, 0], [0, 0, 1.0]])
    out = []
    for p, n in ((s[0:3], s[3:6]), (s[6:9], s[9:12])):
        out.append(((p - np.asarray(pos)) @ R, n @ R))
    return out


def _check_on_surface_outward(obj, cands, pos=(0, 0, 0), yaw=0.0):
    """Largest distance of a candidate contact to the surface of the (single, convex) object, checking on the way
    that each normal is outward: for a convex piece {x: n_f . x <= c_f}, max_f (n_f . x - c_f) is the signed
    distance of a surface point to the boundary, and the face attaining it holds the point."""
    (piece,) = obj.shapes
    mesh = piece.to_trimesh()
    normals = mesh.face_normals
    offsets = np.einsum("ij,ij->i", normals, mesh.triangles[:, 0])
    worst = 0.0
    for c in cands:
        for p, n in _object_frame(c.s, pos, yaw):
            signed = normals @ p - offsets
            worst = max(worst, abs(float(signed.max())))
            assert abs(np.linalg.norm(n) - 1) < 1e-9
            assert normals[np.argmax(signed)] @ n > 0.5  # outward, like the face the point lies on
            assert np.max(normals @ (p + 0.003 * n) - offsets) > 0.002  # moving along n leaves the object
    return worst


def test_templates_from_database(power_db):
    tpl = templates_from_database(power_db)
    assert len(tpl) == 3
    for t in tpl:
        assert set(np.unique(t.finger)) == {0, 1} and t.contacts.shape == (2, 3)
        assert t.inset > 0.02  # centroid between the opposite contacts, inside the object


def test_candidates_on_surface_with_outward_normals(task, power_db):
    jar = task.library.get("jar")
    cands = _generator(power_db).generate(task, task.context_for(jar), POWER, 3, np.random.default_rng(0))
    assert len(cands) == 3
    worst = _check_on_surface_outward(jar, cands)
    print(f"largest distance of a candidate contact to the jar's mesh: {worst * 1000:.4f} mm")
    assert worst < 1e-4
    assert [c.matching_error for c in cands] == sorted(c.matching_error for c in cands)


def test_world_frame_follows_object_pose(moved_task, power_db):
    can = moved_task.library.get("can")
    cands = _generator(power_db).generate(moved_task, moved_task.context_for(can), POWER, 2, np.random.default_rng(1))
    assert _check_on_surface_outward(can, cands, POS, YAW) < 1e-4


def test_matching_the_demonstration_object_recovers_the_template(task, power_db):
    """On the can itself the best match is near perfect and thumb/index sit on opposite sides (width = diameter)."""
    can = task.library.get("can")
    cands = ICPCandidates(ICPConfig(n_patches=6), databases={"power": power_db}).generate(
        task, task.context_for(can), POWER, 1, np.random.default_rng(2)
    )
    best = cands[0]
    width = np.linalg.norm(best.s[0:3] - best.s[6:9])
    print(
        f"can: best d = {best.info['matching_error_m'] * 1000:.3f} mm, overlap {best.info['overlap']:.2f}, "
        f"thumb-index width {width * 1000:.1f} mm (diameter 66 mm)"
    )
    # the can is symmetric: the template may slide around and along it, onto other samples of the same cloud, so d
    # is at the level of the mean nearest-neighbour distance of a uniform sample, 0.5 / sqrt(density)
    assert best.info["matching_error_m"] < 0.5 / np.sqrt(power_db.density) and best.info["overlap"] > 0.9
    assert abs(width - 0.066) < 0.004
    assert best.s[3:6] @ best.s[9:12] < -0.9  # opposing normals


def test_wrong_object_matches_worse_than_right_one(task, power_db):
    gen = _generator(power_db)
    can, box = task.library.get("can"), task.library.get("matchbox")
    d_can = gen.generate(task, task.context_for(can), POWER, 1, np.random.default_rng(4))[0].matching_error
    d_box = gen.generate(task, task.context_for(box), POWER, 1, np.random.default_rng(4))[0].matching_error
    print(f"best normalised d: can {d_can:.3f}, matchbox {d_box:.3f}")
    assert d_can < d_box


def test_same_seed_same_candidates(task, power_db):
    ctx = task.context_for(task.library.get("jar"))
    a = _generator(power_db).generate(task, ctx, POWER, 3, np.random.default_rng(7))
    b = _generator(power_db).generate(task, ctx, POWER, 3, np.random.default_rng(7))
    c = _generator(power_db).generate(task, ctx, POWER, 3, np.random.default_rng(8))
    assert all(np.array_equal(x.s, y.s) and x.matching_error == y.matching_error for x, y in zip(a, b))
    assert not all(np.array_equal(x.s, y.s) for x, y in zip(a, c))


def test_database_seeded_lazily_once_per_task(task, power_db, monkeypatch):
    calls = []

    def fake_seed(t, **kw):
        calls.append(kw)
        return {"pinch": ContactDatabase("pinch"), "power": power_db, "medium_wrap": ContactDatabase("medium_wrap")}

    monkeypatch.setattr(generator_module.contact_db, "seed_from_demonstrations", fake_seed)
    gen = ICPCandidates({"n_patches": 1, "seed": 5})
    assert calls == []
    ctx = task.context_for(task.library.get("can"))
    gen.generate(task, ctx, POWER, 1, np.random.default_rng(0))
    gen.generate(task, ctx, POWER, 1, np.random.default_rng(1))
    assert calls == [{"seed": 5}]
    with pytest.raises(InvalidData, match="no template"):
        gen.generate(task, ctx, 0, 1, np.random.default_rng(0))  # the pinch database is empty


def test_databases_loaded_from_directory(task, power_db, tmp_path):
    power_db.save(tmp_path / "contacts_power")
    gen = ICPCandidates({"n_patches": 1, "databases": str(tmp_path)})
    c = gen.generate(task, task.context_for(task.library.get("can")), POWER, 1, np.random.default_rng(0))
    assert len(c) == 1 and np.all(np.isfinite(c[0].s))


def test_config_is_strict():
    with pytest.raises(ValidationError):
        ICPConfig(engine={"type": "kiss-icp", "voxel_sise": 0.002})
    with pytest.raises(ValidationError):
        ICPConfig(engine={"type": "kiss-icp", "voxel_size": float("nan")})
    with pytest.raises(
        ValidationError,
        match=r"voxel_size now belongs to a nested table: write engine = "
        r'\{type = "kiss-icp", voxel_size = ...\}',
    ):
        ICPConfig(voxel_size=0.002)  # a kiss-icp setting: it lives in engine = {type = "kiss-icp", ...}
    with pytest.raises(ValidationError):
        ICPConfig(n_patches=0)
    with pytest.raises(ValidationError):
        ICPConfig(patch_radius=-0.01)


def test_engine_is_a_discriminated_union_with_a_name_shorthand():
    from prefgrasp_candidates_icp.engines import KissICPEngine, TrimeshEngine
    from prefgrasp_candidates_icp.trimesh_engine import TrimeshRegistrar

    assert ICPConfig().engine == KissICPEngine() and ICPConfig(engine="kiss-icp").engine == KissICPEngine()
    coarse = ICPCandidates({"engine": {"type": "kiss-icp", "levels": 2, "voxel_size": 0.003}})
    assert coarse.registrar.voxel_sizes == (0.006, 0.003) and coarse.registrar.inlier_radius == 0.006
    trimesh = ICPCandidates({"engine": "trimesh"})
    assert isinstance(ICPConfig(engine="trimesh").engine, TrimeshEngine)
    assert isinstance(trimesh.registrar, TrimeshRegistrar) and trimesh.registrar.inlier_radius == 0.004
    with pytest.raises(ValidationError, match="levels"):
        ICPConfig(engine={"type": "trimesh", "levels": 2})  # trimesh has no coarse-to-fine levels
    with pytest.raises(ValidationError, match="'kiss-icp', 'trimesh'"):
        ICPConfig(engine="kiss_icp")


@pytest.mark.parametrize("example_name", ["grasp_known", "grasp_familiar"])
def test_the_example_icp_variant_validates(prefgrasp_plugin_registry, example_name):
    """The examples' icp variants: their tables validate through the registry, and they keep the examples' gamma
    (d is on the 0-1 scale of the other generators, so no gamma of its own)."""
    import tomllib
    from pathlib import Path

    import prefgrasp_grasping.plugin as grasping_plugin
    import prefgrasp_sim_mujoco.plugin as mujoco_plugin
    from prefgrasp_core.config import parse_config, resolve_components
    from prefgrasp_core.experiment import expand_variants

    example = Path(__file__).resolve().parents[3] / "examples" / f"{example_name}.toml"
    variants = expand_variants(tomllib.loads(example.read_text()))
    raw = variants["icp"]
    reg = prefgrasp_plugin_registry(icp_plugin, grasping_plugin, mujoco_plugin)
    config = resolve_components(parse_config(raw), reg)["candidates"][1]
    assert config.template_update_every == 36 and config.search.type == "coarse" and config.cloud.type == "surface"
    assert raw["upper_policy"]["gamma"] == variants["antipodal"]["upper_policy"]["gamma"] == 20.0


def test_plugin_registers_icp():
    reg = isolated_registry([icp_plugin])
    entry = reg["candidate_generators"].get("icp")
    assert entry.load() is ICPCandidates and entry.config_model() is ICPConfig


def test_a_wrap_without_the_thumb_gives_a_palm_index_template(task):
    """Medium wraps hold with the palm and the curled fingertips, the thumb adducted: the palm takes the thumb's
    slot."""
    from prefgrasp_scene.contacts import GraspContacts

    rod = task.library.get("rod")
    r = rod.extents[0] / 2
    pts = np.array([[-r, 0, 0.06], [r, 0, 0.06], [0.7 * r, 0.7 * r, 0.06]])
    nrm = pts / np.linalg.norm(pts, axis=1, keepdims=True) * [1, 1, 0]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    wrap = GraspContacts(("palm", "index_distal", "middle_distal"), pts, nrm)
    db = ContactDatabase("medium_wrap")
    db.add(rod, wrap)
    (tpl,) = templates_from_database(db)
    assert np.allclose(tpl.contacts, pts[:2]) and np.allclose(tpl.normals, nrm[:2])
    db_no_palm = ContactDatabase("medium_wrap")
    db_no_palm.add(rod, GraspContacts(("index_distal", "middle_distal"), pts[1:], nrm[1:]))
    assert templates_from_database(db_no_palm) == []


def test_trimesh_engine_by_config_gives_candidates_like_kiss_icp(task, power_db):
    from prefgrasp_candidates_icp.trimesh_engine import TrimeshRegistrar

    can = task.context_for(task.library.get("can"))
    gen = _generator(power_db, engine="trimesh")
    assert isinstance(gen.registrar, TrimeshRegistrar)
    a = gen.generate(task, can, POWER, 2, np.random.default_rng(0))
    b = _generator(power_db).generate(task, can, POWER, 2, np.random.default_rng(0))
    assert all(c.info["matching_error_m"] < 0.004 for c in a + b)
    assert np.allclose(np.linalg.norm(a[0].s[0:3] - a[0].s[6:9]), np.linalg.norm(b[0].s[0:3] - b[0].s[6:9]), atol=0.01)


def test_matching_error_is_normalised_to_the_0_1_scale(task, power_db):
    """LocalContext.matching_error = d / (2 r): metres divided by the largest d, so one gamma serves all generators."""
    gen = _generator(power_db)
    r = gen.registrar.inlier_radius
    for name in ("can", "matchbox"):
        for c in gen.generate(task, task.context_for(task.library.get(name)), POWER, 3, np.random.default_rng(0)):
            assert 0.0 <= c.matching_error <= 1.0
            assert c.matching_error == pytest.approx(c.info["matching_error_m"] / (2 * r), rel=1e-12)
