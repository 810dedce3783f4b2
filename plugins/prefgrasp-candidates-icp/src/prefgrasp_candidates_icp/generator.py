"""Candidate generator ``icp``: Algorithm 2 of the thesis (§3.3.1), estimation of grasp location candidates.

For option k (grasp type) and the presented object, partial clouds p_i of the object's cloud P are matched by ICP
against the type's contact templates C_1..C_M; the best template's mapped finger contacts give the local context
s_i = [x_thumb, n_thumb, x_index, n_index] and its matching error d (:mod:`.matching`). s is returned in the world
frame (the global context's features [x, y, z, yaw, ...] place the object); the n candidates of lowest d among
max(n, ``n_patches``) patches are returned (ties: drawing order). ``info`` holds the match in the world frame
(``mapped_contacts``, ``mapped_normals``, ``patch_centre``), the template-to-object ``pose`` (object frame), the
pool entry ``patch`` and the ``template`` index.

Templates (:mod:`.library`): the base databases -- loaded from ``databases`` (a directory
:func:`~prefgrasp_scene.contact_db.save_databases` wrote), given to the constructor, or, on first use, seeded
from the task's demonstrations (:func:`~prefgrasp_scene.contact_db.seed_from_demonstrations`, which executes
them on the task's simulator), once per task -- plus, with ``learn_from_rollouts``, the contacts of successful
rollouts the learner reports through :meth:`ICPCandidates.observe` (thesis Fig. 3.1: C^k is updated from successful
grasps), refreshed every ``template_update_every`` successes of the type and capped at ``max_templates``.
Demonstrations enter through the base databases only: an observed rollout that is one of the task's demonstrations
(phase "init", same option, object and omega) is not added again -- loaded or given databases are assumed to hold
them already too. Evaluation rollouts (phase "eval") are never learned from.

Caching (:mod:`.pool`): per (grasp type, object, template version) a pool of ``pool_size`` patches, matched lazily
and each at most once; a call draws from it with the rng passed in. Equal in distribution to uncached Algorithm 2
for one call (see :mod:`.pool`); a template refresh of a type drops that type's pools.

Registration (``engine``, :mod:`.engines`): "kiss-icp" or "trimesh", or a table with the engine's own settings, e.g.
``engine = {type = "kiss-icp", levels = 2}``. Search over templates and starting poses (``search``, :mod:`.search`):
"coarse" (default: one batched coarse alignment of all templates and starts, then the engine refines the best few
templates) or "exhaustive" (the engine from every start for every template, the earlier default). The matcher and
its prepared template structures are built once per (grasp type, template version) and reused for every object.

Matching error (``LocalContext.matching_error``): the registration's d (metres, d ∈ [0, 2r], :mod:`.registration`)
divided by its largest value,

    d̄ = d / (2 r)  ∈ [0, 1]      (0: every template point on the cloud; 1: no template point within r of it)

the 0-1 scale of the task's and the antipodal generator's d, so that one γ of the upper-level policy (Eq. 3.17)
serves every generator. ``info["matching_error_m"]`` keeps d in metres.

Point clouds (``cloud``, :mod:`.clouds`): "surface" -- P is the contact database's cloud of the object (uniform on its
outer surface, the cloud the templates were cut from); ``{type = "depth", camera = {type = "mujoco", ...}}`` -- P is
the partial cloud a simulated depth camera of the component registry sees of the object standing on the table (the
MuJoCo plugin's camera by default), rendered once per object and pose and kept for the last ``cache`` poses (least
recently used dropped first, with their candidate pools: random object poses would otherwise grow the cache without
bound); patch centres are then uniform over the
seen points, and the grasp part and s come from the seen points too (a finger on an unseen side keeps its mapped
template contact, see :mod:`.matching`). The templates stay cut from the surface clouds, so their matching error
includes the template's unseen share.
"""

from __future__ import annotations

import weakref
import zlib
from collections import OrderedDict
from collections.abc import Mapping

import numpy as np
from pydantic import Field, model_validator

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import ConfigError, InvalidData, NoCandidates
from prefgrasp_core.interfaces import CandidateGenerator
from prefgrasp_scene import contact_db
from prefgrasp_scene.contact_db import ContactDatabase

