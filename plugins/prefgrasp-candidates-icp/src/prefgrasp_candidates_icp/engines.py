"""The registration engine of the ICP generator: ``engine = "kiss-icp"`` (default) or ``"trimesh"``, or a table
``{type = ..., ...the engine's own settings}`` (a pydantic discriminated union on ``type``)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field

from prefgrasp_core.config import StrictModel

__all__ = ["KissICPEngine", "TrimeshEngine", "Engine", "shorthand"]


def shorthand(value: Any) -> Any:
    """``"name"`` means ``{type = "name"}`` (the engine's, or cloud's, defaults)."""
    return {"type": value} if isinstance(value, str) else value


class KissICPEngine(StrictModel):
    """kiss-icp: coarse-to-fine voxel maps with a robust kernel (:class:`.registration.Registrar`)."""

    type: Literal["kiss-icp"] = "kiss-icp"
    voxel_size: float = Field(0.002, gt=0, description="m, finest kiss-icp voxel")
    levels: int = Field(3, ge=1, le=6, description="coarse-to-fine registration levels (voxel doubles each)")
    max_correspondence_distance: float | None = Field(None, gt=0, description="m, finest level (default 3 voxels)")

    def registrar(self, *, inlier_radius: float | None, n_yaw: int, principal: bool, max_iterations: int):
        from .registration import Registrar

        return Registrar(
            self.voxel_size,
            levels=self.levels,
            max_correspondence_distance=self.max_correspondence_distance,
            inlier_radius=inlier_radius,
            n_yaw=n_yaw,
            principal=principal,
            max_iterations=max_iterations,
        )


#: m, the trimesh engine's inlier radius r when none is configured (two of kiss-icp's default voxels)
TRIMESH_INLIER_RADIUS = 2.0 * KissICPEngine.model_fields["voxel_size"].default


class TrimeshEngine(StrictModel):
    """``trimesh.registration.icp``: plain point-to-point ICP with the same starts and error
    (:class:`.trimesh_engine.TrimeshRegistrar`)."""

    type: Literal["trimesh"] = "trimesh"

    def registrar(self, *, inlier_radius: float | None, n_yaw: int, principal: bool, max_iterations: int):
        from .trimesh_engine import TrimeshRegistrar

        return TrimeshRegistrar(
            inlier_radius or TRIMESH_INLIER_RADIUS, n_yaw=n_yaw, principal=principal, max_iterations=max_iterations
        )


Engine = Annotated[KissICPEngine | TrimeshEngine, Field(discriminator="type"), BeforeValidator(shorthand)]
