"""Candidate generator ``icp``: Algorithm 2 of the thesis (§3.3.1), estimation of grasp location candidates.

For option k (grasp type), with the object's point cloud P (outer surface samples, object frame; the same cloud the
contact database uses) and the type's contact templates C_1..C_M (contact parts of successful grasps that touched
with thumb and index):

1. sample a partial cloud p_i ⊂ P: a random surface point c with outward normal n is moved ``patch_inset`` into
   the object (c − h·n) and p_i holds the points of P within ``patch_radius`` of it. A two-finger template's
   centroid lies inside the object, so the default inset and radius come from the templates themselves (median
   depth of a template's centroid below its nearest point; largest template radius + 2 inlier radii);
2. [d_ij, H_ij] = ICP(p_i, C_j) for every template (:class:`~.registration.Registrar`); j* = argmin_j d_ij;
3. grasp part p̂_i = the points of P within the inlier radius of H_ij* C_j*, split by finger (each template point is
   labelled with its nearest finger contact);
4. s_i = [x_thumb, n_thumb, x_index, n_index]: the template's finger contact mapped by H_ij*, moved onto the finger's
   grasp part (its nearest point there) and the normalised mean outward normal of P within the inlier radius of
   that point. Deviation: the thesis takes the grasp part's centre; a centre of a curved part lies inside the object,
   so the mapped contact is snapped to the surface instead. The mapped template normal is kept in ``info``.

s is returned in the world frame (the global context's features [x, y, z, yaw, ...] place the object); d = d_ij*.
With ``n_patches`` > n, the n candidates of lowest d are returned (ties: sampling order).

Databases: loaded from ``databases`` (a directory :func:`~prefgrasp_core.scene.contact_db.save_databases` wrote)
or, on first use, seeded from the task's demonstrations
(:func:`~prefgrasp_core.scene.contact_db.seed_from_demonstrations`, which executes them on the task's simulator),
once per task.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from pydantic import Field
from scipy.spatial import cKDTree

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import InvalidData
from prefgrasp_core.interfaces import CandidateGenerator, LocalContext
from prefgrasp_core.scene import contact_db
from prefgrasp_core.scene.contact_db import ContactDatabase, ContactEntry

from .registration import MIN_POINTS, Registrar, transform

__all__ = ["ICPConfig", "ICPCandidates", "Template", "templates_from_database"]

FINGERS_OF_S = ("thumb", "index")


class ICPConfig(StrictModel):
    n_patches: int | None = Field(None, ge=1, description="partial clouds sampled per call (default: n; "
                                                          "more: the n of lowest matching error are kept)")
    patch_radius: float | None = Field(None, gt=0, description="m, radius of a partial cloud (default: from the "
                                                              "templates)")
    patch_inset: float | None = Field(None, ge=0, description="m, depth of the patch centre below the surface "
                                                             "(default: from the templates)")
    voxel_size: float = Field(0.002, gt=0, description="m, finest kiss-icp voxel")
    levels: int = Field(3, ge=1, le=6, description="coarse-to-fine registration levels (voxel doubles each)")
    max_correspondence_distance: float | None = Field(None, gt=0, description="m, finest level (default 3 voxels)")
    inlier_radius: float | None = Field(None, gt=0, description="m, r of the matching error (default 2 voxels)")
    n_yaw_starts: int = Field(4, ge=1, description="starting poses rotated about the vertical")
    principal_starts: bool = Field(True, description="also start from the 4 principal-axis alignments")
    max_iterations: int = Field(100, ge=1)
    max_templates: int | None = Field(None, ge=1, description="use at most this many templates (the first ones)")
    databases: str | None = Field(None, description="directory of saved contact databases; default: seed from "
                                                    "the task's demonstrations on first use")
    seed: int = Field(0, description="seed of the object point clouds of seeded databases (the candidates' "
                                     "randomness is the rng passed in)")


@dataclass(frozen=True)
class Template:
    """A contact template C_j: ``points`` (m, 3) object frame, ``finger`` (m,) index into FINGERS_OF_S (nearest
    of thumb/index contact), and those fingers' contact points (2, 3) and outward normals (2, 3)."""

    points: np.ndarray
    finger: np.ndarray
    contacts: np.ndarray
    normals: np.ndarray
    source: str

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(self.points - self.points.mean(axis=0), axis=1).max())

    @property
    def inset(self) -> float:
        """Depth of the centroid below the template's nearest point (0 for a one-sided part)."""
        return float(np.linalg.norm(self.points - self.points.mean(axis=0), axis=1).min())


def templates_from_database(db: ContactDatabase) -> list[Template]:
    """Templates of the entries where thumb and index touch and the part has at least MIN_POINTS points."""
    out = []
    for e in db:
        t = _template(e)
        if t is not None:
            out.append(t)
    return out


def _template(e: ContactEntry) -> Template | None:
    fc = [e.contacts.finger_contact(f) for f in FINGERS_OF_S]
    if any(c is None for c in fc) or len(e.part_points) < MIN_POINTS:
        return None
    contacts = np.stack([c.point for c in fc])
    normals = np.stack([c.normal for c in fc])
    finger = np.argmin(np.linalg.norm(e.part_points[:, None, :] - contacts[None], axis=2), axis=1)
    spread = np.linalg.svd(e.part_points - e.part_points.mean(axis=0), compute_uv=False)
    if spread[1] < 1e-3 * spread[0]:
        return None
    return Template(e.part_points.copy(), finger, contacts, normals, e.object)


def _world(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pos, yaw = np.asarray(features[:3], float), float(features[3])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), pos


