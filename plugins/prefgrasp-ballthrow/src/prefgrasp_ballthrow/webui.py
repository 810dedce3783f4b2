"""The ball-throwing task's renderer for the web UI: the arm's swing to the release pose, then the ball's flight.

Supplied through the web UI's hook ``prefgrasp_webui_register_renderers`` (see :mod:`.plugin`); it follows the web
UI's renderer interface without importing the web UI: ``scene`` and ``rollout`` return numbers and numpy arrays,
which the web UI turns into JSON (rounded), and ``drawer_source`` is this package's ``drawers/ballthrow.js``.

The flight is the task's own recorded path — ``task.simulator.execute((option, goal_x), omega, record=True).frames``,
Eq. 4.1 sampled at 60 equal times in ``[0, t_hit]`` — re-simulated from the rollout's ``omega`` so that rollouts
replayed from an event log (which carry no frames) are drawn the same. The arm is drawn with its links from
``physics.LINK_LENGTHS`` at joint angles ``q(t) = q + q̇ (t − T_w)`` for ``t ∈ [0, T_w]``: a swing at the release's
constant joint velocities that ends in the release state ``(q, q̇)``. The task's parameters describe only the release,
so this wind-up is an illustration, not simulated arm dynamics; ``T_w`` is chosen so that the fastest link turns by
at most ``MAX_SWING`` radians (between ``MIN_WINDUP_S`` and ``MAX_WINDUP_S``).
"""

from __future__ import annotations

from importlib import resources
from typing import Any

import numpy as np

from . import physics

__all__ = ["BallThrowRenderer", "arm_points", "windup_duration"]

MAX_SWING = 1.2
MIN_WINDUP_S, MAX_WINDUP_S = 0.08, 0.35
WINDUP_FRAMES = 16
X_VIEW = (-5.5, 17.5)


def arm_points(option: int, q: np.ndarray) -> np.ndarray:
    """Base, both elbows and the tip of the planar 3-link arm: ``q`` (n, 3) -> (n, 4, 2).

    Point ``j`` is ``p_base + sum_{i<=j} l_i [cos theta_i, sin theta_i]`` with ``theta_i = q_1 + ... + q_i``; the last
    point is the end effector of ``physics.forward_kinematics``.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    theta = np.cumsum(q, axis=1)
    links = np.asarray(physics.LINK_LENGTHS)
    steps = np.stack([np.cos(theta) * links, np.sin(theta) * links], axis=-1)  # (n, 3, 2)
    base = np.broadcast_to(np.asarray(physics.BASES[option], dtype=float), (q.shape[0], 1, 2))
    return np.concatenate([base, base + np.cumsum(steps, axis=1)], axis=1)


def windup_duration(qdot: np.ndarray) -> float:
    """``T_w = clip(MAX_SWING / max_i |theta_dot_i|, MIN_WINDUP_S, MAX_WINDUP_S)``, theta_dot = cumsum(q_dot)."""
    fastest = float(np.max(np.abs(np.cumsum(np.asarray(qdot, dtype=float)))))
    if fastest <= 0.0:
        return MAX_WINDUP_S
    return float(np.clip(MAX_SWING / fastest, MIN_WINDUP_S, MAX_WINDUP_S))


class BallThrowRenderer:
    drawer = "ballthrow"
    question = "Which throw is better?"

    def scene(self, task) -> dict[str, Any]:
        x = np.linspace(*X_VIEW, 231)
        return {
            "ground": np.stack([x, physics.landscape(x)], axis=1),
            "bases": physics.BASES,
            "option_names": list(task.option_names),
            "goal_range": physics.CONTEXT_RANGE,
            "x_view": X_VIEW,
            "floor": physics.LANDSCAPE_FLOOR,
        }

    def rollout(self, task, rollout) -> dict[str, Any]:
        omega = np.asarray(rollout.omega, dtype=float)
        goal_x = float(rollout.local.s[0])
        traj = task.simulator.execute((rollout.option, goal_x), omega, record=True)
        ball = np.asarray(traj.frames, dtype=float)
        t_hit = float(traj["t_hit"])
        q, qdot = omega[:3], omega[3:]
        windup = windup_duration(qdot)
        arm_t = np.linspace(0.0, windup, WINDUP_FRAMES)
        arm = arm_points(rollout.option, q[None] + (arm_t - windup)[:, None] * qdot[None])
        return {
            "duration": windup + t_hit,
            "release_t": windup,
            "arm_t": arm_t,
            "arm": arm,
            "ball_t": windup + np.linspace(0.0, t_hit, ball.shape[0]),
            "ball": ball,
            "goal": [goal_x, physics.landscape(goal_x)],
            "hit": traj["hit"],
            "option": rollout.option,
            "distance": float(rollout.outcome[0]),
            "speed": float(rollout.outcome[1]),
        }

    def describe(self, task, rollout) -> list[str]:
        name = task.option_names[rollout.option]
        return [
            f"{name} arm · rollout {rollout.index}",
            f"goal at x = {float(rollout.local.s[0]):.2f} m",
            f"lands {float(rollout.outcome[0]):.2f} m from the goal",
            f"release speed {float(rollout.outcome[1]):.1f} m/s",
        ]

    def drawer_source(self) -> str:
        return resources.files("prefgrasp_ballthrow").joinpath("drawers", "ballthrow.js").read_text("utf-8")
