"""Rigid registration of a source cloud (a contact template C_j) onto a target cloud (a patch p_i) with trimesh's
ICP: the same interface, starting poses and matching error d as the kiss-icp :class:`~.registration.Registrar`, so
the two engines can be swapped and compared on equal terms (thesis §3.3.1, Algorithm 2).

ICP: ``trimesh.registration.icp`` -- plain point-to-point ICP. Each iteration pairs every source point with its
nearest target point (a k-d tree of the target, no distance cut-off, no robust kernel) and solves for the rigid
transform minimising the mean squared distance of the pairs (Procrustes / Kabsch, here with reflection and
scaling switched off, which trimesh allows by default). It stops after ``max_iterations`` or once that cost
(m²) falls by less than ``convergence``. trimesh's default tolerance of 1e-5 m² is (3 mm)²: it would stop
object-scale registrations after the first step, hence the much smaller default here.

Differences from the kiss-icp engine: one level instead of coarse-to-fine voxel maps, every correspondence is
used (a source point without a true counterpart pulls the pose towards the nearest target point), and trimesh
builds its k-d tree of the target anew on every call. The starting poses
(:func:`~.registration.starting_poses`) and the early stop at ``good_error`` are the same; the matching error
d ∈ [0, 2r] is :func:`~.registration.matching_error`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from prefgrasp_core.errors import InvalidData

from .registration import Match, best_over_starts, check_cloud

__all__ = ["PointTarget", "TrimeshRegistrar"]


class PointTarget:
    """A target cloud (n, 3) checked once for many registrations, with the k-d tree of the matching error."""

    def __init__(self, points, name: str = "target cloud"):
        self.points = check_cloud(points, name)
        self.tree = cKDTree(self.points)


class TrimeshRegistrar:
    """trimesh ICP registration at object scale (see the module docstring).

    ``inlier_radius`` r (m) of the matching error (default 4 mm, the kiss-icp engine's default of 2 voxels of
    2 mm); ``n_yaw`` / ``principal``: starting poses; ``max_iterations`` per start; ``convergence`` (m²): stop
    once an iteration lowers the mean squared correspondence distance by less; the search over starts stops early
    once one reaches ``good_error`` (default r/4). Deterministic: no randomness, one thread.
    """

    target_type = PointTarget

    def __init__(
        self,
        inlier_radius: float = 0.004,
        *,
        n_yaw: int = 4,
        principal: bool = True,
        max_iterations: int = 100,
        convergence: float = 1e-12,
        good_error: float | None = None,
    ):
        if not (np.isfinite(inlier_radius) and inlier_radius > 0):
            raise InvalidData(f"inlier radius must be a positive number of metres, got {inlier_radius!r}")
        if int(max_iterations) < 1:
            raise InvalidData(f"need at least one ICP iteration, got max_iterations = {max_iterations}")
        if not (np.isfinite(convergence) and convergence >= 0):
            raise InvalidData(f"convergence must be a non-negative cost change in m², got {convergence!r}")
        self.inlier_radius = float(inlier_radius)
        self.n_yaw, self.principal = int(n_yaw), bool(principal)
        self.max_iterations = int(max_iterations)
        self.convergence = float(convergence)
        self.good_error = float(self.inlier_radius / 4 if good_error is None else good_error)

    def target(self, points, name: str = "target cloud") -> PointTarget:
        return PointTarget(points, name)

    def align(self, source: np.ndarray, target: PointTarget, initial: np.ndarray) -> np.ndarray:
        """trimesh ICP of ``source`` (m, 3) onto the target from ``initial`` (4, 4); the refined pose (4, 4)."""
        from trimesh.registration import icp

        T, _, _ = icp(
            source,
            target.points,
            initial=np.asarray(initial, float),
            threshold=self.convergence,
            max_iterations=self.max_iterations,
            reflection=False,
            scale=False,
        )
        return np.asarray(T, float)

    def refine(self, source: np.ndarray, target: PointTarget, initial: np.ndarray) -> np.ndarray:
        """trimesh ICP from a pose (4, 4) near the optimum (a coarse alignment's): the same as :meth:`align`."""
        return self.align(source, target, initial)

    def register(self, source, target: PointTarget | np.ndarray, initial_poses=None) -> Match:
        """The best Match of ``source`` (m, 3) onto ``target`` over the starting poses (lowest error; ties: first)."""
        return best_over_starts(self, source, target, initial_poses)
