"""Candidate generator ``antipodal``: grasp locations without contact templates.

Algorithm 2 (thesis §3.3.1) matches an object's point cloud to contact parts of earlier successful grasps, so it
needs a contact database per grasp type; the thesis names other ways to generate grasp locations as future work
(§5). This generator needs none: it samples antipodal thumb-index contact pairs on the object's surface.

Per call, for option k (grasp type) and the presented object (global context, features [x, y, z, yaw, ...]):

1. draw ``n_samples`` points p_1 (outward normals n_1) uniformly from the object's outer-surface cloud P (object
   frame; ``density`` points per m^2, 1000-20000 points, drawn once per object from a generator seeded by
   (``seed``, object name) and cached with its k-d tree);
2. p_2 = the cloud point where the ray p_1 - t n_1 first leaves the object (the exit nearest to the line, within
   ``line_radius``, default the cloud's spacing sqrt(area / |P|); :func:`~.geometry.opposite_points`), normal n_2;
3. keep the pair if it is antipodal -- both friction-cone angles theta <= alpha = arctan(mu) (the line p_1 p_2
   lies in both cones, :mod:`.geometry`) and the normals oppose within the same angle, angle(n_2, -n_1) <= alpha
   (mu: ``friction``, default the object's coefficient) -- if its width w = |p_2 - p_1| lies in the type's
   aperture range [``min_width_ratio`` w_0, min(``max_width_ratio`` w_0, hand opening)] (w_0 the type's nominal
   aperture; hand opening: what the pre-shaped thumb and index straddle, :func:`~.geometry.hand_opening`), and if
   both contacts are at least ``table_clearance`` above the table (default the distal phalanx radius: a fingertip
   on a lower contact would touch the table). The default range is loose (from 1.6-3.3 mm up to the project
   hand's 0.21-0.24 m): the width term of d ranks widths, the range only rejects what cannot be held;
4. label the contacts (deterministic, the scripted grasps' convention): the thumb -> index vector points along
   +x of the world for a top approach (pinch: palm down, fingers along +x, thumb on the -x side) and along +y for
   a side approach (power, medium wrap: palm facing +x, fingers along +y, thumb on the -y side), i.e. the hand
   comes from the same side as in the demonstrations; ties (a pair perpendicular to that axis) are broken by the
   other horizontal axis, then +z;
5. s = [p_thumb, n_thumb, p_index, n_index] in the world frame (object pose from the features);
   d = ``antipodal_weight`` max(theta) / alpha + ``width_weight`` |w - w_0| / w_0
     + ``direction_weight`` angle(thumb -> index, canonical axis) / (pi / 2) + ``height_weight`` height-band miss
   (:func:`~.geometry.score_terms`). Every term is dimensionless and about 0-1. With the default weights the best
   pairs of the six known objects for their own type score d ~ 0.02-0.1, a type whose nominal aperture is about
   half the object's width (pinch or medium wrap on the can) d ~ 0.9-1.1 and one about twice it (power on the bar)
   d ~ 0.6: the scale of the grasping task's placeholder d (|w - w_0| / w_0 alone), so the same gamma of the upper
   policy (which subtracts gamma d from the UCB score; Eq. 3.17 with the sign the project uses) works for both.

The n accepted pairs of lowest d are returned (ties: sampling order); fewer if fewer were accepted, NoCandidates if
none was (the learner then leaves the type out on that object). ``info`` of a candidate: ``sample`` (index of its
p_1 among the call's draws), ``width`` (m), ``cone_angles_deg`` [thumb, index], ``friction`` (mu) and the four
``terms``.

Deviation from Algorithm 2: no ICP and no contact database; s holds contact points (cloud samples, on the surface)
and their normals instead of the centres of grasp parts.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator
from scipy.spatial import cKDTree

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import ConfigError, InvalidData, NoCandidates
from prefgrasp_core.interfaces import CandidateGenerator, LocalContext

from .geometry import cone_angles, hand_opening, opposite_points, opposition_angle, score_terms, thumb_first

__all__ = ["AntipodalConfig", "AntipodalCandidates", "GraspTypeGeometry", "DEFAULT_GRASP_TYPES", "ObjectCloud"]

MIN_CLOUD, MAX_CLOUD = 1000, 20000
_X, _Y, _Z = np.eye(3)
#: thumb -> index axes per approach: the canonical one first, then the tie-breakers (see the module docstring)
LABEL_AXES = {"top": np.stack([_X, _Y, _Z]), "side": np.stack([_Y, _X, _Z])}


class GraspTypeGeometry(StrictModel):
    """What the generator needs to know of a grasp type."""

    approach: Literal["top", "side"] = Field(
        description="top: palm down, fingers along +x (pinch); side: palm "
        "facing +x, fingers along +y (power, medium wrap)"
    )
    nominal_aperture: float = Field(gt=0, description="m, contact width the type suits best (w_0)")
    height_band: tuple[float, float] = Field(
        description="fractions of the object's height where the type holds "
        "it (contacts' mean height); outside: the height term"
    )

    @field_validator("height_band")
    @classmethod
    def _ordered(cls, v):
        if not 0.0 <= v[0] <= v[1]:
            raise ValueError(f"height band must satisfy 0 <= lo <= hi, got {v}")
        return v


#: The grasping task's grasp types: nominal apertures as its placeholder's; side bands = the placeholder's
#: candidate height fractions; pinch band: the scripted pinch holds the known objects at max(H/2, H - 25 mm),
#: i.e. at 0.5-0.88 of their height.
DEFAULT_GRASP_TYPES = {
    "pinch": GraspTypeGeometry(approach="top", nominal_aperture=0.035, height_band=(0.5, 0.9)),
    "power": GraspTypeGeometry(approach="side", nominal_aperture=0.066, height_band=(0.35, 0.65)),
    "medium_wrap": GraspTypeGeometry(approach="side", nominal_aperture=0.032, height_band=(0.25, 0.55)),
}


class AntipodalConfig(StrictModel):
    n_samples: int = Field(100, ge=1, description="surface points p_1 tried per call (at least n are tried)")
    friction: float | None = Field(
        None, gt=0, description="friction coefficient mu of the cones (default: the object's)"
    )
    antipodal_weight: float = Field(0.5, ge=0, description="weight of max cone angle / half-angle in d")
    width_weight: float = Field(1.0, ge=0, description="weight of |w - w_0| / w_0 in d")
    direction_weight: float = Field(
        0.25, ge=0, description="weight of the axis' turn from the type's canonical thumb -> index direction in d"
    )
    height_weight: float = Field(0.5, ge=0, description="weight of the miss of the type's height band in d")
    min_width_ratio: float = Field(
        0.05,
        gt=0,
        description="narrowest accepted width, in units of w_0 (loose: d ranks widths, the range only rejects)",
    )
    max_width_ratio: float | None = Field(
        None, gt=0, description="widest accepted width in units of w_0 (default: only the hand's opening limits it)"
    )
    table_clearance: float | None = Field(
        None, ge=0, description="m, lowest contact height above the table (default: the distal phalanx radius)"
    )
    density: float = Field(1.0e5, gt=0, description="points per m^2 of the object's surface cloud")
    line_radius: float | None = Field(
        None,
        gt=0,
        description="m, how far from the ray p_1 - t n_1 an exit point may lie (default: the cloud's spacing)",
    )
    seed: int = Field(0, description="seed of the object clouds (the candidates' randomness is the rng passed in)")
    grasp_types: dict[str, GraspTypeGeometry] = Field(
        default_factory=lambda: dict(DEFAULT_GRASP_TYPES), description="per option name: approach, w_0, height band"
    )

    @model_validator(mode="after")
    def _width_range(self):
        if self.max_width_ratio is not None and self.max_width_ratio <= self.min_width_ratio:
            raise ValueError(
                f"max_width_ratio ({self.max_width_ratio}) must exceed min_width_ratio ({self.min_width_ratio})"
            )
        return self


@dataclass(frozen=True)
class ObjectCloud:
    """An object's outer-surface cloud (object frame): ``points``, outward ``normals`` (n, 3), their k-d tree,
    the cloud's spacing sqrt(area / n) (m) and the bounding-box diagonal (m)."""

    points: np.ndarray
    normals: np.ndarray
    tree: cKDTree
    spacing: float
    diagonal: float


