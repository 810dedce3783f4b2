"""Depth camera ``mujoco`` of the component registry: :func:`.depth.depth_cloud` behind the camera interface."""

from __future__ import annotations

from .depth import DepthCameraConfig, depth_cloud

__all__ = ["MujocoDepthCamera"]


class MujocoDepthCamera:
    """The simulated depth camera of :mod:`.depth` with a fixed ``config`` (views, pose, intrinsics, noise)."""

    def __init__(self, config: DepthCameraConfig | None = None):
        self.config = config or DepthCameraConfig()

    def cloud(self, obj, object_pos=(0.0, 0.0, 0.0), object_yaw: float = 0.0):
        """Points (n, 3) and outward unit normals (n, 3) the camera sees of ``obj``, in the object's frame."""
        return depth_cloud(obj, self.config, object_pos=object_pos, object_yaw=object_yaw)
