"""PyBullet grasp backend: loads the neutral scene as URDF and runs the grasp protocol deterministically.

Engine: one DIRECT-mode client per simulator instance (disconnected by :meth:`PyBulletGraspSimulator.close`);
every rollout resets the simulation and reloads table, object and hand, so no solver state (warm-started contact
impulses, overlapping-pair order) carries over from one rollout to the next. Fixed timestep (2 ms, as in MuJoCo),
a fixed number of solver iterations, no sub-steps, ``deterministicOverlappingPairs=1``; PyBullet has no
randomness here, so the seed changes nothing: equal inputs give bit-identical outputs.

How the neutral scene's rules (:mod:`prefgrasp_scene.hand`) are met:

* Gravity compensation of the hand: world gravity is zero and the object's weight ``m g`` is applied at its centre
  of mass every step (the table is static, the hand weightless): the same dynamics as gravity plus an exactly
  compensated hand, without a force per hand link.
* Palm drive: a fixed constraint between the palm and the world whose world frame follows the protocol's palm
  target every step (``maxForce`` :data:`PALM_MAX_FORCE`).
* Finger servos: explicit ``tau = kp (q* - q) - kv qdot`` clipped to +-max_torque (torque control, PyBullet's
  velocity motors switched off). PyBullet has no joint armature, so the armature is added to each phalanx's
  inertia about its joint axis (deviation: that inertia also couples into the finger's proximal joints, where a
  true armature would not; without it the phalanges, ~1e-6 kg m^2, make the explicit servo unstable at 2 ms).
* Friction: PyBullet multiplies the two bodies' coefficients, so hand links and the table get 1.0 and the object
  its own coefficient: hand-object and object-table contacts have the object's friction (as MuJoCo's object
  priority gives), hand-table 1.0 (MuJoCo: max(1.0, table)). Torsional friction 0.005 m on the object as in the
  MJCF; no rolling friction; PyBullet's default linear/angular body damping (0.04) is switched off.
* Hand links do not collide with each other (PyBullet's default without ``URDF_USE_SELF_COLLISION``).

Known differences from the MuJoCo backend (the scene is the same; the engines are not): the object's inertia is
the URDF's solid-box approximation about the bounding-box centre (MuJoCo integrates the pieces exactly); mesh
pieces carry PyBullet's 1 mm URDF collision margin, so a revolved or mesh object rests up to 1 mm above the table
and is touched up to 1 mm early (primitives and the capsule phalanges have no such margin).

Contacts: PyBullet keeps manifold points up to its breaking threshold (a few mm *apart*), so a hand link counts as
touching the object (:mod:`prefgrasp_scene.outcome`) when one of its points has ``contactDistance`` <=
:data:`TOUCH_DISTANCE`. ``positionOnB`` with the object as body B is the point on the object's surface and
``contactNormalOnB`` points from the object to the hand: the outward normal :mod:`prefgrasp_scene.contacts`
asks for.

Poses: PyBullet reports a base's pose as that of its inertial frame; the object's URDF inertial frame sits at the
bounding-box centre, so it is shifted back to the object frame (origin at the base centre) before it is reported.

Divergence (non-finite state, the object beyond :data:`WORKSPACE_RADIUS`) raises
:class:`~prefgrasp_core.errors.InvalidRollout`; so does a start with a hand link more than
:data:`~prefgrasp_scene.grasp.START_PENETRATION_TOLERANCE` inside the object or the table.

URDFs are checked before loading (well-formed, every mesh file present, every number finite, masses positive):
PyBullet reports any problem as "Cannot load URDF file" only.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections import OrderedDict
from typing import Any

import numpy as np
import pybullet
from pybullet_utils import bullet_client
from pydantic import Field

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import BackendError, InvalidRollout
from prefgrasp_core.interfaces import Simulator, Trajectory
from prefgrasp_scene.grasp import START_PENETRATION_TOLERANCE, GraspSetup, rollout_protocol
from prefgrasp_scene.hand import default_hand
from prefgrasp_scene.mjcf import FLOOR_DEPTH, TIMESTEP, TORSIONAL
from prefgrasp_scene.objects import Table
from prefgrasp_scene.shapes import quat_to_matrix
from prefgrasp_scene.stepping import run_protocol
from prefgrasp_scene.urdf import hand_urdf, object_urdf, table_urdf

__all__ = [
    "PyBulletConfig",
    "PyBulletGraspSimulator",
    "validate_urdf",
    "TOUCH_DISTANCE",
    "PALM_MAX_FORCE",
    "WORKSPACE_RADIUS",
]

GRAVITY = 9.81
TOUCH_DISTANCE = 0.0005  # m: a manifold point at most this far apart (or penetrating) is a touch
PALM_MAX_FORCE = 500.0  # N: the palm constraint's force limit (the hand must not be stopped by what it grasps)
WORKSPACE_RADIUS = 5.0  # m: an object farther from the origin has been thrown by an exploded simulation
_CHECK_EVERY = 50


def _xyzw(q_wxyz) -> list[float]:
    w, x, y, z = (float(v) for v in q_wxyz)
    return [x, y, z, w]


def _wxyz(q_xyzw) -> np.ndarray:
    x, y, z, w = q_xyzw
    q = np.array([w, x, y, z], float)
    return q / np.linalg.norm(q)


class PyBulletConfig(StrictModel):
    timestep: float = Field(TIMESTEP, gt=0, le=0.005, description="physics timestep (s)")
    solver_iterations: int = Field(50, ge=1, le=1000, description="constraint solver iterations per step")
    record_every: int = Field(10, ge=1, description="steps between recorded frames when record=True")
    cache_objects: int = Field(16, ge=1, description="object URDF directories kept on disk")


def validate_urdf(path: str) -> None:
    """Refuse a URDF that PyBullet would reject with nothing but "Cannot load URDF file".

    Checks: the file exists and is well-formed XML with a ``<robot>`` root and at least one link; every mesh file
    it names exists (relative to the URDF's directory) and is not empty; every numeric attribute of origins,
    geometry, masses and inertias is finite; masses are positive; every joint names existing parent and child
    links. Raises :class:`~prefgrasp_core.errors.BackendError` naming the problem.
    """
    if not os.path.isfile(path):
        raise BackendError(f"URDF {path!r} does not exist")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise BackendError(f"URDF {path!r} is not well-formed XML: {exc}") from exc
    if root.tag != "robot":
        raise BackendError(f"URDF {path!r}: the root element is <{root.tag}>, not <robot>")
    links = {link.get("name") for link in root.iter("link")}
    if not links or None in links:
        raise BackendError(f"URDF {path!r} has no links or a link without a name")
    numeric = {
        "origin": ("xyz", "rpy"),
        "box": ("size",),
        "sphere": ("radius",),
        "cylinder": ("radius", "length"),
        "capsule": ("radius", "length"),
        "mass": ("value",),
        "axis": ("xyz",),
        "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
        "limit": ("lower", "upper", "effort"),
    }
    for tag, attrs in numeric.items():
        for el in root.iter(tag):
            for attr in attrs:
                text = el.get(attr)
                if text is None:
                    continue
                try:
                    values = np.array([float(v) for v in text.split()])
                except ValueError:
                    raise BackendError(f"URDF {path!r}: <{tag} {attr}={text!r}> is not a number list") from None
                if not np.all(np.isfinite(values)):
                    raise BackendError(f"URDF {path!r}: <{tag} {attr}={text!r}> is not finite")
                if tag in ("mass", "box", "sphere", "cylinder", "capsule") and np.any(values <= 0):
                    raise BackendError(f"URDF {path!r}: <{tag} {attr}={text!r}> must be positive")
    for joint in root.iter("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None or parent.get("link") not in links or child.get("link") not in links:
            raise BackendError(f"URDF {path!r}: joint {joint.get('name')!r} does not connect two of its links")
    base = os.path.dirname(os.path.abspath(path))
    for mesh in root.iter("mesh"):
        name = mesh.get("filename")
        full = os.path.join(base, name) if name and not os.path.isabs(name) else name
        if not full or not os.path.isfile(full) or os.path.getsize(full) == 0:
            raise BackendError(f"URDF {path!r}: mesh file {name!r} is missing or empty")


class PyBulletGraspSimulator(Simulator):
    """Grasp rollouts in PyBullet. ``setup`` is a :class:`~prefgrasp_scene.grasp.GraspSetup`."""

    name = "pybullet"

    def __init__(self, config: PyBulletConfig | dict | None = None):
        if isinstance(config, dict):
            config = PyBulletConfig(**config)
        self.config = config or PyBulletConfig()
        self.hand = default_hand()
        self.table = Table()
        self._client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self._dir = tempfile.mkdtemp(prefix="prefgrasp_pybullet_")
        self._hand_path = self._write(os.path.join(self._dir, "hand.urdf"), hand_urdf(self.hand))
        self._table_path = self._write(os.path.join(self._dir, "table.urdf"), table_urdf(self.table))
        self._objects: OrderedDict[tuple, tuple[str, Any]] = OrderedDict()
        self._n_dirs = 0

    @staticmethod
    def _write(path: str, text: str) -> str:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
        validate_urdf(path)
        return path

    # -- files -------------------------------------------------------------------------------------------------
    def object_path(self, obj) -> str:
        """The validated URDF of ``obj`` (written once per object geometry into its own directory)."""
        key = (obj.name, id(obj.shapes))  # the entry keeps ``obj.shapes`` alive, so its id is not reused
        if key in self._objects:
            self._objects.move_to_end(key)
            return self._objects[key][0]
        self._n_dirs += 1
        directory = os.path.join(self._dir, f"object{self._n_dirs}")
        os.makedirs(directory)
        path = self._write(os.path.join(directory, "object.urdf"), object_urdf(obj, directory))
        self._objects[key] = (path, obj.shapes)
        while len(self._objects) > self.config.cache_objects:
            old, _ = self._objects.popitem(last=False)[1]
            shutil.rmtree(os.path.dirname(old), ignore_errors=True)
        return path

    def _load(self, path: str, **kw) -> int:
        try:
            return self._client.loadURDF(path, **kw)
        except pybullet.error as exc:
            raise BackendError(
                f"PyBullet could not load {os.path.basename(path)} (it passed the URDF checks): {exc}"
            ) from exc

    # -- scene -------------------------------------------------------------------------------------------------
    def _build(self, setup: GraspSetup, pose, q0) -> _Scene:
        p = self._client
        if p is None:
            raise BackendError("the PyBullet simulator has been closed")
        p.resetSimulation()
        p.setGravity(0.0, 0.0, 0.0)
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.config.timestep,
            numSubSteps=0,
            numSolverIterations=self.config.solver_iterations,
            deterministicOverlappingPairs=1,
            enableConeFriction=1,
        )
        table = self._load(self._table_path, useFixedBase=True)
        floor_shape = p.createCollisionShape(pybullet.GEOM_PLANE)
        floor = p.createMultiBody(0.0, floor_shape, basePosition=[0.0, 0.0, self.table.top_z - FLOOR_DEPTH])
        obj = self._load(
            self.object_path(setup.object),
            basePosition=list(setup.object_pos),
            baseOrientation=_xyzw(setup.object_quat()),
        )
        hand = self._load(self._hand_path, basePosition=list(pose.pre), baseOrientation=_xyzw(pose.quat))
        return _Scene(p, self.hand, setup, hand, obj, (table, floor), q0, pose)

    # -- rollout -----------------------------------------------------------------------------------------------
    def _execute(self, setup, omega, *, record, seed) -> Trajectory:
        pose, protocol = rollout_protocol(setup, omega, "pybullet")
        sc = self._build(setup, pose, protocol.fingers(0.0))
        return run_protocol(
            sc,
            protocol,
            self.config.timestep,
            body_names=self.hand.link_names,
            record=record,
            record_every=self.config.record_every,
            check_start_at=0,
            check_every=_CHECK_EVERY,
        )

    def close(self) -> None:
        if self._client is not None:
            try:
                self._client.disconnect()
            except pybullet.error:  # pragma: no cover - already disconnected
                pass
            self._client = None
        shutil.rmtree(self._dir, ignore_errors=True)
        self._objects.clear()

    def __del__(self):  # pragma: no cover - best effort: a forgotten simulator must not leak its server
        try:
            self.close()
        except Exception:
            pass


class _Scene:
    """One loaded scene: body ids, link index maps and the per-step calls of a rollout."""

    def __init__(self, p, hand, setup: GraspSetup, hand_id: int, obj_id: int, statics: tuple[int, int], q0, pose):
        self.p, self.hand_id, self.obj_id, self.statics = p, hand_id, obj_id, statics
        self.hand = hand
        obj = setup.object
        self.weight = [0.0, 0.0, -obj.mass * GRAVITY]
        self.object_com = np.asarray(obj.bounds.mean(axis=0))  # URDF inertial origin (object frame)
        names = {p.getJointInfo(hand_id, j)[12].decode(): j for j in range(p.getNumJoints(hand_id))}
        joint_of = {p.getJointInfo(hand_id, j)[1].decode(): j for j in range(p.getNumJoints(hand_id))}
        self.joints = [joint_of[n] for n in hand.joint_names]
        # PyBullet link index (-1 = base) -> index into hand.link_names
        self.link_index = {(-1 if link.parent is None else names[link.name]): i for i, link in enumerate(hand.links)}
        self._frame_links = [names[link.name] for link in hand.links[1:]]

        g = hand.gains
        for body in (hand_id, obj_id):
            for link in range(-1, p.getNumJoints(body)):
                p.changeDynamics(
                    body,
                    link,
                    linearDamping=0.0,
                    angularDamping=0.0,
                    rollingFriction=0.0,
                    activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING,
                )
        for link in range(-1, p.getNumJoints(hand_id)):
            p.changeDynamics(hand_id, link, lateralFriction=1.0, spinningFriction=1.0)
        for link, spec in zip(self._frame_links, hand.links[1:]):
            inertia = np.array(spec.inertia_diagonal())
            inertia[1] += g.armature  # every finger joint turns about its link's y axis (see module docstring)
            p.changeDynamics(hand_id, link, localInertiaDiagonal=inertia.tolist())
        p.changeDynamics(obj_id, -1, lateralFriction=float(obj.friction), spinningFriction=TORSIONAL)
        for s in statics:
            p.changeDynamics(s, -1, lateralFriction=1.0, spinningFriction=1.0, rollingFriction=0.0)
        for j, q in zip(self.joints, q0):
            p.resetJointState(hand_id, j, float(q), 0.0)
        p.setJointMotorControlArray(hand_id, self.joints, pybullet.VELOCITY_CONTROL, forces=[0.0] * len(self.joints))
        self.drive = p.createConstraint(
            hand_id,
            -1,
            -1,
            -1,
            pybullet.JOINT_FIXED,
            [0, 0, 0],
            [0, 0, 0],
            list(pose.pre),
            [0, 0, 0, 1],
            _xyzw(pose.quat),
        )
        p.changeConstraint(self.drive, maxForce=PALM_MAX_FORCE)
        p.performCollisionDetection()

    # -- state -------------------------------------------------------------------------------------------------
    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        pos, orn = self.p.getBasePositionAndOrientation(self.obj_id)
        quat = _wxyz(orn)
        return np.asarray(pos, float) - quat_to_matrix(quat) @ self.object_com, quat

    def palm_pos(self) -> np.ndarray:
        return np.asarray(self.p.getBasePositionAndOrientation(self.hand_id)[0], float)

    def finger_state(self) -> tuple[np.ndarray, np.ndarray]:
        states = self.p.getJointStates(self.hand_id, self.joints)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def advance(self, t: float, protocol) -> None:
        """One step: the palm drive towards the protocol's target at t, the finger servos' explicit torques."""
        g = self.hand.gains
        q, qd = self.finger_state()
        tau = np.clip(g.kp * (protocol.fingers(t) - q) - g.kv * qd, -g.max_torque, g.max_torque)
        self.step(*protocol.palm(t), tau)

    def step(self, palm_pos, palm_quat, tau) -> None:
        p = self.p
        p.changeConstraint(
            self.drive,
            jointChildPivot=list(palm_pos),
            jointChildFrameOrientation=_xyzw(palm_quat),
            maxForce=PALM_MAX_FORCE,
        )
        p.setJointMotorControlArray(self.hand_id, self.joints, pybullet.TORQUE_CONTROL, forces=tau.tolist())
        com = p.getBasePositionAndOrientation(self.obj_id)[0]
        p.applyExternalForce(self.obj_id, -1, self.weight, com, pybullet.WORLD_FRAME)
        p.stepSimulation()

    def body_poses(self) -> np.ndarray:
        """(17, 7) world position and quaternion (w, x, y, z) of every hand link's frame and the object's."""
        p = self.p
        pos, orn = p.getBasePositionAndOrientation(self.hand_id)  # palm: inertial frame = link frame
        rows = [np.concatenate([pos, _wxyz(orn)])]
        for state in p.getLinkStates(self.hand_id, self._frame_links):
            rows.append(np.concatenate([state[4], _wxyz(state[5])]))
        rows.append(np.concatenate(self.object_pose()))
        return np.array(rows)

    # -- contacts ----------------------------------------------------------------------------------------------
    def contact_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Touching hand-object contacts: link indices (n,), points on the object's surface (n, 3) and outward
        object normals (n, 3), world frame."""
        links, points, normals = [], [], []
        for c in self.p.getContactPoints(bodyA=self.hand_id, bodyB=self.obj_id):
            if c[8] <= TOUCH_DISTANCE:
                links.append(self.link_index[c[3]])
                points.append(c[6])
                normals.append(c[7])
        return (
            np.array(links, dtype=np.int64),
            np.array(points, float).reshape(-1, 3),
            np.array(normals, float).reshape(-1, 3),
        )

    def touching(self) -> list[int]:
        """Indices (into the hand's link list) of hand links touching the object."""
        return sorted(set(self.contact_points()[0].tolist()))

    def check_start(self) -> None:
        """Refuse a start with a hand link inside the object or the table (see the grasp protocol's rules)."""
        for other, what in ((self.obj_id, "the object"), (self.statics[0], "the table")):
            depth = max((-c[8] for c in self.p.getContactPoints(bodyA=self.hand_id, bodyB=other)), default=0.0)
            if depth > START_PENETRATION_TOLERANCE:
                raise InvalidRollout(
                    f"the hand starts {depth * 1000:.1f} mm inside {what} (at the pre-grasp "
                    "pose): a rollout must start with the hand outside it"
                )

    def check_divergence(self, step: int) -> None:
        p = self.p
        state = [
            *p.getBasePositionAndOrientation(self.obj_id),
            *p.getBaseVelocity(self.obj_id),
            *p.getBasePositionAndOrientation(self.hand_id),
            *p.getBaseVelocity(self.hand_id),
        ]
        finger = self.finger_state()
        if not (all(np.all(np.isfinite(v)) for v in state) and np.all(np.isfinite(finger))):
            raise InvalidRollout(f"PyBullet state became non-finite by step {step}: the simulation diverged")
        if np.max(np.abs(state[0])) > WORKSPACE_RADIUS:
            raise InvalidRollout(
                f"the object left the workspace (|position| > {WORKSPACE_RADIUS:g} m) by step "
                f"{step}: the simulation exploded"
            )
