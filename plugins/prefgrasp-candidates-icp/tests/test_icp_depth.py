"""cloud = "depth": patches from a simulated depth camera's partial cloud (the MuJoCo plugin), templates from the
surface clouds; a finger on an unseen side keeps the mapped template contact."""

import ctypes.util

import numpy as np
import pytest
from pydantic import ValidationError

from icp_fixtures import POWER, side_grasp
from prefgrasp_candidates_icp.generator import ICPCandidates, ICPConfig
from prefgrasp_candidates_icp.matching import ObjectCloud, match_patch
from prefgrasp_candidates_icp.registration import Match
from prefgrasp_candidates_icp.templates import templates_from_database
from prefgrasp_core.errors import ConfigError, PluginNotFound, PluginNotInstalled
from prefgrasp_scene.contact_db import ContactDatabase

CAMERA = {"views": 2, "width": 96, "height": 72, "distance": 0.3}


def _has_depth_camera() -> bool:
    try:
        import prefgrasp_sim_mujoco.depth  # noqa: F401
    except ImportError:
        return False
    return ctypes.util.find_library("OSMesa") is not None


def test_depth_needs_the_mujoco_plugin(monkeypatch):
    """The camera comes from the component registry: without the MuJoCo plugin the error names its install."""
    from prefgrasp_core import plugins
    from prefgrasp_core.config import parse_config, resolve_components

    monkeypatch.setenv("PREFGRASP_DISABLE_PLUGINS", "mujoco")
    plugins.reset()
    try:
        with pytest.raises(
            PluginNotInstalled,
            match=r"candidates\.cloud\.camera\.type: depth_camera 'mujoco' is "
            r"provided by prefgrasp-sim-mujoco.*pip install",
        ):
            raw = {"task": {"type": "ballthrow"}, "candidates": {"type": "icp", "cloud": "depth"}}
            resolve_components(parse_config(raw), plugins.get_registry())
        with pytest.raises(ValidationError, match="depth_camera 'mujoco' is provided by prefgrasp-sim-mujoco"):
            ICPCandidates({"cloud": "depth"})
    finally:
        monkeypatch.delenv("PREFGRASP_DISABLE_PLUGINS")
        plugins.reset()


def test_depth_camera_config_is_checked(prefgrasp_plugin_registry):
    import prefgrasp_ballthrow.plugin as ballthrow_plugin
    import prefgrasp_candidates_icp.plugin as icp_plugin
    import prefgrasp_sim_mujoco.plugin as mujoco_plugin
    from prefgrasp_core.config import parse_config, resolve_components

    with pytest.raises(ValidationError, match="depth_camera now belongs to a nested table: write cloud = "):
        ICPConfig(depth_camera={"views": 2})  # the camera is the depth cloud's: cloud = {type = "depth", camera = ...}
    with pytest.raises(ValidationError, match="camera"):
        ICPConfig(cloud={"type": "surface", "camera": "mujoco"})
    reg = prefgrasp_plugin_registry(ballthrow_plugin, icp_plugin, mujoco_plugin)
    raw = {
        "task": {"type": "ballthrow"},
        "candidates": {"type": "icp", "cloud": {"type": "depth", "camera": {"type": "mujoco", "viewz": 2, "width": 8}}},
    }
    with pytest.raises(ConfigError) as exc:
        resolve_components(parse_config(raw), reg)
    message = str(exc.value)
    assert message.startswith("candidates (type 'icp', from ")
    assert "candidates.cloud.camera.viewz: Extra inputs are not permitted (depth_camera 'mujoco', from " in message
    assert "candidates.cloud.camera.width: Input should be greater than or equal to 16" in message
    with pytest.raises(
        PluginNotFound,
        match=r"candidates\.cloud\.camera\.type: no depth_camera named 'mujoko'.*"
        r"Did you mean 'mujoco'",
    ):
        raw["candidates"]["cloud"]["camera"] = "mujoko"
        resolve_components(parse_config(raw), reg)
    config = ICPConfig(cloud="depth")  # shorthand: the default camera with its defaults
    assert config.cloud.camera.type == "mujoco" and config.cloud.camera.config.views == 1


class _FixedMatch:
    """A registrar stand-in that reports the identity pose (the template exactly where it was recorded)."""

    inlier_radius = 0.004

    def target(self, points, name):
        return points

    def register(self, source, target):
        return Match(np.eye(4), 0.001, 0.001, 0.5)


