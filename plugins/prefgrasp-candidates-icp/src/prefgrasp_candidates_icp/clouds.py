"""Object clouds P that Algorithm 2 draws its partial clouds from: the contact database's surface cloud, or the
partial cloud of a simulated depth camera (the MuJoCo plugin's :mod:`prefgrasp_sim_mujoco.depth`)."""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from prefgrasp_core.errors import ConfigError, DependencyNotInstalled
from prefgrasp_scene.contact_db import ContactDatabase

from .matching import ObjectCloud

__all__ = ["surface_cloud", "depth_cloud_source"]

DEPTH_INSTALL_HINT = "pip install prefgrasp-sim-mujoco"


def surface_cloud(db: ContactDatabase, obj) -> ObjectCloud:
    """The database's cloud of ``obj`` (uniform on the outer surface, object frame; the templates' source)."""
    points, normals = db.object_cloud(obj)
    return ObjectCloud(obj.name, points, normals, partial=False)


def depth_cloud_source(camera: Mapping[str, Any]) -> Callable[[Any, np.ndarray, float], ObjectCloud]:
    """A function (object spec, object position (3,), yaw) -> the depth camera's partial ObjectCloud.

    Raises DependencyNotInstalled if the MuJoCo plugin is missing, ConfigError if ``camera`` does not validate."""
    try:
        from prefgrasp_sim_mujoco.depth import DepthCameraConfig, depth_cloud
    except ImportError as exc:
        raise DependencyNotInstalled(f"cloud = 'depth' renders the object with the MuJoCo plugin, which is not "
                                     f"installed ({exc}): {DEPTH_INSTALL_HINT}") from exc
    try:
        config = DepthCameraConfig(**dict(camera))
    except Exception as exc:  # pydantic ValidationError
        raise ConfigError(f"candidates.depth_camera: {exc}") from exc

    def source(obj, pos, yaw) -> ObjectCloud:
        points, normals = depth_cloud(obj, config, object_pos=tuple(float(v) for v in pos), object_yaw=float(yaw))
        return ObjectCloud(obj.name, points, normals, partial=True)

    return source
