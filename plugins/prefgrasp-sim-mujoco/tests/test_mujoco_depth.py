"""The simulated depth camera: geometry of the back-projection, and rendered clouds on the visible surface with
outward normals, reproducible and cached (renders are small: 64x48)."""

import ctypes.util

import numpy as np
import pytest

from prefgrasp_core.testing.camera_checks import DepthCameraChecks
from prefgrasp_scene.objects import default_library
from prefgrasp_sim_mujoco import depth as D

needs_osmesa = pytest.mark.skipif(
    ctypes.util.find_library("OSMesa") is None, reason="libOSMesa not installed (Debian: apt-get install libosmesa6)"
)
SMALL = dict(width=64, height=48, distance=0.3)


@pytest.fixture(scope="module")
def lib():
    return default_library(False)


def _surface_distance(obj, points):
    """Largest |signed distance| of points to a single convex piece (max over its face planes) and, per point,
    the outward normal of the face that attains it."""
    (piece,) = obj.shapes
    mesh = piece.to_trimesh()
    offsets = np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles[:, 0])
    signed = points @ mesh.face_normals.T - offsets
    return np.abs(signed.max(axis=1)), mesh.face_normals[signed.argmax(axis=1)]


def test_cameras_look_at_the_object(lib):
    can = lib.get("can")
    cfg = D.DepthCameraConfig(views=3, azimuth=20.0, elevation=-40.0, distance=0.6)
    target = np.array([0.1, 0.0, 0.06])  # the can's bounding-box centre, moved by the object position
    for i, cam in enumerate(D.cameras(can, cfg, object_pos=(0.1, 0.0, 0.0), object_yaw=0.3)):
        R = cam.rotation
        assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
        to_target = target - cam.position
        assert np.isclose(np.linalg.norm(to_target), 0.6)
        assert np.allclose(-R[:, 2], to_target / 0.6)  # looks along -z
        assert R[2, 1] > 0 and abs(R[2, 0]) < 1e-12  # y up, x horizontal
        az = np.degrees(np.arctan2(-R[1, 2], -R[0, 2]))
        assert np.isclose(az, 20.0 + 120.0 * i - (360.0 if 20.0 + 120.0 * i > 180 else 0.0))
        assert np.isclose(np.degrees(np.arcsin(-R[2, 2])), -40.0)


def test_backprojection_of_a_plane():
    cam = D.Camera("c", np.array([0.0, 0.0, 1.0]), np.eye(3), fovy=60.0, width=40, height=30)  # looks down -z
    depth = np.full((30, 40), 0.8)
    depth[0, 0] = D._ZFAR  # a pixel that sees nothing
    p = D.backproject(depth, cam)
    assert p.shape == (30 * 40 - 1, 3) and np.allclose(p[:, 2], 0.2)
    half_height = 0.8 * np.tan(np.radians(30.0))
    assert np.isclose(p[:, 1].max(), half_height * (1 - 1 / 30))  # top row centre, half a pixel inside
    assert np.isclose(p[:, 0].max(), half_height * 40 / 30 * (1 - 1 / 40))  # square pixels
    assert p[0, 1] > 0 and p[-1, 1] < 0  # row 0 is the top of the image


def test_pca_normals_face_the_viewpoint():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(400, 3))
    sphere = 0.05 * d / np.linalg.norm(d, axis=1, keepdims=True)
    eye = np.array([0.0, 0.0, 0.5])
    seen = sphere[sphere[:, 2] > 0]
    n = D.estimate_normals(seen, np.broadcast_to(eye, seen.shape), k=10)
    radial = seen / 0.05
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.mean(np.einsum("ij,ij->i", n, radial) > 0.95) > 0.95


