"""One pass of Algorithm 2's loop (thesis §3.3.1) in the object frame: a partial cloud p_i around a surface point,
its best template j* by ICP, the grasp part p̂_i and the local context s_i.

With P the object's cloud (object frame) and C_1..C_M the templates:

1. p_i: a surface point c with outward normal n is moved ``inset`` into the object (c − h·n) and p_i holds the
   points of P within ``radius`` of it (a two-finger template's centroid lies inside the object);
2. [d_ij, H_ij] = ICP(p_i, C_j) for every template (:class:`~.registration.Registrar`); j* = argmin_j d_ij
   (ties: the first); :mod:`.search` says how (by default a batched coarse alignment of all templates, then the
   engine's refinement of the best few);
3. grasp part p̂_i = the points of P within the inlier radius r of H_ij* C_j*, split by finger (each template point
   is labelled with its nearest finger contact);
4. s_i = [x_thumb, n_thumb, x_index, n_index]: the template's finger contact mapped by H_ij*, moved onto the
   finger's grasp part (its nearest point there), and the normalised mean normal of P within r of that point.
   Deviation: the thesis takes the grasp part's centre; a centre of a curved part lies inside the object, so the
   mapped contact is snapped to the surface instead.

A finger whose grasp part is empty: on a complete cloud its nearest point of P is used; on a *partial* cloud (a depth
camera's, where the finger's side may be unseen) the mapped template contact and normal are kept (``info["unseen"]``
names those fingers), since the nearest seen point would put the finger on the wrong side of the object.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from prefgrasp_core.errors import InvalidData

from .registration import MIN_POINTS, Registrar, transform
from .search import ExhaustiveMatcher
from .templates import FINGERS_OF_S, Template

__all__ = ["ObjectCloud", "PatchMatch", "match_patch", "patch_geometry"]


@dataclass(frozen=True)
class ObjectCloud:
    """The cloud P of one object, object frame: ``points`` (n, 3), outward unit ``normals`` (n, 3), a k-d tree;
    ``partial``: True for a camera's view (not the whole surface)."""

    name: str
    points: np.ndarray
    normals: np.ndarray
    partial: bool = False
    tree: cKDTree = field(init=False, repr=False)

    def __post_init__(self):
        pts, nrm = np.asarray(self.points, float), np.asarray(self.normals, float)
        if pts.ndim != 2 or pts.shape[1] != 3 or nrm.shape != pts.shape or len(pts) < MIN_POINTS:
            raise InvalidData(
                f"the point cloud of {self.name!r} must be (n, 3) points and normals with n >= "
                f"{MIN_POINTS}, got {pts.shape} and {nrm.shape}"
            )
        if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(nrm))):
            raise InvalidData(f"the point cloud of {self.name!r} contains NaN or inf")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "normals", nrm)
        object.__setattr__(self, "tree", cKDTree(pts))


@dataclass(frozen=True)
class PatchMatch:
    """A candidate in the object frame: ``s`` (12,), matching error ``error`` d (m), ``info`` (object frame)."""

    s: np.ndarray
    error: float
    info: dict[str, Any]


def patch_geometry(
    templates: Sequence[Template], inlier_radius: float, radius: float | None = None, inset: float | None = None
) -> tuple[float, float]:
    """(radius, inset) of the partial clouds: given values, or from the templates (largest template radius + 2 inlier
    radii; median depth of a template's centroid below its nearest point)."""
    if radius is None:
        radius = max(t.radius for t in templates) + 2 * inlier_radius
    if inset is None:
        inset = float(np.median([t.inset for t in templates]))
    return float(radius), float(inset)


def match_patch(
    cloud: ObjectCloud,
    centre_index: int,
    templates: Sequence[Template],
    registrar: Registrar,
    radius: float,
    inset: float,
    matcher=None,
) -> PatchMatch | None:
    """Steps 1-4 for the partial cloud around point ``centre_index`` of ``cloud``; None if it is too small or
    degenerate to register, or the result is not finite. ``matcher``: how step 2 searches (:mod:`.search`; built for
    these ``templates`` and ``registrar``), default every template from every start."""
    P, N, tree = cloud.points, cloud.normals, cloud.tree
    centre = P[centre_index] - inset * N[centre_index]
    idx = tree.query_ball_point(centre, radius)
    if len(idx) < MIN_POINTS:
        return None
    try:
        target = registrar.target(P[np.sort(idx)], f"patch around point {centre_index} of {cloud.name!r}")
    except InvalidData:
        return None
    j, match = (matcher or ExhaustiveMatcher(registrar, templates)).best(target)
    tpl = templates[j]
    r = registrar.inlier_radius
    H = match.pose
    moved = transform(H, tpl.points)
    mapped_contacts = transform(H, tpl.contacts)
    mapped_normals = tpl.normals @ H[:3, :3].T
    s, unseen = [], []
    for f in range(len(FINGERS_OF_S)):
        near = tree.query_ball_point(moved[tpl.finger == f], r)
        part = np.unique(np.concatenate([np.asarray(a, int) for a in near])) if len(near) else np.zeros(0, int)
        if part.size == 0 and cloud.partial:
            unseen.append(FINGERS_OF_S[f])
            s += [mapped_contacts[f], mapped_normals[f] / np.linalg.norm(mapped_normals[f])]
            continue
        if part.size == 0:  # the finger's template points found no surface: fall back to the nearest point
            _, nearest = tree.query(mapped_contacts[f])
        else:
            nearest = part[np.argmin(np.linalg.norm(P[part] - mapped_contacts[f], axis=1))]
        x = P[nearest]
        around = tree.query_ball_point(x, r)
        nrm = N[around].sum(axis=0) if around else N[nearest]
        norm = np.linalg.norm(nrm)
        nrm = nrm / norm if norm > 1e-9 else N[nearest]
        s += [x, nrm]
    s = np.concatenate(s)
    if not np.all(np.isfinite(s)):
        return None
    info = {
        "overlap": match.overlap,
        "mean_distance": match.mean_distance,
        "template": j,
        "template_object": tpl.source,
        "template_rollout": tpl.rollout,
        "pose": H.tolist(),
        "patch_centre": centre.tolist(),
        "mapped_contacts": mapped_contacts.tolist(),
        "mapped_normals": mapped_normals.tolist(),
    }
    if unseen:
        info["unseen"] = unseen
    return PatchMatch(s=s, error=float(match.error), info=info)
