"""MuJoCo grasp backend: compiles the neutral scene to MJCF and runs the grasp protocol deterministically.

One rollout: a fresh ``MjData`` of a (cached) compiled model; the palm and its kinematic target start at the
pre-grasp pose with the fingers in the type's pre-shape; every step the target follows
:class:`~prefgrasp_scene.grasp.GraspProtocol` and the finger position actuators get the protocol's joint
targets; fixed timestep (2 ms), ``implicitfast`` integrator, elliptic friction cones. MuJoCo has no randomness
here, so the seed changes nothing: equal inputs give bit-identical outputs.
The steps themselves are those of the shared runner :func:`prefgrasp_scene.stepping.run_protocol` (what is measured
when is the same as on PyBullet and SAPIEN); with ``render`` the images of the recorded frames come from its frame
callback.

Divergence: MuJoCo resets the state silently when accelerations become non-finite and only counts it in
``data.warning``; the backend reads those counters (and checks the state) and raises
:class:`~prefgrasp_core.errors.InvalidRollout` instead of reporting a plausible outcome.

Contacts are counted as :mod:`prefgrasp_scene.outcome` defines them: distinct hand bodies touching the object.
At the end of the squeeze the contact points themselves are reported too (:mod:`prefgrasp_scene.contacts`):
MuJoCo puts a contact midway between the two surfaces, with ``dist`` < 0 the penetration and the frame's normal
pointing from geom1 to geom2, so the point on the object's surface is ``pos - dist / 2 * n_out`` with ``n_out``
the normal turned to point out of the object. (They are the contacts of the last step, 2 ms before the object
pose read with them; the grasp is at rest by then.)

A start with the hand inside the object or the table (penetration beyond the protocol's tolerance right after
the initial ``mj_forward``) raises InvalidRollout (see :mod:`prefgrasp_scene.grasp`).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import mujoco
import numpy as np
from pydantic import Field

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import BackendError, InvalidRollout
from prefgrasp_core.interfaces import Simulator, Trajectory
from prefgrasp_scene.grasp import START_PENETRATION_TOLERANCE, GraspSetup, rollout_protocol
from prefgrasp_scene.hand import default_hand
from prefgrasp_scene.mjcf import TIMESTEP, scene_mjcf
from prefgrasp_scene.stepping import run_protocol

__all__ = ["MujocoConfig", "MujocoGraspSimulator"]

_DIVERGENCE_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQVEL", "mjWARN_BADQPOS")


class MujocoConfig(StrictModel):
    timestep: float = Field(TIMESTEP, gt=0, le=0.005, description="physics timestep (s)")
    record_every: int = Field(10, ge=1, description="steps between recorded frames when record=True")
    render: bool = Field(False, description="render off-screen images when recording (needs MUJOCO_GL=osmesa/egl)")
    width: int = Field(320, ge=16, le=1920)
    height: int = Field(240, ge=16, le=1080)
    cache_models: int = Field(8, ge=1, description="compiled scene models kept in memory")


class MujocoGraspSimulator(Simulator):
    """Grasp rollouts in MuJoCo. ``setup`` is a :class:`~prefgrasp_scene.grasp.GraspSetup`."""

    name = "mujoco"

    def __init__(self, config: MujocoConfig | dict | None = None):
        if isinstance(config, dict):
            config = MujocoConfig(**config)
        self.config = config or MujocoConfig()
        self.hand = default_hand()
        self._models: OrderedDict[tuple, Any] = OrderedDict()

    # -- model -------------------------------------------------------------------------------------------------
    def model_for(self, setup: GraspSetup):
        obj = setup.object
        # the entry keeps ``obj.shapes`` alive, so its id cannot be reused by another object while cached. The object
        # is compiled at the origin and placed through its free joint (see _execute): one model serves every pose,
        # which saves a compile (~0.1 s, a third of a rollout) per rollout when poses are drawn at random
        key = (obj.name, obj.mass, obj.friction, id(obj.shapes))
        if key in self._models:
            self._models.move_to_end(key)
            return self._models[key]
        xml = scene_mjcf(obj, self.hand, timestep=self.config.timestep)
        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as exc:
            raise BackendError(f"MuJoCo could not compile the scene of object {obj.name!r}: {exc}") from exc
        self._models[key] = _Compiled(model, self.hand, keep=obj.shapes)
        while len(self._models) > self.config.cache_models:
            self._models.popitem(last=False)
        return self._models[key]

    # -- rollout -----------------------------------------------------------------------------------------------
    def _execute(self, setup, omega, *, record, seed) -> Trajectory:
        pose, protocol = rollout_protocol(setup, omega, "mujoco")
        cm = self.model_for(setup)
        model, data = cm.model, mujoco.MjData(cm.model)
        data.qpos[cm.object_qadr : cm.object_qadr + 3] = setup.object_pos
        data.qpos[cm.object_qadr + 3 : cm.object_qadr + 7] = setup.object_quat()
        data.qpos[cm.palm_qadr : cm.palm_qadr + 3] = pose.pre
        data.qpos[cm.palm_qadr + 3 : cm.palm_qadr + 7] = pose.quat
        data.qpos[cm.finger_qadr] = protocol.fingers(0.0)
        data.mocap_pos[0], data.mocap_quat[0] = pose.pre, pose.quat
        data.ctrl[:] = protocol.fingers(0.0)
        mujoco.mj_forward(model, data)
        scene = _SteppedData(cm, data)
        camera = _Camera(model, data, setup, self.config) if record and self.config.render else None
        try:
            traj = run_protocol(
                scene,
                protocol,
                model.opt.timestep,
                body_names=self.hand.link_names,
                record=record,
                record_every=self.config.record_every,
                check_start_at=0,
                check_every=50,
                on_frame=camera.capture if camera is not None else None,
            )
        finally:
            if camera is not None:
                camera.close()
        if camera is not None and camera.images:
            traj.frames["images"] = np.stack(camera.images)
        return traj

    def close(self) -> None:
        self._models.clear()


class _Compiled:
    """A compiled scene with the indices a rollout needs."""

    def __init__(self, model, hand, keep=None):
        self.model = model
        self._keep = keep
        body = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
        self.palm_body = body("palm")
        self.object_body = body("object")
        self.hand_bodies = np.array([body(n) for n in hand.link_names])
        if np.any(self.hand_bodies < 0) or self.object_body < 0:
            raise BackendError("compiled scene lacks the hand or the object body")
        self.is_hand = np.zeros(model.nbody, bool)
        self.is_hand[self.hand_bodies] = True
        self.table_geoms = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("table", "floor")])
        self.palm_qadr = int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "palm_free")])
        self.object_qadr = int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object_free")])
        self.finger_qadr = np.array(
            [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in hand.joint_names]
        )
        self.frame_bodies = tuple(hand.link_names) + ("object",)
        self._frame_ids = np.concatenate([self.hand_bodies, [self.object_body]])
        self._warn_ids = [int(getattr(mujoco.mjtWarning, w)) for w in _DIVERGENCE_WARNINGS]

    def object_pose(self, data) -> tuple[np.ndarray, np.ndarray]:
        q = data.qpos[self.object_qadr : self.object_qadr + 7]
        quat = q[3:7] / np.linalg.norm(q[3:7])
        return q[:3].copy(), quat.copy()

    def touching(self, data) -> list[int]:
        """Indices (into the hand's link list) of hand links with at least one contact with the object."""
        n = data.ncon
        if n == 0:
            return []
        geoms = data.contact.geom[:n]
        bodies = self.model.geom_bodyid[geoms]
        links = set()
        for b1, b2 in bodies:
            if b1 == self.object_body and self.is_hand[b2]:
                links.add(int(b2))
            elif b2 == self.object_body and self.is_hand[b1]:
                links.add(int(b1))
        return sorted(int(np.flatnonzero(self.hand_bodies == b)[0]) for b in links)

    def contact_points(self, data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hand-object contacts: link indices (n,), points on the object's surface (n, 3) and outward object
        normals (n, 3), world frame."""
        links, points, normals = [], [], []
        for i in range(data.ncon):
            c = data.contact[i]
            b1, b2 = self.model.geom_bodyid[c.geom]
            if b1 == self.object_body and self.is_hand[b2]:
                hand_body, n_out = b2, c.frame[:3].copy()
            elif b2 == self.object_body and self.is_hand[b1]:
                hand_body, n_out = b1, -c.frame[:3]
            else:
                continue
            links.append(int(np.flatnonzero(self.hand_bodies == hand_body)[0]))
            points.append(c.pos - 0.5 * c.dist * n_out)
            normals.append(n_out)
        return (
            np.array(links, dtype=np.int64),
            np.array(points, float).reshape(-1, 3),
            np.array(normals, float).reshape(-1, 3),
        )

    def body_poses(self, data) -> np.ndarray:
        """(n_bodies, 7) world position and quaternion (w, x, y, z) of every hand link and the object."""
        return np.hstack([data.xpos[self._frame_ids], data.xquat[self._frame_ids]]).copy()

    def check_start(self, data) -> None:
        """Refuse a start with a hand link inside the object or the table (see the grasp protocol's rules)."""
        for i in range(data.ncon):
            c = data.contact[i]
            g1, g2 = c.geom
            b1, b2 = self.model.geom_bodyid[g1], self.model.geom_bodyid[g2]
            if not (self.is_hand[b1] or self.is_hand[b2]) or c.dist >= -START_PENETRATION_TOLERANCE:
                continue
            other_body, other_geom = (b2, g2) if self.is_hand[b1] else (b1, g1)
            if other_body == self.object_body or other_geom in self.table_geoms:
                what = "the object" if other_body == self.object_body else "the table"
                raise InvalidRollout(
                    f"the hand starts {-c.dist * 1000:.1f} mm inside {what} (at the pre-grasp "
                    "pose): a rollout must start with the hand outside it"
                )

    def check_divergence(self, data, step: int) -> None:
        counts = {w: int(data.warning[i].number) for w, i in zip(_DIVERGENCE_WARNINGS, self._warn_ids)}
        if any(counts.values()):
            raise InvalidRollout(
                f"MuJoCo diverged by step {step} and reset the state silently (warnings "
                f"{ {k: v for k, v in counts.items() if v} }): no outcome is reported"
            )
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            raise InvalidRollout(f"MuJoCo state became non-finite by step {step}")
        if np.max(np.abs(data.qpos[self.object_qadr : self.object_qadr + 3])) > 5.0:
            raise InvalidRollout(
                f"the object left the workspace (|position| > 5 m) by step {step}: the simulation exploded"
            )


class _SteppedData:
    """One rollout's ``MjData`` seen through the shared protocol runner's interface
    (:class:`prefgrasp_scene.stepping.SteppedScene`)."""

    def __init__(self, cm: _Compiled, data):
        self.cm, self.data = cm, data

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.cm.object_pose(self.data)

    def contact_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.cm.contact_points(self.data)

    def palm_pos(self) -> np.ndarray:
        return self.data.qpos[self.cm.palm_qadr : self.cm.palm_qadr + 3].copy()

    def body_poses(self) -> np.ndarray:
        mujoco.mj_kinematics(self.cm.model, self.data)  # xpos lags qpos by a step; mj_step recomputes it anyway
        return self.cm.body_poses(self.data)

    def touching(self) -> list[int]:
        return self.cm.touching(self.data)

    def check_start(self) -> None:
        self.cm.check_start(self.data)

    def check_divergence(self, step: int) -> None:
        self.cm.check_divergence(self.data, step)

    def advance(self, t: float, protocol) -> None:
        pos, quat = protocol.palm(t)
        self.data.mocap_pos[0], self.data.mocap_quat[0] = pos, quat
        self.data.ctrl[:] = protocol.fingers(t)
        mujoco.mj_step(self.cm.model, self.data)


class _Camera:
    """Off-screen images of the recorded frames (``render=True``): a fixed view of the object on the table."""

    def __init__(self, model, data, setup: GraspSetup, config: MujocoConfig):
        self.data = data
        self.renderer = mujoco.Renderer(model, config.height, config.width)
        self.camera = mujoco.MjvCamera()
        self.camera.lookat[:] = np.asarray(setup.object_pos) + [0.0, 0.0, 0.1]
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 0.7, 135.0, -25.0
        self.images: list[np.ndarray] = []

    def capture(self, step: int) -> None:
        self.renderer.update_scene(self.data, self.camera)
        self.images.append(self.renderer.render().copy())

    def close(self) -> None:
        self.renderer.close()
