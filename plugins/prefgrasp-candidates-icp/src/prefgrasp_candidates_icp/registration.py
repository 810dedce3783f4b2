"""Rigid registration of a source cloud (a contact template C_j) onto a target cloud (a patch p_i) with kiss-icp,
and the matching error d_ij of Algorithm 2 (thesis §3.3.1).

ICP: kiss-icp's point-to-point ICP with a robust (Geman-McClure) kernel against a voxel hash map of the target.
Its correspondence search only looks into the voxels around a point, so the alignment runs coarse to fine over
``levels`` maps (voxel sizes v·2^(L-1), ..., v), each with max correspondence distance 3× its voxel (the finest
level: ``max_correspondence_distance``) and kernel scale 1× its voxel, from several starting poses
(:func:`starting_poses`). kiss-icp returns a pose only; the error is computed here.

Matching error (our choice; the thesis does not define d). With δ_i the distance of transformed source point i
to its nearest target point and r the inlier radius,

    d = (1/m) Σ_i min(δ_i, r)  +  r · (1/m) Σ_i [δ_i > r],        d ∈ [0, 2r]  (metres)

i.e. the truncated mean nearest-neighbour distance plus r times the share of source points without a target
neighbour within r. A perfect fit scores 0; a source with no overlap scores the worst value 2r, never a good one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from prefgrasp_core.errors import InvalidData

__all__ = [
    "MIN_POINTS",
    "Match",
    "RegistrationTarget",
    "Registrar",
    "best_over_starts",
    "check_cloud",
    "matching_error",
    "normalised_error",
    "refined_match",
    "starting_poses",
    "transform",
]

MIN_POINTS = 10
#: the 4 proper sign flips of a principal frame's axes (the principal-axis starting poses)
PRINCIPAL_FLIPS = ((1, 1, 1), (-1, -1, 1), (-1, 1, -1), (1, -1, -1))
_COLLINEAR_RATIO = 1e-3  # 2nd / 1st principal spread below this: a line (rotation about it is undetermined)


def check_cloud(points, name: str, min_points: int = MIN_POINTS) -> np.ndarray:
    """(n, 3) float64 copy of ``points``; refuses non-(n, 3), NaN/inf, fewer than ``min_points`` points, and
    clouds whose points all lie on one line (or one point) -- their pose is not determined."""
    arr = np.array(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidData(f"{name} must be an (n, 3) point cloud, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidData(f"{name} contains NaN or inf coordinates: drop or repair those points first")
    if len(arr) < min_points:
        raise InvalidData(
            f"{name} has {len(arr)} points; registration needs at least {min_points} "
            "(enlarge the patch or the contact part)"
        )
    spread = np.linalg.svd(arr - arr.mean(axis=0), compute_uv=False) / np.sqrt(len(arr))
    if spread[0] < 1e-9 or spread[1] < _COLLINEAR_RATIO * spread[0]:
        raise InvalidData(
            f"{name} is degenerate (all points on one line or at one spot; principal spreads "
            f"{spread.tolist()} m): its pose cannot be estimated"
        )
    return arr


def transform(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (n, 3) mapped by the homogeneous transform T (4, 4)."""
    return points @ T[:3, :3].T + T[:3, 3]


def matching_error(source_moved: np.ndarray, target_tree: cKDTree, inlier_radius: float) -> tuple[float, float, float]:
    """(d, mean truncated distance, overlap) of already-transformed source points (m, 3) against a target tree;
    overlap = share of source points with a target point within ``inlier_radius``. See the module docstring."""
    if len(source_moved) == 0 or target_tree.n == 0:
        return 2.0 * inlier_radius, inlier_radius, 0.0
    dist, _ = target_tree.query(source_moved, k=1, distance_upper_bound=inlier_radius)
    inlier = np.isfinite(dist) & (dist <= inlier_radius)
    truncated = np.where(inlier, dist, inlier_radius)
    mean = float(truncated.mean())
    overlap = float(inlier.mean())
    return mean + inlier_radius * (1.0 - overlap), mean, overlap


def normalised_error(d: float, inlier_radius: float) -> float:
    """d̄ = d / (2 r) ∈ [0, 1]: the matching error d (m, in [0, 2r]) on the 0-1 scale of the other candidate
    generators (0: a perfect fit; 1: no source point within r of the target)."""
    return float(d) / (2.0 * float(inlier_radius))


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def principal_frame(points: np.ndarray) -> np.ndarray:
    """(3, 3) right-handed principal axes (columns, largest spread first)."""
    _, _, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    R = vt.T.copy()
    if np.linalg.det(R) < 0:
        R[:, 2] *= -1
    return R


