"""SAPIEN grasp backend: the neutral scene as PhysX bodies (physics only) and the grasp protocol, deterministic.

Engine: SAPIEN 3's PhysX 5 CPU system, with no render system: nothing needs a render device (no visual shapes, no
render materials, no URDF loader; :mod:`.build` makes every body from the scene description). Every rollout builds
a fresh scene, so no solver state (warm-started contact impulses, friction anchors, broad-phase pair order) carries
over from one rollout to the next. Fixed timestep (2 ms, as in MuJoCo), TGS solver with a fixed number of
position and velocity iterations, enhanced determinism, no worker threads; PhysX has no randomness here, so the
seed changes nothing: equal inputs give bit-identical outputs.

How the neutral scene's rules (:mod:`prefgrasp_scene.hand`) are met:

* Gravity compensation of the hand: world gravity acts on the object; every hand link has gravity disabled.
* Palm drive: a 6-DoF PhysX drive (D6 joint) between the world and the palm whose target follows the protocol's
  palm target every step, with no force limit (as MuJoCo's weld; :func:`~.build.add_palm_drive`). Its linear and
  angular springs are in acceleration units (mass-independent, as MuJoCo's ``solref`` is): stiffness ``1 / tau^2``
  and damping ``2 / tau`` with ``tau`` the weld's time constant, a critically damped coupling of that time constant.
* Finger servos: PhysX articulation joint drives ``tau = kp (q* - q) - kv qdot`` clipped to +-max_torque (the
  hand's gains, integrated implicitly), with the hand's joint armature and limits, no joint friction.
* Friction: PhysX averages the two materials' coefficients (SAPIEN exposes no other combine mode), so every shape
  (hand, table, floor, object) gets the object's coefficient: hand-object and object-table contacts have the
  object's friction (as MuJoCo's object priority gives); hand-table contacts too (MuJoCo: max(1.0, table)).
  Static and dynamic coefficients are equal. Torsional friction: a contact with the object resists spinning about
  its normal up to 0.005 m times the normal force, MuJoCo's torsional coefficient
  (:func:`~.build.object_contact_model`; without it a box pinched between two fingertips swings about the pinch
  axis). No
  rolling friction, no restitution, no linear or angular body damping, no sleeping.
* Hand links do not collide with each other (collision groups, see :mod:`.build`).

Inertia: the hand links carry the neutral hand's solid-box inertias (as in the URDF and MJCF); the object's is
computed from its pieces (:func:`~.build.object_mass_properties`), as MuJoCo does.

Known differences from the MuJoCo backend (the scene is the same; the engines are not): PhysX contacts are rigid
(no soft-contact sinking) and its friction is PhysX's patch friction, not MuJoCo's elliptic cones with
``impratio`` 10, so grips near their limit differ: the scripted power grasp holds the bottle made 1.25 kg in both
but only MuJoCo's holds it at 1.5 kg (the scripted pinch holds the small box at 0.2 kg in both, at 0.3 kg in
neither). Hand-table friction is the object's coefficient (MuJoCo: 1.0). PhysX cooks a convex piece with more than
255 vertices (the superquadric objects) into a simpler hull of about 100-130 vertices, up to 1 mm inside the
original surface. The palm follows a target moving at 0.25 m/s (the lift) 5.0 mm behind, the critically damped
``2 tau v`` (MuJoCo's weld: 4.5 mm). On the grasping task's 36 demonstrations both lift every object; the outcome
features differ by 2.4 mm, 1.2 mm and 0.03 rad on average (PyBullet from MuJoCo: 3.8 mm, 3.0 mm, 0.07 rad).

Contacts (:mod:`.contacts`): PhysX reports contact points up to the shapes' contact offset *before* they touch,
so a hand link counts as touching the object (:mod:`prefgrasp_scene.outcome`) when one of its points has a
separation <= :data:`TOUCH_DISTANCE`; each point is moved onto the object's surface with the outward normal. The
reported contacts are those of the last step's collision detection (the poses one step earlier, as in MuJoCo);
the grasp is at rest by then.

Divergence (non-finite state, the object beyond :data:`WORKSPACE_RADIUS`) raises
:class:`~prefgrasp_core.errors.InvalidRollout`; so does a start with a hand link more than
:data:`~prefgrasp_scene.grasp.START_PENETRATION_TOLERANCE` inside the object or the table (read from the
contacts of the first step, whose collision detection sees the initial poses).

Numbers: PhysX works in single precision; poses are returned as float64 (quaternions renormalised in float64).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import BackendError, InvalidRollout
from prefgrasp_core.interfaces import Simulator, Trajectory
from prefgrasp_scene.grasp import START_PENETRATION_TOLERANCE, GraspSetup, rollout_protocol
from prefgrasp_scene.hand import default_hand
from prefgrasp_scene.mjcf import FLOOR_DEPTH, TIMESTEP, WELD_SOLREF
from prefgrasp_scene.objects import Table
from prefgrasp_scene.stepping import run_protocol

from . import build
from .contacts import max_penetration, touching_contacts

__all__ = ["SapienConfig", "SapienGraspSimulator", "TOUCH_DISTANCE", "WORKSPACE_RADIUS", "GRAVITY"]

GRAVITY = 9.81
TOUCH_DISTANCE = 0.0005  # m: a contact point at most this far apart (or penetrating) is a touch
WORKSPACE_RADIUS = 5.0  # m: an object farther from the origin has been thrown by an exploded simulation
_CHECK_EVERY = 50


class SapienConfig(StrictModel):
    timestep: float = Field(TIMESTEP, gt=0, le=0.005, description="physics timestep (s)")
    # 20/1: the 36 demonstrations' outcome features lie 0.8 mm, 0.4 mm, 0.015 rad (mean) from those at 60/4
    # (10/1: 1.0 mm, 0.5 mm, 0.023 rad; 30/4: 0.5 mm, 0.3 mm, 0.013 rad at about 1.5 times the cost)
    position_iterations: int = Field(20, ge=1, le=255, description="TGS position iterations per step")
    velocity_iterations: int = Field(1, ge=0, le=255, description="TGS velocity iterations per step")
    contact_offset: float = Field(
        0.002, gt=0, le=0.02, description="distance (m) at which PhysX starts generating contacts"
    )
    palm_time_constant: float = Field(
        WELD_SOLREF[0], gt=0, le=0.1, description="time constant (s) of the critically damped palm drive"
    )
    record_every: int = Field(10, ge=1, description="steps between recorded frames when record=True")


def _f64_pose(p) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(p.q, float)
    return np.asarray(p.p, float), q / np.linalg.norm(q)


class SapienGraspSimulator(Simulator):
    """Grasp rollouts in SAPIEN (PhysX CPU, physics only). ``setup`` is a
    :class:`~prefgrasp_scene.grasp.GraspSetup`."""

    name = "sapien"

    def __init__(self, config: SapienConfig | dict | None = None):
        if isinstance(config, dict):
            config = SapienConfig(**config)
        self.config = config or SapienConfig()
        self.hand = default_hand()
        self.table = Table()
        self._closed = False

    # -- scene -------------------------------------------------------------------------------------------------
    def _build(self, setup: GraspSetup, pose, q0) -> _Scene:
        if self._closed:
            raise BackendError("the SAPIEN simulator has been closed")
        c = self.config
        obj = setup.object
        scene, system = build.make_system(c.timestep, GRAVITY)
        material = build.physx.PhysxMaterial(float(obj.friction), float(obj.friction), 0.0)
        contact = build.ContactModel(c.contact_offset)
        iterations = (c.position_iterations, c.velocity_iterations)
        statics = build.add_static(scene, self.table, self.table.top_z - FLOOR_DEPTH, material, contact)
        body = build.add_object(
            scene,
            obj,
            setup.object_pos,
            setup.object_quat(),
            material,
            build.object_contact_model(c.contact_offset, obj.friction),
            iterations,
        )
        hand = build.add_hand(scene, self.hand, pose.pre, pose.quat, q0, material, contact, iterations)
        return _Scene(scene, system, self.hand, hand, body, statics, pose, c.palm_time_constant)

    # -- rollout -----------------------------------------------------------------------------------------------
    def _execute(self, setup, omega, *, record, seed) -> Trajectory:
        pose, protocol = rollout_protocol(setup, omega, "sapien")
        sc = self._build(setup, pose, protocol.fingers(0.0))
        # check_start_at=1: the first step's collision detection still sees the initial poses
        return run_protocol(
            sc,
            protocol,
            self.config.timestep,
            body_names=self.hand.link_names,
            record=record,
            record_every=self.config.record_every,
            check_start_at=1,
            check_every=_CHECK_EVERY,
        )

    def close(self) -> None:
        """Refuse further rollouts (each rollout's scene is released when it ends)."""
        self._closed = True


class _Scene:
    """One built scene: the bodies, the palm drive and the per-step calls of a rollout."""

    def __init__(self, scene, system, hand, art, body, statics, pose, time_constant: float):
        self.scene, self.system, self.art, self.body, self.statics = scene, system, art, body, statics
        self.links = {link.name: link for link in art.links}
        self.link_index = {self.links[name]: i for i, name in enumerate(hand.link_names)}
        self.link_list = [self.links[name] for name in hand.link_names]
        by_name = {j.name: j for j in art.active_joints}
        if sorted(by_name) != sorted(hand.joint_names):
            raise BackendError(
                f"the articulation's joints {sorted(by_name)} are not the hand's {sorted(hand.joint_names)}"
            )
        self.joints = [by_name[name] for name in hand.joint_names]  # the hand's order
        palm = self.links[hand.palm.name]
        self.palm = palm
        self.drive = build.add_palm_drive(palm, pose.pre, pose.quat, time_constant)

    # -- state -------------------------------------------------------------------------------------------------
    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return _f64_pose(self.body.entity_pose)

    def palm_pos(self) -> np.ndarray:
        return np.asarray(self.palm.entity_pose.p, float)

    def advance(self, t: float, protocol) -> None:
        """One step towards the protocol's palm and finger targets at t."""
        self.step(*protocol.palm(t), protocol.fingers(t))

    def step(self, palm_pos, palm_quat, finger_targets) -> None:
        self.drive.set_drive_target(build.pose(palm_pos, palm_quat))
        for joint, q in zip(self.joints, finger_targets):
            joint.set_drive_target(float(q))
        self.scene.step()

    def body_poses(self) -> np.ndarray:
        """(17, 7) world position and quaternion (w, x, y, z) of every hand link's frame and the object's."""
        rows = [np.concatenate(_f64_pose(link.entity_pose)) for link in self.link_list]
        rows.append(np.concatenate(self.object_pose()))
        return np.array(rows)

    # -- contacts ----------------------------------------------------------------------------------------------
    def contact_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Touching hand-object contacts: link indices (n,), points on the object's surface (n, 3) and outward
        object normals (n, 3), world frame."""
        return touching_contacts(self.system.get_contacts(), self.link_index, self.body, TOUCH_DISTANCE)

    def touching(self) -> list[int]:
        """Indices (into the hand's link list) of hand links touching the object."""
        return sorted(set(self.contact_points()[0].tolist()))

    def check_start(self) -> None:
        """Refuse a start with a hand link inside the object or the table (see the grasp protocol's rules); call it
        after the first step, whose collision detection saw the initial poses."""
        contacts = self.system.get_contacts()
        for other, what in ((self.body, "the object"), (self.statics[0], "the table")):
            depth = max_penetration(contacts, self.link_index, other)
            if depth > START_PENETRATION_TOLERANCE:
                raise InvalidRollout(
                    f"the hand starts {depth * 1000:.1f} mm inside {what} (at the pre-grasp "
                    "pose): a rollout must start with the hand outside it"
                )

    def check_divergence(self, step: int) -> None:
        obj = self.body
        state = [
            obj.entity_pose.p,
            obj.entity_pose.q,
            obj.linear_velocity,
            obj.angular_velocity,
            self.palm.entity_pose.p,
            self.palm.entity_pose.q,
            self.art.qpos,
            self.art.qvel,
        ]
        if not all(np.all(np.isfinite(v)) for v in state):
            raise InvalidRollout(f"PhysX state became non-finite by step {step}: the simulation diverged")
        if np.max(np.abs(state[0])) > WORKSPACE_RADIUS:
            raise InvalidRollout(
                f"the object left the workspace (|position| > {WORKSPACE_RADIUS:g} m) by step "
                f"{step}: the simulation exploded"
            )
