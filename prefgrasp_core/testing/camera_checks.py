"""Conformance checks of a depth camera registered with ``prefgrasp_register_depth_cameras``::

    from prefgrasp_core.testing.camera_checks import DepthCameraChecks

    class TestMyCamera(DepthCameraChecks):
        def make_camera(self):
            return MyCamera(MyCameraConfig(...))

        def make_object(self):
            return an object spec (``.name``, ``.bounds`` = (lo (3,), hi (3,)) in its own frame)

        def viewing_direction(self):
            return the unit direction (3,) the camera looks along, in the object's frame (object at the origin)

What a camera promises and is checked here: ``cloud(obj, object_pos, object_yaw)`` returns points (n, 3) and unit
normals (n, 3), finite, in the object's frame, on the object (within its bounding box, up to ``surface_tolerance``),
on the side the camera faces with normals turned towards it, the same for the same object and pose, and (in the
object's frame) about the same wherever the object stands.
"""

from __future__ import annotations

import numpy as np
import pytest

from .conformance import ConformanceBase

__all__ = ["DepthCameraChecks"]


class DepthCameraChecks(ConformanceBase):
    """Needs ``make_camera()``, ``make_object()`` and ``viewing_direction()`` (see the module docstring)."""

    surface_tolerance = 0.005  # m: depth noise and pixel footprint
    moved_tolerance = 0.005  # m: centroid shift (object frame) when the object stands elsewhere
    min_points = 20

    def make_camera(self):
        raise NotImplementedError

    def make_object(self):
        raise NotImplementedError

    def viewing_direction(self) -> np.ndarray:
        raise NotImplementedError

    @pytest.fixture
    def camera(self):
        return self.make_camera()

    @pytest.fixture
    def obj(self):
        return self.make_object()

    def _cloud(self, camera, obj, pos=(0.0, 0.0, 0.0), yaw=0.0):
        points, normals = camera.cloud(obj, object_pos=pos, object_yaw=yaw)
        return np.asarray(points, float), np.asarray(normals, float)

    def test_cloud_is_finite_with_unit_normals(self, camera, obj):
        points, normals = self._cloud(camera, obj)
        assert points.ndim == 2 and points.shape[1] == 3 and points.shape[0] >= self.min_points
        assert normals.shape == points.shape
        assert np.all(np.isfinite(points)) and np.all(np.isfinite(normals))
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)

    def test_points_lie_on_the_object(self, camera, obj):
        points, _ = self._cloud(camera, obj)
        lo, hi = (np.asarray(b, float) for b in obj.bounds)
        tol = self.surface_tolerance
        assert np.all(points >= lo - tol) and np.all(points <= hi + tol)

    def test_cloud_is_the_side_facing_the_camera(self, camera, obj):
        points, normals = self._cloud(camera, obj)
        d = np.asarray(self.viewing_direction(), float)
        d = d / np.linalg.norm(d)
        lo, hi = (np.asarray(b, float) for b in obj.bounds)
        assert np.mean((points - (lo + hi) / 2) @ d) < 0  # nearer the camera than the centre
        assert np.mean(normals @ d < 0) > 0.8  # seen surfaces face their camera

    def test_same_pose_same_cloud(self, camera, obj):
        a, b = self._cloud(camera, obj, (0.05, -0.02, 0.0), 0.3), self._cloud(camera, obj, (0.05, -0.02, 0.0), 0.3)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])

    def test_cloud_is_in_the_object_frame(self, camera, obj):
        here, _ = self._cloud(camera, obj)
        moved, _ = self._cloud(camera, obj, (0.1, 0.05, 0.0), 0.0)
        assert np.linalg.norm(here.mean(axis=0) - moved.mean(axis=0)) < self.moved_tolerance