def starting_poses(source: np.ndarray, target: np.ndarray, n_yaw: int = 4, principal: bool = True) -> list[np.ndarray]:
    """Initial guesses (4, 4) that put the source's centroid on the target's centroid, rotated about the vertical
    through it by k·2π/n_yaw (k = 0: the template's own orientation, which upright objects make a good prior)
    and, if ``principal``, the 4 proper rotations that align the source's principal axes with the target's."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    rotations = [rot_z(2 * np.pi * k / n_yaw) for k in range(max(n_yaw, 1))]
    if principal:
        Ps, Pt = principal_frame(source), principal_frame(target)
        for flip in PRINCIPAL_FLIPS:
            rotations.append(Pt @ np.diag(flip) @ Ps.T)
    poses = []
    for R in rotations:
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = ct - R @ cs
        poses.append(T)
    return poses


@dataclass(frozen=True)
class Match:
    """Result of registering a source onto a target: ``pose`` (4, 4) maps source points into the target's frame;
    ``error`` d (m, see the module docstring), ``mean_distance`` (truncated, m) and ``overlap`` in [0, 1]."""

    pose: np.ndarray
    error: float
    mean_distance: float
    overlap: float


class RegistrationTarget:
    """A target cloud prepared once for many registrations: its kiss-icp voxel maps (coarse to fine) and a k-d tree."""

    def __init__(self, points: np.ndarray, voxel_sizes: tuple[float, ...], name: str = "target cloud"):
        from kiss_icp.mapping import VoxelHashMap

        self.points = check_cloud(points, name)
        self.tree = cKDTree(self.points)
        self.maps = []
        for v in voxel_sizes:
            vmap = VoxelHashMap(voxel_size=v, max_distance=1.0e6, max_points_per_voxel=20)
            vmap.add_points(self.points)
            self.maps.append(vmap)


class Registrar:
    target_type = RegistrationTarget
    """kiss-icp registration at object scale (see the module docstring).

    ``voxel_size`` (m) of the finest map; ``levels`` maps, each twice as coarse as the next; the finest level's
    ``max_correspondence_distance`` (default 3 voxels); ``inlier_radius`` r of the matching error (default 2 voxels);
    ``n_yaw`` / ``principal``: starting poses; the search stops early once a start reaches ``good_error``
    (default r/4). One thread: results are identical run to run.
    """

    def __init__(
        self,
        voxel_size: float = 0.002,
        *,
        levels: int = 3,
        max_correspondence_distance: float | None = None,
        inlier_radius: float | None = None,
        n_yaw: int = 4,
        principal: bool = True,
        max_iterations: int = 100,
        convergence: float = 1e-6,
        good_error: float | None = None,
    ):
        from kiss_icp.registration import Registration

        if not (np.isfinite(voxel_size) and voxel_size > 0):
            raise InvalidData(f"voxel size must be a positive number of metres, got {voxel_size!r}")
        if levels < 1:
            raise InvalidData(f"need at least one registration level, got {levels}")
        self.voxel_sizes = tuple(voxel_size * 2.0**k for k in range(levels - 1, -1, -1))
        self.max_correspondence_distance = float(max_correspondence_distance or 3.0 * voxel_size)
        self.inlier_radius = float(inlier_radius or 2.0 * voxel_size)
        self.n_yaw, self.principal = int(n_yaw), bool(principal)
        self.good_error = float(self.inlier_radius / 4 if good_error is None else good_error)
        self._icp = Registration(
            max_num_iterations=int(max_iterations), convergence_criterion=float(convergence), max_num_threads=1
        )

    def target(self, points, name: str = "target cloud") -> RegistrationTarget:
        return RegistrationTarget(points, self.voxel_sizes, name)

    def align(self, source: np.ndarray, target: RegistrationTarget, initial: np.ndarray) -> np.ndarray:
        """Coarse-to-fine kiss-icp from ``initial`` (4, 4); the refined pose (4, 4)."""
        T = np.asarray(initial, float)
        for level, (v, vmap) in enumerate(zip(self.voxel_sizes, target.maps)):
            finest = level == len(self.voxel_sizes) - 1
            max_corr = self.max_correspondence_distance if finest else 3.0 * v
            T = np.asarray(self._icp.align_points_to_map(source, vmap, T, max_corr, v), float)
        return T

    def refine(self, source: np.ndarray, target: RegistrationTarget, initial: np.ndarray) -> np.ndarray:
        """kiss-icp at the finest level only from a pose (4, 4) already within a few voxels (a coarse alignment's);
        the refined pose (4, 4)."""
        T = np.asarray(initial, float)
        v, vmap = self.voxel_sizes[-1], target.maps[-1]
        return np.asarray(self._icp.align_points_to_map(source, vmap, T, self.max_correspondence_distance, v), float)

    def register(self, source, target: RegistrationTarget | np.ndarray, initial_poses=None) -> Match:
        """The best Match of ``source`` (n, 3) onto ``target`` over the starting poses (lowest error; ties: first)."""
        return best_over_starts(self, source, target, initial_poses)


def refined_match(engine, source: np.ndarray, target, initial: np.ndarray) -> Match:
    """``engine.refine`` of a checked ``source`` (n, 3) from ``initial`` (4, 4) on a prepared target, scored by the
    matching error; the initial pose is kept if the refinement is not finite or scores worse."""
    moved = transform(initial, source)
    start = Match(initial, *matching_error(moved, target.tree, engine.inlier_radius))
    T = engine.refine(source, target, initial)
    if not np.all(np.isfinite(T)):
        return start
    refined = Match(T, *matching_error(transform(T, source), target.tree, engine.inlier_radius))
    return refined if refined.error <= start.error else start


def best_over_starts(engine, source, target, initial_poses=None) -> Match:
    """Register ``source`` (n, 3) from each starting pose with ``engine.align`` and keep the lowest matching error
    (ties: first; stops early at ``engine.good_error``). ``target``: the engine's prepared target
    (``engine.target_type``) or raw points. Shared by every registration engine, so that they differ in the
    alignment step only."""
    src = check_cloud(source, "source cloud (contact template)")
    if not isinstance(target, engine.target_type):
        target = engine.target(target)
    starts = (
        initial_poses
        if initial_poses is not None
        else starting_poses(src, target.points, engine.n_yaw, engine.principal)
    )
    best = None
    for T0 in starts:
        T = engine.align(src, target, T0)
        if not np.all(np.isfinite(T)):
            continue
        d, mean, overlap = matching_error(transform(T, src), target.tree, engine.inlier_radius)
        if best is None or d < best.error:
            best = Match(T, d, mean, overlap)
        if best.error <= engine.good_error:
            break
    if best is None:
        return Match(np.eye(4), 2.0 * engine.inlier_radius, engine.inlier_radius, 0.0)
    return best