def _world(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if np.size(features) > 7 and not np.allclose(np.asarray(features[7:11], float), [1.0, 0.0, 0.0, 0.0]):
        raise ConfigError(
            "the antipodal candidate generator places objects standing, turned about the vertical; an object lying on "
            'its side (task.poses.lying) needs the task\'s own candidates (candidates = "task")'
        )
    pos, yaw = features[:3], float(features[3])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), pos


class AntipodalCandidates(CandidateGenerator):
    """Antipodal thumb-index pairs on the object's surface cloud (see the module docstring)."""

    def __init__(self, config: AntipodalConfig | dict | None = None):
        if isinstance(config, dict):
            config = AntipodalConfig(**config)
        self.config = config or AntipodalConfig()
        self._clouds: dict[str, ObjectCloud] = {}
        self._hands: dict[int, tuple[object, dict[str, float]]] = {}  # id -> (hand, its openings and clearance)
        self._default_hand = None

    # -- cached per object / hand ------------------------------------------------------------------------------------
    def cloud(self, obj) -> ObjectCloud:
        """The object's surface cloud and k-d tree (deterministic, computed once per object name)."""
        if obj.name not in self._clouds:
            area = float(obj.mesh().area)
            n = int(np.clip(self.config.density * area, MIN_CLOUD, MAX_CLOUD))
            rng = np.random.default_rng([self.config.seed, zlib.crc32(obj.name.encode())])
            P, N = obj.sample_outer_surface(n, rng)
            N = N / np.linalg.norm(N, axis=1, keepdims=True)
            self._clouds[obj.name] = ObjectCloud(
                P, N, cKDTree(P), float(np.sqrt(area / len(P))), float(np.linalg.norm(obj.extents))
            )
        return self._clouds[obj.name]

    def _hand_limits(self, task) -> tuple[object, dict]:
        """The task's hand (default: the project's hand) and its cache of derived limits. The hand itself is kept
        with its cache, so its id cannot be reused by another object while the cache lives."""
        hand = getattr(task, "hand", None)
        if hand is None:
            if self._default_hand is None:
                from prefgrasp_scene.hand import default_hand

                self._default_hand = default_hand()
            hand = self._default_hand
        if id(hand) not in self._hands:
            self._hands[id(hand)] = (hand, {})
        return hand, self._hands[id(hand)][1]

    def width_range(self, task, grasp_type: str) -> tuple[float, float]:
        """(lo, hi) m: the aperture range of ``grasp_type`` (see the module docstring, step 3)."""
        from prefgrasp_scene.grasp import FINGER_TARGETS

        spec = self.config.grasp_types[grasp_type]
        hand, limits = self._hand_limits(task)
        if grasp_type not in limits:
            pre = FINGER_TARGETS.get(grasp_type)
            limits[grasp_type] = hand_opening(hand, pre[0]) if pre is not None else np.inf
        hi = limits[grasp_type]
        if self.config.max_width_ratio is not None:
            hi = min(hi, self.config.max_width_ratio * spec.nominal_aperture)
        return self.config.min_width_ratio * spec.nominal_aperture, float(hi)

    def table_clearance(self, task) -> float:
        """m: the lowest contact height above the table (``table_clearance`` or the hand's distal phalanx radius)."""
        if self.config.table_clearance is not None:
            return self.config.table_clearance
        hand, limits = self._hand_limits(task)
        if "clearance" not in limits:
            limits["clearance"] = float(min(hand.link(f"{f}_distal").shapes[0].size[0] for f in ("thumb", "index")))
        return limits["clearance"]

    # -- generation --------------------------------------------------------------------------------------------------
    def _grasp_type(self, task, option) -> str:
        names = tuple(task.option_names)
        if not isinstance(option, (int, np.integer)) or not 0 <= option < len(names):
            raise InvalidData(f"option {option!r} is not one of the task's {len(names)} grasp types {names}")
        gtype = names[option]
        if gtype not in self.config.grasp_types:
            raise InvalidData(
                f"option {option} ({gtype!r}) has no geometry in the antipodal generator's config "
                f"(have {sorted(self.config.grasp_types)}): add grasp_types.{gtype} = {{approach, "
                "nominal_aperture, height_band}}"
            )
        return gtype

    def _generate(self, task, context, option, n, rng):
        gtype = self._grasp_type(task, option)
        spec = self.config.grasp_types[gtype]
        if not hasattr(task, "object_for"):
            raise ConfigError(
                f"task {getattr(task, 'name', task)!r} presents no objects (no object_for): the "
                "antipodal generator needs a grasping task"
            )
        feats = np.asarray(context.features, float).reshape(-1)
        if feats.size < 4 or not np.all(np.isfinite(feats[:4])):
            raise InvalidData(
                f"context {context.key!r}: features must start with a finite object pose [x, y, z, "
                f"yaw], got {feats.tolist()}"
            )
        obj = task.object_for(context)
        cloud = self.cloud(obj)
        P, N = cloud.points, cloud.normals
        R, t = _world(feats)
        mu = float(self.config.friction or obj.friction)
        alpha = float(np.arctan(mu))
        lo, hi = self.width_range(task, gtype)
        radius = float(self.config.line_radius or cloud.spacing)
        table = getattr(getattr(task, "table", None), "top_z", None)
        table_z = float(feats[2] if table is None else table)
        clearance = self.table_clearance(task)

        tries = max(self.config.n_samples, n)
        first = rng.integers(len(P), size=tries)
        second = opposite_points(
            P, N, cloud.tree, P[first], -N[first], radius, t_max=min(hi, cloud.diagonal) + radius, t_min=0.5 * radius
        )
        found = np.flatnonzero(second >= 0)
        a, b = first[found], second[found]
        pa, na, pb, nb = P[a] @ R.T + t, N[a] @ R.T, P[b] @ R.T + t, N[b] @ R.T
        th_a, th_b = cone_angles(pa, na, pb, nb)
        width = np.linalg.norm(pb - pa, axis=1)
        in_cone = (np.maximum(th_a, th_b) <= alpha + 1e-12) & (opposition_angle(na, nb) <= alpha + 1e-12)
        fits = (width >= lo) & (width <= hi)
        above = np.minimum(pa[:, 2], pb[:, 2]) - table_z >= clearance
        keep = np.flatnonzero(in_cone & fits & above)
        if keep.size == 0:
            counts = (
                tries - len(found),
                int((~in_cone).sum()),
                int((in_cone & ~fits).sum()),
                int((in_cone & fits & ~above).sum()),
            )
            raise NoCandidates(
                f"no antipodal thumb-index pair on {obj.name!r} for grasp type {gtype!r}: of {tries} sampled points "
                f"{counts[0]} found no opposite surface, {counts[1]} were outside the friction cones (mu = {mu:g}), "
                f"{counts[2]} had a width outside [{lo * 1000:.1f}, {hi * 1000:.1f}] mm and {counts[3]} came "
                f"closer than {clearance * 1000:.1f} mm to the table. Raise n_samples or friction, lower "
                "min_width_ratio or raise max_width_ratio, lower table_clearance, or use another grasp type for it"
            )
        pairs = (pa[keep], na[keep], pb[keep], nb[keep], th_a[keep], th_b[keep])
        return self._best(spec, obj, feats, alpha, mu, pairs, found[keep], width[keep], n)

    def _best(self, spec: GraspTypeGeometry, obj, feats, alpha, mu, pairs, sample, width, n) -> list[LocalContext]:
        """Label the accepted pairs (world frame) thumb/index, score them and keep the n of lowest d."""
        pa, na, pb, nb, th_a, th_b = pairs
        thumb_is_a = thumb_first(pa, pb, LABEL_AXES[spec.approach])
        swap = ~thumb_is_a[:, None]
        pt, nt = np.where(swap, pb, pa), np.where(swap, nb, na)
        px, nx = np.where(swap, pa, pb), np.where(swap, na, nb)
        th_t, th_x = np.where(thumb_is_a, th_a, th_b), np.where(thumb_is_a, th_b, th_a)
        terms = score_terms(
            pt,
            nt,
            px,
            nx,
            alpha=alpha,
            nominal_width=spec.nominal_aperture,
            axis=LABEL_AXES[spec.approach][0],
            height_band=spec.height_band,
            base_z=float(feats[2]),
            height=obj.height,
        )
        c = self.config
        d = (
            c.antipodal_weight * terms["antipodal"]
            + c.width_weight * terms["width"]
            + c.direction_weight * terms["direction"]
            + c.height_weight * terms["height"]
        )
        out = []
        for j in np.lexsort((sample, d))[:n]:
            info = {
                "sample": int(sample[j]),
                "width": float(width[j]),
                "cone_angles_deg": [float(np.degrees(th_t[j])), float(np.degrees(th_x[j]))],
                "friction": mu,
                "terms": {k: float(v[j]) for k, v in terms.items()},
            }
            out.append(
                LocalContext(s=np.concatenate([pt[j], nt[j], px[j], nx[j]]), matching_error=float(d[j]), info=info)
            )
        return out
