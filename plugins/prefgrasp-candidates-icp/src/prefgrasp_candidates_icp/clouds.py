"""Object clouds P that Algorithm 2 draws its partial clouds from: ``cloud = "surface"`` (the contact database's
surface cloud, default) or ``cloud = {type = "depth", camera = {type = "mujoco", ...}}``, the partial cloud of a
simulated depth camera from the component registry (kind ``depth_cameras``; the MuJoCo plugin registers
``mujoco``). A pydantic discriminated union on ``type``; ``"depth"`` alone means the default camera."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field

from prefgrasp_core.config import ComponentOf, ComponentSpec, StrictModel, component_field

from .engines import shorthand
from .matching import ObjectCloud

__all__ = ["SurfaceCloud", "DepthCloud", "Cloud", "surface_cloud", "depth_cloud_source"]


class SurfaceCloud(StrictModel):
    """P is the contact database's cloud of the object (uniform on its outer surface; the templates' source)."""

    type: Literal["surface"] = "surface"


class DepthCloud(StrictModel):
    """P is the partial cloud ``camera`` sees of the object standing on the table."""

    type: Literal["depth"] = "depth"
    camera: Annotated[ComponentSpec, ComponentOf("depth_cameras")] = component_field(
        "mujoco", description="depth camera: name or {type = name, ...its params}"
    )
    cache: int = Field(
        16,
        ge=1,
        description="object poses whose depth clouds (and candidate pools) are kept; the least recently used "
        "is dropped first",
    )


Cloud = Annotated[SurfaceCloud | DepthCloud, Field(discriminator="type"), BeforeValidator(shorthand)]


def surface_cloud(db, obj) -> ObjectCloud:
    """The database's cloud of ``obj`` (uniform on the outer surface, object frame; the templates' source)."""
    points, normals = db.object_cloud(obj)
    return ObjectCloud(obj.name, points, normals, partial=False)


def depth_cloud_source(camera: ComponentSpec) -> Callable[[Any, np.ndarray, float], ObjectCloud]:
    """A function (object spec, object position (3,), yaw) -> the camera's partial ObjectCloud (built once here)."""
    built = camera.build()

    def source(obj, pos, yaw) -> ObjectCloud:
        points, normals = built.cloud(obj, object_pos=tuple(float(v) for v in pos), object_yaw=float(yaw))
        return ObjectCloud(obj.name, points, normals, partial=True)

    return source
