"""The grasping task's renderer for the web UI: 3-D replays of the hand, the object and the table (three.js).

Supplied through the web UI's hook ``prefgrasp_webui_register_renderers`` (see :mod:`.plugin`) without importing the
web UI. ``prepare(task)`` asks the task to keep compact recorded frames with every rollout
(``GraspingTask.record_frames``), so the page replays what the backend simulated; a rollout without frames (replayed
from an event log on resume) is simulated again from its omega on the task's backend — MuJoCo, PyBullet and SAPIEN are
deterministic for equal inputs, so it is the same motion. A rollout that was not simulated (the hand would have started
inside the object or the table) is one still frame of the pre-shaped hand at its pre-grasp pose.

Frames (:func:`prefgrasp_scene.replay.compact_frames`): ``times`` (f,) s, ``bodies`` (hand links, then ``object``),
``poses`` (f, n_bodies, 7) position (m) and quaternion (w, x, y, z). Meshes are binary glTF, served by the web UI
from :meth:`GraspRenderer.asset`: ``link-<name>`` (a hand link in its frame), ``object-<name>`` (the object in its
frame) and ``table`` (world frame).
"""

from __future__ import annotations

import re
from collections import OrderedDict
from importlib import resources
from typing import Any

import numpy as np

from prefgrasp_scene.grasp import FINGER_TARGETS, GRASP_TYPES, parse_omega
from prefgrasp_scene.replay import compact_frames, link_glb, object_glb, still_frames, table_glb

from .words import grasp_summary

__all__ = ["GraspRenderer", "grasp_summary"]

_ASSET = re.compile(r"^(link|object)-([A-Za-z0-9_.-]+)$|^table$")
FRAME_CACHE = 128  # rollouts whose (re-simulated) frames are kept


class GraspRenderer:
    drawer = "grasping"
    question = "Which grasp is better?"

    def __init__(self):
        self._frames: OrderedDict[int, dict[str, Any]] = OrderedDict()
        self._assets: dict[str, bytes] = {}

    def prepare(self, task) -> None:
        """Called once by the web oracle before the run's first rollout."""
        task.record_frames = True

    def scene(self, task) -> dict[str, Any]:
        return {
            "links": list(task.hand.link_names),
            "table_top": float(task.table.top_z),
            "lift_height": float(task.timings.lift_height),
            "phases": task.timings.phase_ends(),
        }

    def frames_of(self, task, rollout) -> dict[str, Any]:
        """Compact frames of ``rollout``: its own, else simulated again (cached by rollout index)."""
        if rollout.frames is not None:
            return compact_frames(rollout.frames)
        if rollout.index in self._frames:
            self._frames.move_to_end(rollout.index)
            return self._frames[rollout.index]
        setup = task.setup_for(rollout.context, rollout.option)
        # what the hand executed (omega_frame)
        omega = task.world_omega(rollout.local, rollout.omega, rollout.context, rollout.option)
        if rollout.valid:
            frames = compact_frames(task.simulator.execute(setup, omega, record=True).frames)
        else:
            pose = parse_omega(omega)
            preshape = FINGER_TARGETS[GRASP_TYPES[rollout.option]][0]
            frames = still_frames(task.hand, preshape, pose.pre, pose.quat, setup.object_pos, setup.object_quat())
        self._frames[rollout.index] = frames
        while len(self._frames) > FRAME_CACHE:
            self._frames.popitem(last=False)
        return frames

    def rollout(self, task, rollout) -> dict[str, Any]:
        f = self.frames_of(task, rollout)
        poses = np.asarray(f["poses"], float)
        start_z = float(poses[0, -1, 2])
        return {
            "duration": float(f["times"][-1]),
            "times": f["times"],
            "bodies": f["bodies"],
            "poses": poses,
            "object": f"object-{rollout.context.key}",
            "object_start": poses[0, -1, :3],
            "lift_target_z": start_z + float(task.timings.lift_height),
            "valid": bool(rollout.valid),
            "lifted": bool((rollout.info or {}).get("lifted", False)),
        }

    def describe(self, task, rollout) -> list[str]:
        return grasp_summary(task, rollout)

    def asset(self, task, name: str) -> tuple[bytes, str] | None:
        """(GLB bytes, media type) of mesh ``name`` (see the module docstring), or None for an unknown name."""
        m = _ASSET.match(name)
        if m is None:
            return None
        if name not in self._assets:
            if name == "table":
                data = table_glb(task.table)
            elif m.group(1) == "link":
                if m.group(2) not in task.hand.link_names:
                    return None
                data = link_glb(task.hand, m.group(2))
            else:
                if m.group(2) not in task.library:
                    return None
                data = object_glb(task.library.get(m.group(2)))
            self._assets[name] = data
        return self._assets[name], "model/gltf-binary"

    def drawer_source(self) -> str:
        return resources.files("prefgrasp_grasping").joinpath("drawers", "grasping.js").read_text("utf-8")
