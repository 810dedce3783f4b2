"""Pictures of grasp rollouts for a person at the terminal, drawn off-screen on the CPU (MuJoCo with OSMesa).

MuJoCo picks its OpenGL platform when it is imported, and a run has imported it already (as its backend), so the
picture is drawn in a child process with ``MUJOCO_GL=osmesa``: ``python -m prefgrasp_grasping.picture SPEC OUT.png``
simulates the rollout again on MuJoCo with ``render=True`` — the same motion, MuJoCo is deterministic — and writes
three views side by side: the hand closed on the object (end of squeeze), half-way up (mid-lift) and held (end of
the hold). Only for runs on the MuJoCo backend (another engine's motion may differ); about 2 s per rollout.
"""

from __future__ import annotations

import ctypes.util
import importlib.util
import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np

__all__ = ["render_picture", "VIEW_SIZE"]

VIEW_SIZE = (320, 240)  # width, height of each of the three views (px)


def render_picture(task, rollout, path: Path, timeout_s: float = 120.0) -> tuple[Path | None, str]:
    """(``path`` with the picture of ``rollout``, "") — drawn unless it exists — or (None, why not)."""
    path = Path(path)
    if path.exists():
        return path, ""
    if not rollout.valid:
        return None, "the rollout was not simulated"
    if getattr(task.simulator, "name", "") != "mujoco":
        return None, f"pictures are drawn on MuJoCo; this run uses {getattr(task.simulator, 'name', '?')}"
    if ctypes.util.find_library("OSMesa") is None:
        return None, "libOSMesa is not installed (Debian: apt-get install libosmesa6)"
    if importlib.util.find_spec("prefgrasp_sim_mujoco") is None:
        return None, "the MuJoCo backend is not installed (pip install prefgrasp-sim-mujoco)"
    setup = task.setup_for(rollout.context, rollout.option)
    path.parent.mkdir(parents=True, exist_ok=True)
    setup_file = path.with_name(path.name + ".setup.pickle")  # the run's own object, whatever library it came from
    setup_file.write_bytes(pickle.dumps(setup))
    spec = {
        "setup_file": str(setup_file),
        "omega": [float(v) for v in task.world_omega(rollout.local, rollout.omega, rollout.context, rollout.option)],
        "simulator": dict(task.simulator.config.model_dump()),
    }
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    cmd = [sys.executable, "-m", "prefgrasp_grasping.picture", json.dumps(spec), str(path)]
    try:
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return None, f"drawing took more than {timeout_s:.0f} s"
    finally:
        setup_file.unlink(missing_ok=True)
    if res.returncode != 0 or not path.exists():
        last = (res.stderr.strip().splitlines() or ["no output"])[-1]
        return None, f"drawing failed: {last}"
    return path, ""


def _draw(spec: dict, out: Path) -> None:
    from matplotlib import image

    from prefgrasp_sim_mujoco.backend import MujocoConfig, MujocoGraspSimulator

    setup = pickle.loads(Path(spec["setup_file"]).read_bytes())  # written by render_picture in the parent
    config = dict(spec["simulator"], render=True, record_every=25, width=VIEW_SIZE[0], height=VIEW_SIZE[1])
    traj = MujocoGraspSimulator(MujocoConfig(**config)).execute(setup, np.asarray(spec["omega"]), record=True)
    times, images = np.asarray(traj.frames["times"]), traj.frames["images"]
    ends = setup.timings.phase_ends()
    at = (ends["squeeze"], 0.5 * (ends["squeeze"] + ends["lift"]), ends["hold"])
    strip = np.concatenate([images[int(np.argmin(np.abs(times - t)))] for t in at], axis=1)
    tmp = out.with_name(out.name + ".tmp.png")
    image.imsave(tmp, strip)
    os.replace(tmp, out)


if __name__ == "__main__":
    _draw(json.loads(sys.argv[1]), Path(sys.argv[2]))