from .clouds import Cloud, DepthCloud, SurfaceCloud, depth_cloud_source, surface_cloud
from .engines import Engine, KissICPEngine
from .library import TemplateLibrary
from .matching import ObjectCloud, match_patch, patch_geometry
from .pool import CandidatePool, to_world
from .registration import normalised_error
from .search import CoarseSearch, Search
from .templates import FINGERS_OF_S, Template, templates_from_database

__all__ = ["ICPConfig", "ICPCandidates", "Template", "templates_from_database", "FINGERS_OF_S"]


#: keys that moved into a nested table, and where to
_MOVED = {
    "voxel_size": 'engine = {type = "kiss-icp", voxel_size = ...}',
    "levels": 'engine = {type = "kiss-icp", levels = ...}',
    "max_correspondence_distance": 'engine = {type = "kiss-icp", max_correspondence_distance = ...}',
    "depth_camera": 'cloud = {type = "depth", camera = {type = "mujoco", ...its settings}}',
}


class ICPConfig(StrictModel):
    n_patches: int | None = Field(
        None,
        ge=1,
        description="partial clouds drawn per call (default: n; more: the n of lowest matching error are kept)",
    )
    patch_radius: float | None = Field(
        None, gt=0, description="m, radius of a partial cloud (default: from the templates)"
    )
    patch_inset: float | None = Field(
        None, ge=0, description="m, depth of the patch centre below the surface (default: from the templates)"
    )
    engine: Engine = Field(
        default_factory=KissICPEngine,
        description='registration engine: "kiss-icp" '
        "(coarse-to-fine voxel maps, robust kernel; settings voxel_size, levels, "
        'max_correspondence_distance) or "trimesh" (trimesh.registration.icp, plain '
        "point-to-point), or {type = ..., ...its settings}",
    )
    inlier_radius: float | None = Field(
        None, gt=0, description="m, r of the matching error (default 2 kiss-icp voxels; 4 mm with trimesh)"
    )
    search: Search = Field(
        default_factory=CoarseSearch,
        description='how templates and starting poses are searched: "coarse" (a batched coarse alignment of all '
        "templates and starts, then the engine refines the best ones; settings points, iterations, refine) or "
        '"exhaustive" (the engine from every start for every template: seconds per patch), or {type = ..., ...}',
    )
    n_yaw_starts: int = Field(4, ge=1, description="starting poses rotated about the vertical")
    principal_starts: bool = Field(True, description="also start from the 4 principal-axis alignments")
    max_iterations: int = Field(100, ge=1)
    max_templates: int | None = Field(
        24,
        ge=1,
        description="templates matched at most per grasp type: the base "
        "database's first, then the most recent learned ones "
        "(None: all)",
    )
    learn_from_rollouts: bool = Field(
        True, description="add the contacts of observed successful rollouts to their grasp type's templates"
    )
    template_update_every: int = Field(
        12,
        ge=1,
        description="successful rollouts of a type buffered before its templates (and candidate pools) are refreshed",
    )
    pool_size: int = Field(
        30,
        ge=1,
        description="patches cached per (grasp type, object, template version); should exceed max(n, n_patches)",
    )
    cloud: Cloud = Field(
        default_factory=SurfaceCloud,
        description="object cloud the patches come from: "
        '"surface" (the whole outer surface) or {type = "depth", camera = {type = name, ...}} '
        "(a depth camera's view)",
    )
    databases: str | None = Field(
        None,
        description="directory of saved contact databases; default: seed from the task's demonstrations on first use",
    )
    seed: int = Field(
        0,
        ge=0,
        description="seed of the object point clouds of seeded databases and of the "
        "candidate pools (each call's draw uses the rng passed in)",
    )

    @model_validator(mode="before")
    @classmethod
    def _moved_keys(cls, data):
        moved = [key for key in _MOVED if isinstance(data, dict) and key in data]
        if moved:
            raise ValueError("; ".join(f"{key} now belongs to a nested table: write {_MOVED[key]}" for key in moved))
        return data


class _TaskState:
    """What the generator keeps per task: base databases, template libraries, pools, clouds, demonstrations."""

    def __init__(self, dbs: Mapping[str, ContactDatabase]):
        self.dbs = dbs
        self.libraries: dict[str, TemplateLibrary] = {}
        self.pools: dict[tuple, tuple[int, CandidatePool]] = {}
        self.clouds: OrderedDict[tuple, ObjectCloud] = OrderedDict()
        self.matchers: dict[str, tuple[int, object]] = {}
        self.demos: dict[int, list[tuple[str, np.ndarray]]] = {}