def test_a_finger_on_an_unseen_side_keeps_the_mapped_contact(task):
    can = task.library.get("can")
    db = ContactDatabase("power")
    db.add(can, side_grasp(can, 0.06))  # thumb at +x, index at -x
    (tpl,) = templates_from_database(db)
    P, N = db.object_cloud(can)
    seen = np.linalg.norm(P - tpl.contacts[0], axis=1) > 0.025  # the thumb's side is not in the cloud
    centre = int(np.argmin(np.linalg.norm(P[seen] - tpl.contacts[1], axis=1)))
    partial = match_patch(ObjectCloud("can", P[seen], N[seen], partial=True), centre, [tpl], _FixedMatch(), 0.05, 0.03)
    assert partial.info["unseen"] == ["thumb"]
    assert np.allclose(partial.s[0:3], tpl.contacts[0]) and np.allclose(partial.s[3:6], tpl.normals[0])
    assert np.linalg.norm(partial.s[6:9] - tpl.contacts[1]) < 0.004  # the index is snapped onto the cloud
    whole = match_patch(ObjectCloud("can", P[seen], N[seen]), centre, [tpl], _FixedMatch(), 0.05, 0.03)
    assert "unseen" not in whole.info and np.linalg.norm(whole.s[0:3] - tpl.contacts[0]) > 0.02  # nearest point


@pytest.mark.skipif(not _has_depth_camera(), reason="needs the MuJoCo plugin and libOSMesa")
def test_depth_candidates_match_like_surface_ones(task, power_db):
    from prefgrasp_sim_mujoco.depth import depth_cloud

    can = task.library.get("can")
    ctx = task.context_for(can)
    found = {}
    for cloud, camera in (("surface", {}), ("depth", CAMERA)):
        spec = {"type": cloud, "camera": {"type": "mujoco", **camera}} if cloud == "depth" else cloud
        gen = ICPCandidates(ICPConfig(n_patches=4, cloud=spec), databases={"power": power_db})
        found[cloud] = gen.generate(task, ctx, POWER, 1, np.random.default_rng(0))[0]
    surface, depth = found["surface"], found["depth"]
    width = np.linalg.norm(depth.s[0:3] - depth.s[6:9])
    print(
        f"can: best d {surface.info['matching_error_m'] * 1000:.3f} mm (surface cloud), "
        f"{depth.info['matching_error_m'] * 1000:.3f} mm "
        f"(depth camera, 2 views), overlap {depth.info['overlap']:.2f}, width {width * 1000:.1f} mm"
    )
    d_depth, d_surface = depth.info["matching_error_m"], surface.info["matching_error_m"]
    assert d_depth < max(1.5 * d_surface, 0.5 / np.sqrt(power_db.density))
    assert abs(width - 0.066) < 0.004 and depth.s[3:6] @ depth.s[9:12] < -0.9
    points, _ = depth_cloud(can, CAMERA)  # the cloud the patches came from: the contacts are its points
    for x in (depth.s[0:3], depth.s[6:9]):
        assert np.min(np.linalg.norm(points - x, axis=1)) < 1e-9


def test_depth_clouds_of_random_poses_are_kept_in_a_bounded_lru(task, power_db, monkeypatch):
    """Each object pose renders its own depth cloud; only the ``cache`` most recently used poses (and their pools)
    are kept, so random object poses do not grow the generator's memory without bound."""
    import dataclasses

    import prefgrasp_candidates_icp.generator as generator_module

    rendered = []

    def fake_source(camera):
        def source(obj, pos, yaw):
            rendered.append((obj.name, float(yaw)))
            P, N = power_db.object_cloud(obj)
            return ObjectCloud(obj.name, P, N, partial=True)

        return source

    monkeypatch.setattr(generator_module, "depth_cloud_source", fake_source)
    gen = ICPCandidates(
        ICPConfig(n_patches=1, pool_size=2, cloud={"type": "depth", "cache": 2}), databases={"power": power_db}
    )
    can = task.context_for(task.library.get("can"))

    def at(yaw):
        features = np.array(can.features, float)
        features[3] = yaw
        return dataclasses.replace(can, features=features)

    for yaw in (0.1, 0.2, 0.1, 0.3):  # 0.1 is used again before 0.3 arrives: 0.2 is the least recently used
        gen.generate(task, at(yaw), POWER, 1, np.random.default_rng(0))
    state = gen._state(task)
    assert [key[2][3] for key in state.clouds] == [0.1, 0.3]
    assert sorted(key[-1][3] for key in state.pools) == [0.1, 0.3]  # the evicted pose's pool went with it
    assert rendered == [("can", 0.1), ("can", 0.2), ("can", 0.3)]
    gen.generate(task, at(0.2), POWER, 1, np.random.default_rng(0))  # evicted: rendered again
    assert rendered[-1] == ("can", 0.2) and len(state.clouds) == 2
    with pytest.raises(ValidationError, match="cache"):
        ICPConfig(cloud={"type": "depth", "cache": 0})
