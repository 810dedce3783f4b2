"""The grasping task (thesis §3.3, §4.2): an object is presented, a grasp type and omega are chosen, the hand grasps
and lifts it on a grasp simulator backend, and the outcome o = [horizontal, vertical displacement, orientation
change] is what preferences are about.

* global context: the object presented (from the library; ``objects`` in the config), standing at ``object_pos``
  with ``object_yaw`` or, with ``poses``, at a pose drawn around it (learning contexts from the stream the learner
  gives, evaluation contexts from the evaluation's own stream, so test poses are not the learning ones);
  ``features`` = [x, y, z, yaw, extent_x, extent_y, extent_z] (7,); with ``poses.lying`` > 0 the object may lie on
  its side and the features end with its rest orientation (11,) (:mod:`prefgrasp_scene.rest_poses`). Everything
  downstream (placement in the simulator, candidates, feasibility, contacts, true reward) uses the context's pose;
  demonstrations stay at the nominal pose, standing.
* options: the three grasp types (pinch, power, medium wrap).
* local context s (12,): thumb and index contact positions and normals (:mod:`prefgrasp_scene.grasp`).
* omega (10,): pre-grasp position, grasp position, grasp orientation (normalised before use).
* candidates: a geometric placeholder (contacts on the object's surface along the canonical approach of the type,
  at a random height and a small random yaw), side grasps only where the contacts are a graspable pair for the type
  (:mod:`.candidate_fit`), redrawn a bounded number of times; ``matching_error`` is the relative mismatch of the
  contact width with the type's nominal aperture. A type with no candidate that fits an object is left out for it
  (NoCandidates, logged by the learner). ICP candidates (Algorithm 2) are a separate generator.
* demonstrations: 12 per type, six hand-fixed variants of omega on each of two objects of that type: the known ones
  (§4.2.2) or, for familiar objects, two drawn at random from the configured objects of the type (§4.2.3), among
  those on which all six variants can be shown (none starts inside the object); the initial policy of a type is the
  Gaussian of its demonstrations' omegas (mean, covariance + a diagonal floor).
* feasibility (§3.3.2): a cheap geometric check of the approach path (palm above the table, hand not inside the
  object or the table along pre-grasp -> grasp -> lift). A rollout whose hand would *start* inside the object or
  the table is not simulated (the protocol forbids it, see :mod:`prefgrasp_scene.grasp`): it comes back
  invalid (no outcome, kept out of the models) with ``success=False``, so evaluations count it as a failed grasp.
* contacts: ``info["contacts"]`` of a rollout holds the hand-object contacts at the end of closing in the object's
  frame, thumb and index identified (:mod:`prefgrasp_scene.contacts`); successful rollouts seed the
  per-type contact databases (:mod:`prefgrasp_scene.contact_db`).
* frames: with ``record_frames`` set (the web oracle's renderer sets it, :mod:`.webui`) every rollout keeps its
  recorded body poses at about 25 Hz (:func:`prefgrasp_scene.replay.compact_frames`, ~30 kB) for a 3-D replay; off
  by default, so runs nobody watches keep no frames. Recording does not change the outcome.
* true reward: Eq. 4.6 (:func:`prefgrasp_scene.outcome.true_reward`); success = lifted and held;
  correct options: the object's intended grasp type (the thesis's "policy initialised with the presented object").
"""

from __future__ import annotations

from collections import Counter, OrderedDict
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from prefgrasp_core.component_spec import validate_config
from prefgrasp_core.config import ComponentOf, ComponentSpec, StrictModel, component_field
from prefgrasp_core.errors import ConfigError, InvalidData, NoCandidates
from prefgrasp_core.interfaces import GlobalContext, LocalContext, Rollout, Task
from prefgrasp_scene.contacts import contacts_from_trajectory
from prefgrasp_scene.grasp import (
    FINGER_TARGETS,
    GRASP_TYPES,
    START_PENETRATION_TOLERANCE,
    GraspSetup,
    Timings,
    parse_omega,
)
from prefgrasp_scene.hand import default_hand
from prefgrasp_scene.object_specs import MANIFEST, ObjectEntry, ObjectSet, check_object_names, configured_library
from prefgrasp_scene.objects import ObjectSpec, Table
from prefgrasp_scene.outcome import C1, C2, OUTCOME_NAMES, GraspSummary, contact_term, lift_flag, outcome_features
from prefgrasp_scene.replay import compact_frames
from prefgrasp_scene.rest_poses import STANDING, RestPose, lying_pose, placement, rest_pose
from prefgrasp_scene.shapes import quat_angle, quat_to_matrix