@needs_osmesa
def test_cloud_is_the_visible_surface_with_outward_normals(lib):
    can = lib.get("can")
    points, normals = D.depth_cloud(can, D.DepthCameraConfig(noise_std=0.0, **SMALL))
    dist, face_normal = _surface_distance(can, points)
    dots = np.einsum("ij,ij->i", normals, face_normal)
    side = points[:, 2] < can.height - 0.003
    r = can.extents[0] / 2
    print(
        f"{len(points)} points; largest distance to the mesh {dist.max() * 1000:.3f} mm; normals: "
        f"{np.mean(dots > 0.8):.3f} within 37 deg of the face normal, worst dot {dots.min():.2f}"
    )
    assert len(points) > 150 and dist.max() < 1e-3
    assert points[:, 2].min() > 0.003  # no table points
    assert points[:, 2].max() > can.height - 1e-3  # the top is seen (camera 30 deg above)
    assert points[side, 0].max() < -0.003 and points[side, 0].min() < -0.9 * r  # only the camera's (-x) side
    assert np.all(dots > 0) and np.mean(dots > 0.8) > 0.95


@needs_osmesa
def test_noisy_cloud_reproducible_and_cached_on_disk(lib, tmp_path, monkeypatch):
    box = lib.get("small_box")
    cfg = D.DepthCameraConfig(noise_std=0.0005, views=2, cache_dir=str(tmp_path), **SMALL)
    a = D.depth_cloud(box, cfg)
    dist, _ = _surface_distance(box, a[0])
    print(f"noise 0.5 mm: {len(a[0])} points, largest distance to the mesh {dist.max() * 1000:.2f} mm")
    assert dist.max() < 2.5e-3
    assert len(list(tmp_path.glob("depth_small_box_*.npz"))) == 1
    D.clear_cache()
    monkeypatch.setattr(D, "render_depth", lambda *a, **k: pytest.fail("rendered although cached on disk"))
    b = D.depth_cloud(box, cfg)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    monkeypatch.undo()
    D.clear_cache()
    c = D.depth_cloud(box, cfg.model_copy(update={"cache_dir": None}))  # rendered again: the same cloud
    assert all(np.array_equal(x, y) for x, y in zip(a, c))
    d = D.depth_cloud(box, cfg.model_copy(update={"cache_dir": None, "seed": 1}))
    assert len(d[0]) != len(a[0]) or not np.array_equal(d[0], a[0])


@needs_osmesa
def test_subprocess_renders_the_same_depth(lib):
    can = lib.get("can")
    cfg = D.DepthCameraConfig(**SMALL)
    cams = D.cameras(can, cfg)
    xml = D.depth_scene_mjcf(can, cams)
    here = D.render_depth(xml, [c.name for c in cams], 64, 48)
    there = D.render_depth(xml, [c.name for c in cams], 64, 48, where="subprocess")
    assert there.shape == (1, 48, 64) and np.allclose(here, there, atol=1e-6)
    assert (there < 0.99 * D._ZFAR).mean() > 0.3  # the table and the can fill much of the view


@needs_osmesa
class TestMujocoDepthCamera(DepthCameraChecks):
    """The registered camera ``mujoco`` (one view along +x, looking down 30°) against the camera conformance."""

    def make_camera(self):
        from prefgrasp_core.testing import isolated_registry
        from prefgrasp_sim_mujoco import plugin

        entry = isolated_registry([plugin])["depth_cameras"].get("mujoco")
        return entry.load()(entry.config_model()(views=1, **SMALL))

    def make_object(self):
        return default_library(False).get("can")

    def viewing_direction(self):
        el = np.radians(D.DepthCameraConfig().elevation)
        return np.array([np.cos(el), 0.0, np.sin(el)])


def test_camera_checks_catch_a_cloud_of_the_far_side(lib):
    """The conformance fails a camera that returns the hidden side (points mirrored through the object's axis)."""

    class FarSide:
        def cloud(self, obj, object_pos=(0.0, 0.0, 0.0), object_yaw=0.0):
            points, normals = D.depth_cloud(obj, dict(views=1, **SMALL), object_pos=object_pos, object_yaw=object_yaw)
            return points * [-1.0, -1.0, 1.0], normals * [-1.0, -1.0, 1.0]

    checks = TestMujocoDepthCamera()
    if ctypes.util.find_library("OSMesa") is None:
        pytest.skip("libOSMesa not installed")
    with pytest.raises(AssertionError):
        checks.test_cloud_is_the_side_facing_the_camera(FarSide(), lib.get("can"))