def _world(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if np.size(features) > 7 and not np.allclose(np.asarray(features[7:11], float), [1.0, 0.0, 0.0, 0.0]):
        raise ConfigError(
            "the icp candidate generator places objects standing, turned about the vertical; an object lying on "
            'its side (task.poses.lying) needs the task\'s own candidates (candidates = "task")'
        )
    pos, yaw = np.asarray(features[:3], float), float(features[3])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), pos


class ICPCandidates(CandidateGenerator):
    """Algorithm 2 (see the module docstring). ``databases`` {grasp type: ContactDatabase} may be given directly;
    they are never modified (learned contacts are kept apart, see :meth:`learned_databases`)."""

    def __init__(self, config: ICPConfig | dict | None = None, databases: Mapping[str, ContactDatabase] | None = None):
        if isinstance(config, dict):
            config = ICPConfig(**config)
        self.config = config or ICPConfig()
        c = self.config
        self.registrar = c.engine.registrar(
            inlier_radius=c.inlier_radius,
            n_yaw=c.n_yaw_starts,
            principal=c.principal_starts,
            max_iterations=c.max_iterations,
        )
        self._depth = depth_cloud_source(c.cloud.camera) if isinstance(c.cloud, DepthCloud) else None
        self._given = dict(databases) if databases is not None else None
        self._states: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    # -- databases and templates ---------------------------------------------------------------------------------
    def databases(self, task) -> Mapping[str, ContactDatabase]:
        """The base databases {grasp type: ContactDatabase} (given, loaded, or seeded once per task)."""
        return self._state(task).dbs

    def _state(self, task) -> _TaskState:
        if task not in self._states:
            if self._given is not None:
                dbs = self._given
            elif self.config.databases is not None:
                dbs = self._given = contact_db.load_databases(self.config.databases)
            else:
                dbs = contact_db.seed_from_demonstrations(task, seed=self.config.seed)
            self._states[task] = _TaskState(dbs)
        return self._states[task]

    def _library(self, task, gtype: str) -> TemplateLibrary:
        state = self._state(task)
        if gtype not in state.libraries:
            c = self.config
            state.libraries[gtype] = TemplateLibrary(
                gtype,
                state.dbs.get(gtype),
                max_templates=c.max_templates,
                update_every=c.template_update_every,
                seed=c.seed,
            )
        return state.libraries[gtype]

    def templates(self, task, grasp_type: str) -> list[Template]:
        """The templates of ``grasp_type`` in use now (base, then learned)."""
        return self._library(task, grasp_type).templates

    def learned_databases(self, task) -> dict[str, ContactDatabase]:
        """{grasp type: database of the learned entries whose templates are in use} (for saving or inspection)."""
        return {g: lib.learned for g, lib in self._state(task).libraries.items()}

    # -- learning ------------------------------------------------------------------------------------------------
    def observe(self, task, rollout) -> None:
        """Buffer the contacts of a successful, valid, non-demonstration, non-evaluation rollout for its grasp
        type's templates (see the module docstring); anything else is ignored."""
        if not (self.config.learn_from_rollouts and rollout.valid and rollout.success):
            return
        if rollout.phase == "eval" or self._is_demonstration(task, rollout):
            return
        names = tuple(task.option_names)
        if not 0 <= rollout.option < len(names):
            raise InvalidData(
                f"rollout {rollout.index} has option {rollout.option}, not one of the task's grasp types {names}"
            )
        gtype = names[rollout.option]
        if self._library(task, gtype).add_rollout(rollout, task.object_for(rollout.context)):
            state = self._state(task)
            for key in [k for k in state.pools if k[0] == gtype]:
                del state.pools[key]

    def _is_demonstration(self, task, rollout) -> bool:
        if rollout.phase != "init":
            return False
        state = self._state(task)
        if rollout.option not in state.demos:
            try:
                demos = task.demonstrations(rollout.option)
            except InvalidData:  # a task without demonstrations
                demos = []
            state.demos[rollout.option] = [(ctx.key, np.asarray(w, float)) for ctx, _, w in demos]
        omega = np.asarray(rollout.omega, float)
        return any(
            key == rollout.context.key and w.shape == omega.shape and np.array_equal(w, omega)
            for key, w in state.demos[rollout.option]
        )

    # -- Algorithm 2 ---------------------------------------------------------------------------------------------
    def _generate(self, task, context, option, n, rng):
        names = tuple(task.option_names)
        if not 0 <= option < len(names):
            raise InvalidData(f"option {option} is not one of the task's {len(names)} grasp types {names}")
        gtype = names[option]
        state = self._state(task)
        lib = self._library(task, gtype)
        if lib.base is None and not lib.templates:
            raise InvalidData(
                f"no contact database for grasp type {gtype!r} (have {sorted(state.dbs)}) and no template learned yet"
            )
        if not lib.templates:
            raise InvalidData(
                f"the contact database of grasp type {gtype!r} holds no template with thumb (or palm) "
                "and index contacts: no successful demonstration of that type to match against"
                + (f" ({lib.pending} learned successes wait for the next refresh)" if lib.pending else "")
            )
        obj = task.object_for(context)
        pool = self._pool(state, option, gtype, lib, obj, context)
        drawn = pool.draw(max(n, self.config.n_patches or n), rng)
        if not drawn:
            radius, _ = self._patch_geometry(lib)
            raise NoCandidates(
                f"no partial cloud of {obj.name!r} was large enough to match (patch radius "
                f"{radius:.3f} m, {len(pool)} patches tried): increase patch_radius or the cloud's "
                "point density"
            )
        best = sorted(range(len(drawn)), key=lambda r: (drawn[r][1].error, r))[:n]
        R_w, t_w = _world(context.features)
        r = self.registrar.inlier_radius
        return [to_world(drawn[i][1], drawn[i][0], R_w, t_w, normalised_error(drawn[i][1].error, r)) for i in best]

    def _patch_geometry(self, lib: TemplateLibrary) -> tuple[float, float]:
        return patch_geometry(
            lib.templates, self.registrar.inlier_radius, self.config.patch_radius, self.config.patch_inset
        )

    def _cloud_key(self, lib: TemplateLibrary, obj, context) -> tuple:
        if self._depth is not None:
            return ("depth", obj.name, tuple(float(v) for v in context.features[:4]))
        db = lib.base if lib.base is not None else lib.learned
        return ("surface", obj.name, db.density, db.seed)

    def _cloud(self, state: _TaskState, key: tuple, lib: TemplateLibrary, obj) -> ObjectCloud:
        if key not in state.clouds:
            if self._depth is not None:
                pose = key[2]
                state.clouds[key] = self._depth(obj, pose[:3], pose[3])
                self._evict_depth_clouds(state)
            else:
                state.clouds[key] = surface_cloud(lib.base if lib.base is not None else lib.learned, obj)
        state.clouds.move_to_end(key)
        return state.clouds[key]

    def _evict_depth_clouds(self, state: _TaskState) -> None:
        """Drop the least recently used depth clouds beyond ``cloud.cache``, and the pools matched on them."""
        cloud = self.config.cloud
        assert isinstance(cloud, DepthCloud)
        while len(state.clouds) > cloud.cache:
            old, _ = state.clouds.popitem(last=False)
            for key in [k for k in state.pools if k[1:] == old]:
                del state.pools[key]

    def _matcher(self, state: _TaskState, gtype: str, lib: TemplateLibrary):
        """The search's matcher of the type's current templates (built once per template version)."""
        cached = state.matchers.get(gtype)
        if cached is None or cached[0] != lib.version:
            cached = (lib.version, self.config.search.matcher(self.registrar, list(lib.templates)))
            state.matchers[gtype] = cached
        return cached[1]

    def _pool(self, state: _TaskState, option: int, gtype: str, lib: TemplateLibrary, obj, context) -> CandidatePool:
        cloud_key = self._cloud_key(lib, obj, context)
        key = (gtype,) + cloud_key
        cached = state.pools.get(key)
        if cached is not None and cached[0] == lib.version:
            if cloud_key in state.clouds:
                state.clouds.move_to_end(cloud_key)
            return cached[1]
        cloud = self._cloud(state, cloud_key, lib, obj)
        templates = list(lib.templates)
        matcher = self._matcher(state, gtype, lib)
        radius, inset = self._patch_geometry(lib)
        stream = np.random.default_rng([self.config.seed, zlib.crc32(obj.name.encode()), option, lib.version])
        centres = stream.integers(len(cloud.points), size=self.config.pool_size)
        pool = CandidatePool(
            centres, lambda c: match_patch(cloud, c, templates, self.registrar, radius, inset, matcher)
        )
        state.pools[key] = (lib.version, pool)
        return pool