from .candidate_fit import side_pair_misfit
from .geometry import PlacedObject, hand_sample_points
from .grasp_frame import align_quaternions, from_world, to_world
from .policy_view import grasp_view
from .scripted import CANDIDATE_HEIGHTS, DEMO_VARIANTS, SideGrasp, TopGrasp, approach_kind, scripted_grasp
from .words import context_words, grasp_summary

__all__ = ["GraspingConfig", "GraspingTask", "KNOWN_OBJECTS"]

KNOWN_OBJECTS = ["small_box", "small_cylinder", "bottle", "can", "rod", "bar"]
NOMINAL_APERTURE = {"pinch": 0.035, "power": 0.066, "medium_wrap": 0.032}  # m, contact width a type suits best
MAX_POSE_XY = 0.15  # m, |x|, |y| of a drawn pose: well inside the table (half extents 0.4 m), near the hand's reach
FLAT_RATIO = 1.1  # a standing object whose x extent exceeds its y extent by this is pinched across y
MAX_DRAWS_PER_CANDIDATE = 8  # draws per wanted candidate before the task settles for fewer (or none)
PLACED_CACHE = 64  # placed objects kept at drawn poses (a context's candidates, checks and rollout reuse one)


class PoseRanges(StrictModel):
    """Uniform ranges of the object's pose around the nominal ``object_pos`` / ``object_yaw`` (offsets)."""

    x: tuple[float, float] = Field((0.0, 0.0), description="m, [lo, hi] offset along x added to object_pos")
    y: tuple[float, float] = Field((0.0, 0.0), description="m, [lo, hi] offset along y added to object_pos")
    yaw: tuple[float, float] = Field((0.0, 0.0), description="rad, [lo, hi] offset added to object_yaw, in [-pi, pi]")
    lying: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="probability that a drawn pose lays the object on its side where it has a stable lying pose "
        "(prefgrasp_scene.rest_poses: a rod, bar, can or box; not a ball); 0: every object stands",
    )

    @field_validator("x", "y", "yaw")
    @classmethod
    def _ordered(cls, v, info):
        if not v[0] <= v[1]:
            raise ValueError(f"{info.field_name} = {list(v)}: give [lo, hi] with lo <= hi")
        if info.field_name == "yaw" and max(abs(v[0]), abs(v[1])) > np.pi + 1e-4:
            raise ValueError(f"yaw = {list(v)} rad: keep it within [-pi, pi] (a full turn)")
        return v

    def draw(self, rng) -> tuple[float, float, float]:
        """(dx, dy, dyaw) uniform in the ranges: three draws from ``rng``."""
        lo, hi = np.array([self.x[0], self.y[0], self.yaw[0]]), np.array([self.x[1], self.y[1], self.yaw[1]])
        dx, dy, dyaw = rng.uniform(lo, hi)
        return float(dx), float(dy), float(dyaw)