class ICPCandidates(CandidateGenerator):
    """Algorithm 2 (see the module docstring). ``databases`` {grasp type: ContactDatabase} may be given directly."""

    def __init__(self, config: ICPConfig | dict | None = None, databases: Mapping[str, ContactDatabase] | None = None):
        if isinstance(config, dict):
            config = ICPConfig(**config)
        self.config = config or ICPConfig()
        c = self.config
        self.registrar = Registrar(c.voxel_size, levels=c.levels,
                                   max_correspondence_distance=c.max_correspondence_distance,
                                   inlier_radius=c.inlier_radius, n_yaw=c.n_yaw_starts, principal=c.principal_starts,
                                   max_iterations=c.max_iterations)
        self._given = dict(databases) if databases is not None else None
        self._seeded: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._templates: dict[int, list[Template]] = {}
        self._trees: dict[tuple[int, str], cKDTree] = {}

    # -- databases -----------------------------------------------------------------------------------------------
    def databases(self, task) -> Mapping[str, ContactDatabase]:
        if self._given is not None:
            return self._given
        if self.config.databases is not None:
            self._given = contact_db.load_databases(self.config.databases)
            return self._given
        if task not in self._seeded:
            self._seeded[task] = contact_db.seed_from_demonstrations(task, seed=self.config.seed)
        return self._seeded[task]

    def templates(self, db: ContactDatabase) -> list[Template]:
        if id(db) not in self._templates:
            t = templates_from_database(db)
            self._templates[id(db)] = t[: self.config.max_templates] if self.config.max_templates else t
        return self._templates[id(db)]

    # -- Algorithm 2 ---------------------------------------------------------------------------------------------
    def _generate(self, task, context, option, n, rng):
        names = tuple(task.option_names)
        if not 0 <= option < len(names):
            raise InvalidData(f"option {option} is not one of the task's {len(names)} grasp types {names}")
        gtype = names[option]
        dbs = self.databases(task)
        if gtype not in dbs:
            raise InvalidData(f"no contact database for grasp type {gtype!r} (have {sorted(dbs)})")
        db = dbs[gtype]
        templates = self.templates(db)
        if not templates:
            raise InvalidData(f"the contact database of grasp type {gtype!r} holds no template with thumb and index "
                              "contacts: no successful demonstration of that type to match against")
        obj = task.object_for(context)
        P, N = db.object_cloud(obj)
        key = (id(db), obj.name)
        if key not in self._trees:
            self._trees[key] = cKDTree(P)
        tree = self._trees[key]
        r = self.registrar.inlier_radius
        radius = self.config.patch_radius or max(t.radius for t in templates) + 2 * r
        inset = self.config.patch_inset
        if inset is None:
            inset = float(np.median([t.inset for t in templates]))
        R_w, t_w = _world(context.features)

        found = []
        for i in range(max(n, self.config.n_patches or n)):
            k = int(rng.integers(len(P)))
            centre = P[k] - inset * N[k]
            idx = tree.query_ball_point(centre, radius)
            if len(idx) < MIN_POINTS:
                continue
            patch = P[np.sort(idx)]
            try:
                target = self.registrar.target(patch, f"patch {i} of {obj.name!r}")
            except InvalidData:
                continue
            matches = [self.registrar.register(t.points, target) for t in templates]
            j = int(np.argmin([m.error for m in matches]))
            cand = self._candidate(templates[j], matches[j], P, N, tree, R_w, t_w)
            if cand is not None:
                cand.info.update({"patch": i, "patch_centre": centre.tolist(), "template": j})
                found.append((cand.matching_error, i, cand))
        if not found:
            raise InvalidData(f"no partial cloud of {obj.name!r} was large enough to match (patch radius "
                              f"{radius:.3f} m): increase patch_radius or the database's point density")
        found.sort(key=lambda x: (x[0], x[1]))
        return [c for _, _, c in found[:n]]

    def _candidate(self, tpl: Template, match, P, N, tree, R_w, t_w) -> LocalContext | None:
        r = self.registrar.inlier_radius
        H = match.pose
        moved = transform(H, tpl.points)
        mapped_contacts = transform(H, tpl.contacts)
        mapped_normals = tpl.normals @ H[:3, :3].T
        s = []
        for f in range(len(FINGERS_OF_S)):
            near = tree.query_ball_point(moved[tpl.finger == f], r)
            part = np.unique(np.concatenate([np.asarray(a, int) for a in near])) if len(near) else np.zeros(0, int)
            if part.size == 0:  # the finger's template points found no surface: fall back to the nearest point
                _, nearest = tree.query(mapped_contacts[f])
            else:
                nearest = part[np.argmin(np.linalg.norm(P[part] - mapped_contacts[f], axis=1))]
            x = P[nearest]
            around = tree.query_ball_point(x, r)
            nrm = N[around].sum(axis=0) if around else N[nearest]
            norm = np.linalg.norm(nrm)
            nrm = nrm / norm if norm > 1e-9 else N[nearest]
            s += [R_w @ x + t_w, R_w @ nrm]
        s = np.concatenate(s)
        if not np.all(np.isfinite(s)):
            return None
        info = {"overlap": match.overlap, "mean_distance": match.mean_distance,
                "template_object": tpl.source, "pose": H.tolist(),
                "mapped_contacts": (mapped_contacts @ R_w.T + t_w).tolist(),
                "mapped_normals": (mapped_normals @ R_w.T).tolist()}
        return LocalContext(s=s, matching_error=float(match.error), info=info)
