"""Coarse global alignment of all templates of a grasp type onto one patch at once: the cheap first stage of
Algorithm 2's [d_ij, H_ij] = ICP(p_i, C_j) (thesis §3.3.1) before the engine's (kiss-icp's) refinement.

Per template C_j (m_j points) a subsample X_j of at most ``points`` points (farthest-point order, so both fingers'
parts are covered) is prepared once per template set (:class:`CoarseTemplates`). For a patch p_i (k-d tree of its
points) every starting pose h of every template (:func:`~.registration.starting_poses`: centroid on centroid,
rotated about the vertical and onto the principal axes) is refined by trimmed point-to-point ICP, all B = J·H
hypotheses in one batch:

    y_bh,l = R_bh x_j,l + t_bh                               (B, m, 3) points moved by the current poses
    z_bh,l = nearest point of p_i to y_bh,l, w_bh,l = [|y - z| <= tau_it]   (one k-d tree query for the batch)
    (R_bh, t_bh) = argmin_{R in SO(3), t} sum_l w_bh,l |R x_j,l + t - z_bh,l|^2     (weighted Kabsch, batched SVD)

with the correspondence radius tau shrinking geometrically over the iterations from the template's radius (any
point of a centroid-aligned start may be that far off) to ``2 r`` (r the inlier radius of the matching error).
Each hypothesis is then scored on its subsample by the matching error d of :mod:`.registration` (truncated mean
distance + r × unmatched share); the best start of each template is kept and scored on the template's full points.
A hypothesis with fewer than 3 correspondences, or collinear ones, keeps its pose for that iteration.

After a third of the iterations only the 2 starts of each template with the lowest trimmed distance
(1/m) Σ_l min(|y - z|, tau) / tau go on (successive halving: a start that is far off by then rarely wins).

Cost: ``iterations`` k-d tree queries of at most B·m points and B 3×3 SVDs per patch, instead of H full engine runs
per template; the engine then refines only the few templates of lowest coarse d (:mod:`.search`). Shapes: J
templates, H starts each (``n_yaw`` + 4 principal), B = J·H hypotheses, m subsample points.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .registration import PRINCIPAL_FLIPS, matching_error, principal_frame, rot_z, transform
from .templates import Template

__all__ = ["CoarseTemplates", "coarse_align", "farthest_points", "kabsch_batch"]

#: correspondences a hypothesis needs for a pose update (a rigid pose is fixed by 3 non-collinear points)
MIN_CORRESPONDENCES = 3


def farthest_points(points: np.ndarray, m: int) -> np.ndarray:
    """Indices (min(m, n),) of a farthest-point subsample of ``points`` (n, 3): the point nearest the centroid
    first, then repeatedly the point farthest from those chosen (deterministic)."""
    n = len(points)
    if m >= n:
        return np.arange(n)
    first = int(np.argmin(np.linalg.norm(points - points.mean(axis=0), axis=1)))
    chosen = [first]
    dist = np.linalg.norm(points - points[first], axis=1)
    for _ in range(m - 1):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return np.asarray(chosen, dtype=np.int64)


@dataclass(frozen=True)
class CoarseTemplates:
    """Templates prepared once for the coarse stage: ``points`` (J, m, 3) farthest-point subsamples padded with
    zeros, ``mask`` (J, m) the real points, ``radius`` (J,) the largest distance of a template point from its
    centroid (m)."""

    points: np.ndarray
    mask: np.ndarray
    radius: np.ndarray
    centroid: np.ndarray
    frame: np.ndarray

    @classmethod
    def prepare(cls, templates: Sequence[Template], points: int) -> CoarseTemplates:
        m = min(int(points), max(len(t.points) for t in templates))
        pts = np.zeros((len(templates), m, 3))
        mask = np.zeros((len(templates), m), bool)
        for j, t in enumerate(templates):
            idx = farthest_points(t.points, m)
            pts[j, : len(idx)] = t.points[idx]
            mask[j, : len(idx)] = True
        return cls(
            pts,
            mask,
            np.array([t.radius for t in templates], float),
            np.stack([t.points.mean(axis=0) for t in templates]),
            np.stack([principal_frame(t.points) for t in templates]),
        )

    def starting_poses(self, target_points: np.ndarray, n_yaw: int, principal: bool) -> np.ndarray:
        """(J, H, 4, 4): :func:`~.registration.starting_poses` of every template on the target, from the
        template structures prepared once (the target's principal frame is computed once for all)."""
        rotations = [np.broadcast_to(rot_z(2 * np.pi * k / n_yaw), (len(self.frame), 3, 3)) for k in range(n_yaw)]
        if principal:
            Pt = principal_frame(target_points)
            for flip in PRINCIPAL_FLIPS:
                rotations.append(Pt @ np.diag(flip) @ np.swapaxes(self.frame, 1, 2))
        R = np.stack(rotations, axis=1)  # (J, H, 3, 3)
        T = np.broadcast_to(np.eye(4), R.shape[:2] + (4, 4)).copy()
        T[..., :3, :3] = R
        T[..., :3, 3] = target_points.mean(axis=0) - (R @ self.centroid[:, None, :, None])[..., 0]
        return T


def kabsch_batch(X: np.ndarray, Z: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted rigid fits of B point sets: X, Z (B, m, 3), weights w (B, m) >= 0. Returns R (B, 3, 3) proper
    rotations, t (B, 3) minimising sum_l w_l |R x_l + t - z_l|^2, and ``ok`` (B,): at least 3 weighted points and a
    cross-covariance of rank >= 2 (otherwise R, t are the identity and should not be used)."""
    W = w.sum(axis=1)
    safe = np.maximum(W, 1e-300)[:, None]
    wX = w[..., None] * X
    mx = wX.sum(axis=1) / safe
    mz = (w[..., None] * Z).sum(axis=1) / safe
    H = np.swapaxes(wX, 1, 2) @ Z - W[:, None, None] * (mx[:, :, None] * mz[:, None, :])  # sum w (x-mx)(z-mz)^T
    U, S, Vt = np.linalg.svd(H)
    V, Ut = np.swapaxes(Vt, 1, 2), np.swapaxes(U, 1, 2)
    flip = np.sign(np.linalg.det(V @ Ut))
    V[:, :, 2] *= np.where(flip == 0, 1.0, flip)[:, None]  # V diag(1, 1, sign det) U^T: a proper rotation
    R = V @ Ut
    ok = (W >= MIN_CORRESPONDENCES) & (S[:, 1] > 1e-12 * np.maximum(S[:, 0], 1e-300))
    R[~ok] = np.eye(3)
    t = mz - (R @ mx[:, :, None])[:, :, 0]
    t[~ok] = 0.0
    return R, t, ok


def _scores(dist: np.ndarray, mask: np.ndarray, r: float) -> np.ndarray:
    """(B,) matching errors d (truncated mean + r x unmatched share, :mod:`.registration`) of (B, m) distances."""
    inlier = mask & (dist <= r)
    return (np.where(inlier, dist, r).sum(axis=1) + r * (mask & ~inlier).sum(axis=1)) / mask.sum(axis=1)


def coarse_align(
    prepared: CoarseTemplates,
    sources: Sequence[np.ndarray],
    target_points: np.ndarray,
    target_tree: cKDTree,
    inlier_radius: float,
    *,
    n_yaw: int,
    principal: bool,
    iterations: int,
    keep: int = 2,
) -> tuple[np.ndarray, np.ndarray]:
    """Coarse poses (J, 4, 4) of the J templates (``sources``: their full points, for the starting poses and the
    final score) on the target, and their matching errors d (J,) on the full template points (see the module
    docstring). After a third of the iterations only the ``keep`` starts of each template with the lowest trimmed
    distance go on (successive halving: a start that is far off by then rarely wins)."""
    J, m = prepared.mask.shape
    starts = prepared.starting_poses(target_points, max(int(n_yaw), 1), principal)  # (J, H, 4, 4)
    H = starts.shape[1]
    owner = np.repeat(np.arange(J), H)  # hypothesis b belongs to template owner[b]
    X, mask = prepared.points[owner], prepared.mask[owner]  # (B, m, 3), (B, m)
    R, t = starts[..., :3, :3].reshape(-1, 3, 3).copy(), starts[..., :3, 3].reshape(-1, 3).copy()
    tau_end = 2.0 * inlier_radius
    tau_start = np.maximum(prepared.radius, tau_end)[owner]
    n_target = len(target_points)
    prune_at = iterations // 3 if H > keep else -1
    for it in range(iterations):
        frac = it / max(iterations - 1, 1)
        tau = tau_start * (tau_end / tau_start) ** frac  # (B,)
        Y = X @ np.swapaxes(R, 1, 2) + t[:, None]
        dist, idx = target_tree.query(Y.reshape(-1, 3), k=1, distance_upper_bound=float(tau.max()))
        dist, idx = dist.reshape(len(X), m), idx.reshape(len(X), m)
        inside = mask & (dist <= tau[:, None])
        if it == prune_at:
            trimmed = np.where(inside, dist, tau[:, None]).sum(axis=1) / mask.sum(axis=1) / tau
            order = np.lexsort((np.arange(len(owner)), trimmed, owner))  # by template, then trimmed distance
            rank = np.empty(len(owner), int)
            rank[order] = np.arange(len(owner)) - np.searchsorted(owner[order], owner[order])
            sel = rank < keep
            X, mask, R, t, owner, tau, tau_start = (a[sel] for a in (X, mask, R, t, owner, tau, tau_start))
            dist, idx, inside = dist[sel], idx[sel], inside[sel]
        Z = target_points[np.minimum(idx, n_target - 1)]
        R_new, t_new, ok = kabsch_batch(X, Z, inside.astype(float))
        R[ok], t[ok] = R_new[ok], t_new[ok]
    Y = X @ np.swapaxes(R, 1, 2) + t[:, None]
    dist, _ = target_tree.query(Y.reshape(-1, 3), k=1, distance_upper_bound=inlier_radius)
    score = _scores(dist.reshape(len(X), m), mask, inlier_radius)
    order = np.lexsort((np.arange(len(owner)), score, owner))  # per template: lowest score first (ties: first start)
    first = order[np.searchsorted(owner[order], np.arange(J))]
    poses = np.broadcast_to(np.eye(4), (J, 4, 4)).copy()
    poses[:, :3, :3], poses[:, :3, 3] = R[first], t[first]
    errors = np.array(
        [matching_error(transform(poses[j], sources[j]), target_tree, inlier_radius)[0] for j in range(J)]
    )
    return poses, errors