class GraspingConfig(StrictModel):
    objects: list[ObjectEntry] | None = Field(
        None,
        description='objects presented (global contexts): library names or tables {name, mesh = "path" | urdf = '
        '"path", grasp_type, mass, ...} (prefgrasp_scene.object_specs); default: the six known objects, or none '
        "if object_sets are given",
    )
    object_sets: list[ObjectSet] = Field(
        default_factory=list, description=f"directories of object files with a manifest {MANIFEST}, presented too"
    )
    evaluation_objects: list[ObjectEntry] = Field(
        default_factory=list,
        description="objects used only in the evaluations (never presented while learning), same forms as objects",
    )
    evaluate_presented: bool = Field(
        True,
        description="evaluations present the objects presented while learning as well as the evaluation_objects; "
        "false: only the evaluation_objects, never presented while learning (held-out tests, "
        "examples/grasp_unseen.toml)",
    )
    include_extras: bool = Field(True, description="also offer pybullet_data meshes if that package is installed")
    simulator: Annotated[ComponentSpec, ComponentOf("simulators")] = component_field(
        "mujoco", description="grasp simulator backend: name or {type = name, ...its params}"
    )
    object_pos: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="m, nominal base centre of the object")
    object_yaw: float = Field(0.0, description="rad, nominal yaw of the object about +z")
    poses: PoseRanges | None = Field(
        None,
        description="random object poses: {x = [lo, hi], y = [lo, hi], yaw = [lo, hi]} (m, rad; uniform offsets "
        "from object_pos / object_yaw) drawn for every learning and evaluation context; none: the nominal pose. "
        f"|x|, |y| of a drawn pose at most {MAX_POSE_XY} m",
    )
    fit_candidates: bool = Field(
        False,
        description="keep side candidates only where the contacts are a graspable pair for the type (normals "
        "horizontal and opposed, width within the hand's measured aperture range; redrawn, a type with none left "
        "out for the object) and pinch across a flat object's short side; false: the placeholder's plain draws",
    )
    candidate_yaw_std: float = Field(0.1, ge=0, description="std (rad) of the placeholder candidates' approach yaw")
    position_std_floor: float = Field(0.005, gt=0, description="m, added to the demos' position std")
    quat_std_floor: float = Field(0.03, gt=0, description="added to the demos' quaternion std")
    penetration_tolerance: float = Field(0.004, ge=0, description="m, hand-object/table overlap still feasible")
    demo_objects: Literal["known", "random"] | list[str] = Field(
        "known",
        description='objects the demonstrations are given on, two per grasp type: "known" (the library\'s '
        'known objects, §4.2.2), "random" (drawn from the configured objects of each type with '
        '`demo_seed`, §4.2.3: "assign objects used for initialization randomly") or a list of '
        "names",
    )
    demo_seed: int = Field(0, description='seed of demo_objects = "random"')
    demo_offset: dict[Literal["pinch", "power", "medium_wrap"], tuple[float, float, float]] = Field(
        default_factory=dict,
        description="m, per grasp type a fixed [dx, dy, dz] (world frame) added to its demonstrations' pre-grasp and "
        "grasp positions (omega), not to their local contexts s: sloppy demonstrations that leave room to learn "
        "(examples/grasp_sloppy.toml); at most 0.1 m per axis",
    )

    omega_frame: Literal["world", "grasp"] = Field(
        "world",
        description='frame of the motion parameters omega that the lower-level policies learn: "world" (the thesis) '
        'or "grasp" (relative to the candidate contacts s: origin between them, x from thumb to index, z up; see '
        "prefgrasp_grasping.grasp_frame), so that a grasp learnt at one object pose holds at every other",
    )

    policy_view: Literal["contacts", "grasp"] = Field(
        "contacts",
        description='what the lower-level policies\' context features are computed on: "contacts", s itself (the '
        'thesis), or "grasp", with omega_frame = "grasp", its shape in the grasp frame: contact width, heights above '
        "the table and normals (prefgrasp_grasping.policy_view), which do not change with the object's position and "
        "turn",
    )

    @field_validator("demo_offset")
    @classmethod
    def _small_offsets(cls, v):
        for gtype, off in v.items():
            if max(abs(x) for x in off) > 0.1:
                raise ValueError(f"{gtype}: {list(off)} m; offsets are in metres, at most 0.1 per axis")
        return v

    @model_validator(mode="after")
    def _object_names(self):
        check_object_names(self.objects or [], self.object_sets, self.evaluation_objects)
        return self

    @model_validator(mode="after")
    def _something_to_evaluate(self):
        if not self.evaluate_presented and not self.evaluation_objects:
            raise ValueError(
                "evaluate_presented = false evaluates only the evaluation_objects, and none are given: name the "
                "held-out objects in evaluation_objects or leave evaluate_presented at true"
            )
        return self

    @model_validator(mode="after")
    def _view_needs_the_grasp_frame(self):
        if self.policy_view == "grasp" and self.omega_frame != "grasp":
            raise ValueError(
                'policy_view = "grasp" describes the grasp in the frame the motion parameters are relative to; set '
                'omega_frame = "grasp" too (in the world frame omega depends on where the grasp is)'
            )
        return self

    @model_validator(mode="after")
    def _poses_on_the_table(self):
        if self.poses is not None:
            for axis, (lo, hi) in (("x", self.poses.x), ("y", self.poses.y)):
                base = self.object_pos["xy".index(axis)]
                if max(abs(base + lo), abs(base + hi)) > MAX_POSE_XY:
                    raise ValueError(
                        f"poses.{axis} = {[lo, hi]} m around object_pos {axis} = {base}: a drawn object would stand "
                        f"more than {MAX_POSE_XY} m from the table centre; use a smaller range"
                    )
        return self


