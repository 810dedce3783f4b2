"""The grasp protocol run step by step on a backend's scene, and the trajectory every backend reports.

A backend that steps its engine from Python builds one scene per rollout with the small interface of
:class:`SteppedScene` and calls :func:`run_protocol`; what is measured when (object poses at the end of ``settle``,
``squeeze`` and ``hold``, the contact points at the end of ``squeeze``, the touching links after ``hold``, recorded
frames) is then the same on every such backend by construction. The keys are those of
:data:`prefgrasp_scene.testing.grasp_checks.GRASP_TRAJECTORY_KEYS`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from prefgrasp_core.interfaces import Trajectory

from .contacts import compact_contacts
from .grasp import GraspProtocol

__all__ = ["SteppedScene", "run_protocol"]


class SteppedScene(Protocol):
    def object_pose(self) -> tuple[np.ndarray, np.ndarray]: ...  # object-frame origin (3,), quaternion (4,)
    def contact_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...  # links (n,), points, normals (n, 3)
    def palm_pos(self) -> np.ndarray: ...
    def body_poses(self) -> np.ndarray: ...  # (n_links + 1, 7): hand link frames, then the object
    def touching(self) -> Sequence[int]: ...  # hand links touching the object
    def check_start(self) -> None: ...  # raise InvalidRollout for a start inside the object or the table
    def check_divergence(self, step: int) -> None: ...  # raise InvalidRollout for a diverged state
    def advance(self, t: float, protocol: GraspProtocol) -> None: ...  # one step towards the targets at time t


def run_protocol(
    scene: SteppedScene,
    protocol: GraspProtocol,
    dt: float,
    *,
    body_names: Sequence[str],
    record: bool,
    record_every: int,
    check_start_at: int = 0,
    check_every: int = 50,
    on_frame: Callable[[int], None] | None = None,
) -> Trajectory:
    """Step ``scene`` through ``protocol`` with timestep ``dt`` (s) and report the trajectory.

    ``check_start_at``: the step before which the start is checked (an engine whose collision detection sees the
    initial poses only after its first step checks at step 1). Divergence is checked every ``check_every`` steps and
    at the end. Recorded frames (``record``) every ``record_every`` steps: ``times`` (f,), ``bodies`` (the hand's
    links, then "object"), ``poses`` (f, n_bodies, 7). ``on_frame(step)`` is called right after each recorded frame's
    poses are read (e.g. to render an image of the same state); it must not change the scene's state."""
    n_steps = int(round(protocol.duration / dt))
    marks = {name: int(round(t / dt)) for name, t in protocol.ends.items()}
    out: dict[str, Any] = {}
    frames: list[np.ndarray] = []
    for step in range(n_steps + 1):
        if step == check_start_at:
            scene.check_start()
        if step == marks["settle"]:
            out["object_pos_start"], out["object_quat_start"] = scene.object_pose()
        if step == marks["squeeze"]:
            out["object_pos_grasp"], out["object_quat_grasp"] = scene.object_pose()
            links, points, normals = scene.contact_points()
            out["contacts_grasp"] = len(set(np.asarray(links).tolist()))
            links, points, normals = compact_contacts(links, points, normals)
            out["contact_links_grasp"] = np.asarray(links).astype(np.int64)
            out["contact_points_grasp"], out["contact_normals_grasp"] = points, normals
            out["palm_pos_grasp"] = scene.palm_pos()
        if record and step % record_every == 0:
            frames.append(scene.body_poses())
            if on_frame is not None:
                on_frame(step)
        if step == n_steps:
            break
        scene.advance((step + 1) * dt, protocol)
        if step % check_every == 0:
            scene.check_divergence(step)
    scene.check_divergence(n_steps)
    out["object_pos_lift"], out["object_quat_lift"] = scene.object_pose()
    touching = list(scene.touching())
    out["contacts_lift"] = len(touching)
    out["palm_pos_lift"] = scene.palm_pos()
    out["lift_height"] = protocol.timings.lift_height
    out["touching_links_lift"] = np.array(touching, dtype=np.int64)
    traj = Trajectory(
        {k: (np.asarray(v, float) if not isinstance(v, (int, float, np.ndarray)) else v) for k, v in out.items()}
    )
    if record:
        traj.frames = {
            "times": np.arange(len(frames)) * record_every * dt,
            "bodies": list(body_names) + ["object"],
            "poses": np.stack(frames),
        }
    return traj
