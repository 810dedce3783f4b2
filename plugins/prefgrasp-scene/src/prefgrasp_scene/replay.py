"""What a replay of a grasp needs, backend-neutral: compact recorded frames and the scene's meshes as glTF (GLB).

Frames: every backend records them with :func:`prefgrasp_scene.stepping.run_protocol` in one format — ``times`` (f,)
in s, ``bodies`` (the hand's links, then ``"object"``) and ``poses`` (f, n_bodies, 7) world position (m) and
quaternion (w, x, y, z) of each body's frame. :func:`compact_frames` keeps at most ``hz`` frames per second (and
always the last one, the end of the hold), as float32: about 25 Hz x 2.5 s x 17 bodies x 7 numbers = 30 kB per
rollout, small enough to keep with every rollout of a run a person watches.

Meshes: each hand link's shapes in the link's frame, the object's pieces in the object's frame and the table in the
world frame, exported by trimesh as binary glTF. A viewer places link ``bodies[j]`` at ``poses[i, j]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from prefgrasp_core.errors import InvalidData

from .hand import HandSpec, forward_kinematics
from .objects import ObjectSpec, Table
from .shapes import matrix_to_quat

__all__ = ["REPLAY_HZ", "compact_frames", "still_frames", "link_glb", "object_glb", "table_glb"]

REPLAY_HZ = 25.0


def compact_frames(frames: Any, hz: float = REPLAY_HZ) -> dict[str, Any]:
    """Recorded frames at most ``hz`` per second (the first and the last always kept), poses as float32.

    ``frames``: ``{"times": (f,), "bodies": [n names], "poses": (f, n, 7)}``; a malformed record raises InvalidData."""
    if not isinstance(frames, dict) or not {"times", "bodies", "poses"} <= set(frames):
        raise InvalidData("grasp frames must be a mapping with times, bodies and poses (see run_protocol)")
    times = np.asarray(frames["times"], float).reshape(-1)
    poses = np.asarray(frames["poses"], float)
    bodies = list(frames["bodies"])
    if poses.shape != (times.size, len(bodies), 7) or times.size == 0:
        raise InvalidData(f"grasp frames: poses {poses.shape} do not match {times.size} times x {len(bodies)} bodies")
    if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(times))):
        raise InvalidData("grasp frames contain NaN or inf")
    keep, last = [0], times[0]
    for i in range(1, times.size):
        if times[i] - last >= 1.0 / hz - 1e-4:  # float32 times of frames compacted before
            keep.append(i)
            last = times[i]
    if keep[-1] != times.size - 1:
        keep.append(times.size - 1)
    return {"times": times[keep].astype(np.float32), "bodies": bodies, "poses": poses[keep].astype(np.float32)}


def still_frames(hand: HandSpec, q, palm_pos, palm_quat, object_pos, object_quat) -> dict[str, Any]:
    """One frame of the hand at finger angles ``q`` and a palm pose beside the object at rest (a rollout that was
    not simulated: the hand would have started inside the object or the table)."""
    T = forward_kinematics(hand, q, palm_pos, palm_quat)
    rows = [np.concatenate([T[n][:3, 3], matrix_to_quat(T[n][:3, :3])]) for n in hand.link_names]
    rows.append(np.concatenate([np.asarray(object_pos, float), np.asarray(object_quat, float)]))
    return {"times": np.zeros(1, np.float32), "bodies": [*hand.link_names, "object"], "poses": np.stack(rows)[None]}


def _glb(meshes) -> bytes:
    import trimesh

    mesh = trimesh.util.concatenate(list(meshes))
    return bytes(trimesh.Scene(mesh).export(file_type="glb"))


def link_glb(hand: HandSpec, name: str) -> bytes:
    """Hand link ``name``'s shapes in its own frame, as GLB (unknown names raise InvalidData)."""
    if name not in hand.link_names:
        raise InvalidData(f"the hand has no link {name!r}; its links are {list(hand.link_names)}")
    return _glb(s.to_trimesh(sections=16) for s in hand.link(name).shapes)


def object_glb(obj: ObjectSpec) -> bytes:
    """The object's convex pieces in the object frame, as GLB."""
    return _glb(s.to_trimesh(sections=32) for s in obj.shapes)


def table_glb(table: Table) -> bytes:
    """The table top in the world frame, as GLB."""
    return _glb([table.shape().to_trimesh()])