class GraspingTask(Task):
    name = "grasping"
    option_names = GRASP_TYPES
    context_dim = 12
    param_dim = 10
    outcome_dim = 3
    outcome_names = OUTCOME_NAMES
    outcome_units = ("m", "m", "rad")
    record_frames = False  # keep compact recorded frames with every rollout (a viewer sets it; see the docstring)

    def __init__(self, config: GraspingConfig | dict | None = None, registry=None, simulator=None):
        if isinstance(config, dict):  # the simulator is looked up in ``registry`` (default: the installed plugins')
            config = validate_config(GraspingConfig, config, registry=registry, path="task")
        self.config = config or GraspingConfig()
        c = self.config
        chosen = configured_library(
            KNOWN_OBJECTS if c.objects is None and not c.object_sets else c.objects or [],
            c.object_sets,
            c.evaluation_objects,
            include_extras=c.include_extras,
        )
        self.library = chosen.library
        self.objects = [self.library.get(n) for n in chosen.presented]  # unknown names: ConfigError
        self.evaluation_objects = [self.library.get(n) for n in chosen.evaluation_only]
        for name in KNOWN_OBJECTS:
            self.library.get(name)
        self.hand = default_hand()
        self.table = Table()
        self.timings = Timings()
        self.simulator = simulator if simulator is not None else self.config.simulator.build()
        self._placed: OrderedDict[tuple, PlacedObject] = OrderedDict()
        self._demos: dict[int, list] = {}
        self._hand_points: dict[int, tuple] = {}

    # -- contexts ------------------------------------------------------------------------------------------------
    def context_for(self, obj: ObjectSpec, rng=None, rest: RestPose | None = None) -> GlobalContext:
        """``obj`` at the nominal pose or, with ``poses`` configured and an ``rng`` given, at a pose drawn from it
        (then ``info["pose"]`` = [x, y, z, yaw] as well). With ``poses.lying`` > 0 a fourth draw decides whether the
        object lies (where it has a stable lying pose; ``info["lying"]``), and the features end with the rest
        orientation (4,) (:mod:`prefgrasp_scene.rest_poses`; the identity where it stands); ``rest`` (without
        ``rng``) places it at the nominal pose in that rest pose."""
        c = self.config
        pos, yaw, info = (
            np.asarray(c.object_pos, float),
            c.object_yaw,
            {"object": obj.name, "grasp_type": obj.grasp_type},
        )
        if rest is not None and not rest.standing:
            info["lying"] = True
        rest = STANDING if rest is None else rest
        if c.poses is not None and rng is not None:
            dx, dy, dyaw = c.poses.draw(rng)
            pos, yaw = pos + [dx, dy, 0.0], float(c.object_yaw + dyaw)
            info["pose"] = [*(float(v) for v in pos), yaw]
            if c.poses.lying > 0:
                lying = lying_pose(obj) if float(rng.uniform()) < c.poses.lying else None
                rest = lying if lying is not None else STANDING
                info["lying"] = not rest.standing
        feats = np.concatenate([pos, [yaw], obj.extents])
        if c.poses is not None and c.poses.lying > 0:
            feats = np.concatenate([feats, rest.quat])
        return GlobalContext(key=obj.name, features=feats, info=info)

    def sample_global_context(self, rng):
        """A configured object drawn from ``rng``, then (with ``poses``) its pose from the same stream."""
        return self.context_for(self.objects[int(rng.integers(len(self.objects)))], rng)

    def global_contexts(self):
        """One per object presented, while learning or only in evaluations (``objects``, then
        ``evaluation_objects``), at the nominal pose: each is checked for candidates before learning, and evaluations
        report success and correct type per object."""
        return [self.context_for(o) for o in self.objects + self.evaluation_objects]

    def learning_contexts(self):
        """The objects presented while learning (``objects``) at the nominal pose, never the evaluation-only ones;
        with ``poses.lying`` > 0 each also lying there, where it has a stable lying pose."""
        standing = [self.context_for(o) for o in self.objects]
        if self.config.poses is None or self.config.poses.lying <= 0:
            return standing
        return standing + [self.context_for(o, rest=r) for o in self.objects if (r := lying_pose(o)) is not None]

    def tested_objects(self) -> list[ObjectSpec]:
        """The objects the evaluations present: the presented and the evaluation-only ones, or with
        ``evaluate_presented = false`` the evaluation-only ones alone."""
        return (self.objects if self.config.evaluate_presented else []) + self.evaluation_objects

    def evaluation_contexts(self, n, rng):
        """Every tested object (:meth:`tested_objects`) in turn (shuffled once by ``rng``), repeated to ``n``
        contexts; with ``poses`` each at a pose drawn from ``rng`` (the evaluation's own stream, not the learning
        one)."""
        tested = self.tested_objects()
        order = rng.permutation(len(tested))
        return [self.context_for(tested[order[i % len(order)]], rng) for i in range(n)]

    def initial_contexts(self, option, n, rng, options: Sequence[int]):
        """Objects meant for ``option`` among the configured ones (all of them if none is), posed as learning
        contexts are."""
        pool = [o for o in self.objects if o.grasp_type == GRASP_TYPES[option]] or self.objects
        return [self.context_for(pool[int(rng.integers(len(pool)))], rng) for _ in range(n)]

    def object_for(self, context: GlobalContext) -> ObjectSpec:
        """The object a global context presents."""
        return self.library.get(context.key)

    @staticmethod
    def pose_of(context: GlobalContext) -> tuple[tuple[float, float, float], float]:
        """The object's base centre (3,) and yaw (rad) in a context: its features [x, y, z, yaw, ...]."""
        f = np.asarray(context.features, float)
        return (float(f[0]), float(f[1]), float(f[2])), float(f[3])

    def rest_of(self, context: GlobalContext) -> RestPose:
        """How the context's object rests: :data:`~prefgrasp_scene.rest_poses.STANDING` or lying (its features
        end with the rest orientation, see :meth:`context_for`)."""
        f = np.asarray(context.features, float)
        return STANDING if f.size <= 7 else rest_pose(self.object_for(context), f[7:11])

    def body_pose(self, context: GlobalContext) -> tuple[np.ndarray, np.ndarray | None]:
        """The object's origin (3,) in the world and its full orientation (4,), or None for an upright object
        (turned by the yaw of :meth:`pose_of` alone)."""
        pos, yaw = self.pose_of(context)
        rest = self.rest_of(context)
        if rest.standing:
            return np.asarray(pos, float), None
        return placement(rest, pos, yaw)

    def placed(self, obj: ObjectSpec, context: GlobalContext | None = None) -> PlacedObject:
        """``obj``'s convex pieces at the context's pose (default: the nominal pose); the last few are cached."""
        pos, yaw = self.pose_of(context) if context is not None else (self.config.object_pos, self.config.object_yaw)
        origin, quat = self.body_pose(context) if context is not None else (np.asarray(pos, float), None)
        key = (obj.name, tuple(float(v) for v in origin), float(yaw), None if quat is None else tuple(quat))
        if key not in self._placed:
            self._placed[key] = PlacedObject(obj, origin, yaw, quat)
            while len(self._placed) > PLACED_CACHE:
                self._placed.popitem(last=False)
        self._placed.move_to_end(key)
        return self._placed[key]

    def candidates(self, context, option, n, rng):
        """Geometric placeholder: contacts along the type's canonical approach at random height and yaw; at a drawn
        pose the approach turns with the object (by its yaw offset from the nominal ``object_yaw``, the
        demonstrations' frame), so it meets the same faces as at the nominal pose.

        With ``fit_candidates``, a side candidate is kept only where its contacts are a graspable pair for the type
        (:func:`.candidate_fit.side_pair_misfit`: normals opposed and horizontal, width within the type's aperture),
        a draw that misses the object or does not fit is redrawn, up to :data:`MAX_DRAWS_PER_CANDIDATE` x ``n``
        draws in all, and the pinch closes across a flat object's short side; without it, ``n`` draws, those that
        miss the object dropped. NoCandidates (naming the object, the type and why the draws failed) if none fits:
        the learner then leaves the type out for the object."""
        obj = self.object_for(context)
        gtype = GRASP_TYPES[option]
        placed = self.placed(obj, context)
        pos, obj_yaw = self.pose_of(context)
        base, turn = np.asarray(pos, float), obj_yaw - self.config.object_yaw
        side = approach_kind(gtype) == "side"
        fit = self.config.fit_candidates
        rest = self.rest_of(context)
        placed_origin = self.body_pose(context)[0]
        axis = None if rest.standing else placed.rotation[:, 2]  # a lying object's own axis, horizontal
        if not side and axis is not None:  # pinch across the lying object's axis
            turn = float(np.arctan2(axis[0], -axis[1]))
        elif not side and fit and obj.extents[0] > FLAT_RATIO * obj.extents[1]:  # across a flat object's short side
            turn += np.pi / 2
        out: list[LocalContext] = []
        misfits: Counter[str] = Counter()
        for _ in range(MAX_DRAWS_PER_CANDIDATE * n if fit else n):
            if len(out) == n:
                break
            noise = float(rng.normal(0.0, self.config.candidate_yaw_std))
            yaw = turn + noise
            lo, hi = CANDIDATE_HEIGHTS[gtype]
            if side and axis is not None:  # from above, the fingers across the axis; the noise tilts it about the axis
                yaw = noise
                planner: TopGrasp | SideGrasp = SideGrasp(
                    height_frac=float(rng.uniform(lo, hi)), yaw=yaw, axis=(axis[0], axis[1], axis[2])
                )
                origin = placed_origin
            elif side:
                planner, origin = SideGrasp(height_frac=float(rng.uniform(lo, hi)), yaw=yaw), base
            else:
                planner, origin = TopGrasp(depth=float(rng.uniform(lo, hi)), yaw=yaw, height=rest.height), base
            try:
                _, s = planner.plan(placed, origin)
            except InvalidData:  # no surface where this draw aims
                misfits["no surface"] += 1
                continue
            misfit = side_pair_misfit(s, gtype) if side and fit else None
            if misfit is not None:
                misfits[misfit] += 1
                continue
            width = float(np.linalg.norm(s[0:3] - s[6:9]))
            err = abs(width - NOMINAL_APERTURE[gtype]) / NOMINAL_APERTURE[gtype]
            out.append(LocalContext(s=s, matching_error=err, info={"yaw": yaw}))
        if not out:
            why = ", ".join(f"{reason}: {count}" for reason, count in misfits.most_common())
            raise NoCandidates(f"no {gtype} candidate fits {obj.name!r} ({sum(misfits.values())} draws; {why})")
        return out

    # -- initialisation --------------------------------------------------------------------------------------------
    def demonstrations(self, option):
        """12 hand-fixed grasps: six variants on each of the two demonstration objects of the type (§4.2.2), their
        pre-grasp and grasp positions shifted by the type's ``demo_offset`` (none by default)."""
        if option not in self._demos:
            gtype = GRASP_TYPES[option]
            demos = []
            for obj in self.demo_objects(gtype):
                demos += [
                    (
                        self.context_for(obj),
                        LocalContext(s=s, info={"demo": params}),
                        self.policy_omega(s, self._offset(gtype, omega)),
                    )
                    for params, omega, s in self._demo_plans(obj) or []
                ]
            if len(demos) != 12:
                raise InvalidData(f"grasp type {gtype!r} has {len(demos)} demonstrations instead of 12")
            self._demos[option] = demos
        return list(self._demos[option])

    def policy_omega(self, s, omega_world: np.ndarray) -> np.ndarray:
        """World omega -> the policies' omega (``omega_frame``) at local context ``s`` (a standing demonstration)."""
        return omega_world if self.config.omega_frame == "world" else from_world(s, omega_world)

    def policy_view(self, option):
        """With ``policy_view = "grasp"`` the shape of the grasp in its frame (:func:`.policy_view.grasp_view`)."""
        if self.config.policy_view == "contacts":
            return None
        return partial(grasp_view, table_top=self.table.top_z)

    def frame_up(self, context: GlobalContext | None, option: int | None) -> np.ndarray | None:
        """The z axis of the grasp frame (:mod:`.grasp_frame`) of ``option`` at ``context``: a lying object's own
        axis for the side grasps (they come from above, across it), None (the world's up) otherwise."""
        if context is None or option is None or approach_kind(GRASP_TYPES[option]) != "side":
            return None
        rest = self.rest_of(context)
        return None if rest.standing else self.placed(self.object_for(context), context).rotation[:, 2]

    def world_omega(
        self, local: LocalContext | None, omega: np.ndarray, context: GlobalContext | None = None, option=None
    ) -> np.ndarray:
        """The policies' omega at ``local`` -> world omega (what the hand executes); ``context`` and ``option``
        place the grasp frame of a side grasp on a lying object (:meth:`frame_up`)."""
        if self.config.omega_frame == "world":
            return omega
        if local is None:
            raise InvalidData('omega_frame = "grasp" needs the local context s of the grasp to place omega')
        return to_world(local.s, omega, self.frame_up(context, option))

    def _offset(self, gtype: str, omega: np.ndarray) -> np.ndarray:
        """``omega`` with the type's ``demo_offset`` added to its pre-grasp and grasp positions (unchanged if none)."""
        if gtype not in self.config.demo_offset:
            return omega
        off = np.asarray(self.config.demo_offset[gtype], float)
        return np.concatenate([omega[0:3] + off, omega[3:6] + off, omega[6:]])

    def _demo_plans(self, obj: ObjectSpec) -> list[tuple[dict, np.ndarray, np.ndarray]] | None:
        """The type's six scripted variants on ``obj`` (params, omega, s), or None if a demonstrator could not show
        them all: a variant has no surface to aim at or would start inside the object."""
        gtype, base, out = obj.grasp_type, np.asarray(self.config.object_pos, float), []
        k = GRASP_TYPES.index(gtype)
        for params in DEMO_VARIANTS[gtype]:
            try:
                omega, s = scripted_grasp(gtype, **params).plan(self.placed(obj), base)
            except InvalidData:
                return None
            if self.starts_inside(self.context_for(obj), k, omega):
                return None
            out.append((params, omega, s))
        return out

    def demo_objects(self, grasp_type: str) -> list[ObjectSpec]:
        """The two objects the type's demonstrations are given on (see ``demo_objects`` in the config)."""
        choice = self.config.demo_objects
        if choice == "known":
            return self.library.known(grasp_type)
        if choice != "random":
            objs = [self.library.get(n) for n in choice]
            mine = [o for o in objs if o.grasp_type == grasp_type]
            if len(mine) != 2:
                raise ConfigError(
                    f"demo_objects must name two objects of each grasp type; {grasp_type!r} has "
                    f"{[o.name for o in mine]}"
                )
            if any(self._demo_plans(o) is None for o in mine):
                raise ConfigError(
                    f"demo_objects: the scripted demonstrations cannot be shown on {mine[0].name!r} or "
                    f"{mine[1].name!r} (a variant starts inside the object)"
                )
            return mine
        rng = np.random.default_rng([self.config.demo_seed, GRASP_TYPES.index(grasp_type)])
        pool = [o for o in self.objects if o.grasp_type == grasp_type]
        picked = [o for o in (pool[i] for i in rng.permutation(len(pool))) if self._demo_plans(o) is not None][:2]
        if len(picked) != 2:
            raise ConfigError(
                f'demo_objects = "random" needs two configured {grasp_type} objects the scripted '
                f"demonstrations can be shown on; the configured ones are {[o.name for o in pool]}"
            )
        return picked

    def check_demonstrations(self, rollouts):
        """Refuses demonstrations of which none lifts a demonstration object (a type's policy would start from
        failures only there), naming the objects and types."""
        lifted: dict[tuple[str, str], list[bool]] = {}
        for r in rollouts:
            lifted.setdefault((r.context.key, GRASP_TYPES[r.option]), []).append(bool(r.success) and r.valid)
        failed = [f"{obj!r} ({gtype}, 0 of {len(ok)})" for (obj, gtype), ok in lifted.items() if not any(ok)]
        if failed:
            raise InvalidData(
                f"no demonstration lifts {', '.join(failed)}: its grasp type's policy would start from failures "
                "only there. Make task.demo_offset smaller for that type or demonstrate on other objects "
                "(task.demo_objects)"
            )

    def initial_policy(self, option):
        """Mean and covariance of the type's demonstration omegas, plus a diagonal floor (std floors of the config)."""
        W = np.stack([w for _, _, w in self.demonstrations(option)])
        if self.config.omega_frame == "grasp":
            W = align_quaternions(W)
        mean = W.mean(axis=0)
        floor = np.array([self.config.position_std_floor] * 6 + [self.config.quat_std_floor] * 4)
        cov = np.cov(W, rowvar=False) + np.diag(floor**2)
        return mean, 0.5 * (cov + cov.T)

    # -- feasibility (§3.3.2) ----------------------------------------------------------------------------------------
    def _preshaped_hand(self, option) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sphere centres, radii and palm corners of the pre-shaped hand in the palm frame (cached per option)."""
        if option not in self._hand_points:
            self._hand_points[option] = hand_sample_points(self.hand, FINGER_TARGETS[GRASP_TYPES[option]][0])
        return self._hand_points[option]

    def _overlaps(self, placed, option, R, pos, tol) -> bool:
        """The pre-shaped hand at palm pose (R, pos) reaches into the table or the object by more than ``tol``."""
        centres0, radii, corners0 = self._preshaped_hand(option)
        centres, corners = centres0 @ R.T + pos, corners0 @ R.T + pos
        top = self.table.top_z
        if corners[:, 2].min() < top or np.min(centres[:, 2] - radii) < top - tol:
            return True
        return placed.penetration(centres, radii) > tol

    def is_feasible(self, context, local, option, omega) -> bool:
        """False if the palm goes below the table top or the pre-shaped hand overlaps the table or the object by more
        than ``penetration_tolerance`` anywhere on pre-grasp -> grasp (5 poses) or at the lifted pose."""
        try:
            pose = parse_omega(self.world_omega(local, omega, context, option))
        except InvalidData:
            return False
        if np.linalg.norm(pose.grasp - pose.pre) > 0.3 or np.any(np.abs(pose.grasp[:2]) > 0.4):
            return False
        placed = self.placed(self.object_for(context), context)
        _, _, corners0 = self._preshaped_hand(option)
        R = quat_to_matrix(pose.quat)
        lifted = pose.grasp + np.array([0.0, 0.0, self.timings.lift_height])
        if (corners0 @ R.T + lifted)[:, 2].min() < self.table.top_z:
            return False
        tol = self.config.penetration_tolerance
        return not any(
            self._overlaps(placed, option, R, pose.pre + a * (pose.grasp - pose.pre), tol)
            for a in np.linspace(0.0, 1.0, 5)
        )

    def starts_inside(self, context, option, omega) -> bool:
        """The pre-shaped hand at the pre-grasp pose overlaps the object or the table by more than the protocol's
        :data:`~prefgrasp_scene.grasp.START_PENETRATION_TOLERANCE`: such a rollout is not simulated."""
        pose = parse_omega(omega)
        return self._overlaps(
            self.placed(self.object_for(context), context),
            option,
            quat_to_matrix(pose.quat),
            pose.pre,
            START_PENETRATION_TOLERANCE,
        )

    # -- execution ---------------------------------------------------------------------------------------------------
    def setup_for(self, context, option, open_fingers=False) -> GraspSetup:
        _, yaw = self.pose_of(context)
        origin, quat = self.body_pose(context)
        return GraspSetup(
            self.object_for(context),
            GRASP_TYPES[option],
            tuple(float(v) for v in origin),
            yaw,
            self.timings,
            open_fingers=open_fingers,
            object_orientation=None if quat is None else tuple(float(v) for v in quat),
        )

    def _execute(self, index, context, local, option, omega, *, phase, record, seed):
        # the rollout keeps the policy's omega; the hand executes ``world``
        world = self.world_omega(local, omega, context, option)
        if self.starts_inside(context, option, world):
            # not simulated: no outcome (kept out of every model), but a failed grasp for the success rate
            return Rollout.without_outcome(
                index,
                option,
                context,
                local,
                omega,
                self.outcome_dim,
                phase,
                "the hand would start inside the object or the table (pre-grasp pose)",
                success=False,
                object=context.key,
                lifted=False,
            )
        record = record or self.record_frames
        traj = self.simulator.execute(self.setup_for(context, option), world, record=record, seed=seed)
        summary = GraspSummary.from_trajectory(traj)
        lifted = lift_flag(summary)
        info: dict[str, Any] = {
            "contacts_grasp": summary.contacts_grasp,
            "contacts_lift": summary.contacts_lift,
            "lifted": lifted,
            "slip_angle": quat_angle(summary.object_quat_grasp, summary.object_quat_lift),
            "object": context.key,
            "simulator": getattr(self.simulator, "name", "?"),
        }
        if self.config.omega_frame != "world":
            info["omega_world"] = world.tolist()
        contacts = contacts_from_trajectory(traj, self.hand.link_names)
        if contacts is not None:  # object frame, end of closing: what the contact databases store
            info["contacts"] = contacts.to_json()
        return Rollout(
            index=index,
            option=option,
            context=context,
            local=local,
            omega=omega,
            outcome=outcome_features(summary),
            phase=phase,
            success=lifted,
            info=info,
            frames=compact_frames(traj.frames) if record and traj.frames is not None else None,
        )

    # -- for a person ------------------------------------------------------------------------------------------------
    def context_words(self, context) -> str:
        return context_words(self, context)

    def rollout_summary(self, rollout) -> list[str]:
        return grasp_summary(self, rollout)[1:]  # the first line repeats the option and the rollout

    def picture(self, rollout, directory) -> tuple[Any, str]:
        """Three views of the rollout drawn off-screen on the CPU (:mod:`.picture`), ``directory/rollout-<i>.png``."""
        from .picture import render_picture

        return render_picture(self, rollout, Path(directory) / f"rollout-{rollout.index}.png")

    def true_reward(self, rollout) -> float:
        """Eq. 4.6 from the rollout's contact counts, lift flag and orientation change grasp -> lift."""
        i = rollout.info
        return float(
            C1 * bool(i["lifted"]) + contact_term(i["contacts_grasp"], i["contacts_lift"]) - C2 * float(i["slip_angle"])
        )

    def correct_options(self, context):
        return {GRASP_TYPES.index(t) for t in self.object_for(context).grasp_types}
