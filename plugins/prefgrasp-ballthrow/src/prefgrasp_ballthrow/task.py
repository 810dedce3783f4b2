"""The ball-throwing task (thesis §4.1): contexts, options, outcomes and the true reward.

Global context: the goal's x, s ~ U(2, 10); the local context is the goal itself (d_s = 1, the "context is the same
across all options" special case of the thesis). Options: throw from the left (0) or the right (1) base.
omega in R^6: joint angles and velocities at release. Outcome o = [distance to goal, release speed v0].
Physics and reward constants: :mod:`prefgrasp_ballthrow.physics`.

Correct option (evaluation only): the option whose best reachable reward (:mod:`prefgrasp_ballthrow.optimum`) is
higher; where the two differ by less than ``tie_tolerance`` both count as correct. The optimum search is a lower
bound accurate to at worst 0.014 (its module docstring), so a smaller difference does not say which option is
better: of the 25 test goals this concerns s = 6.32 (best rewards 1.200 and 1.192), the next smallest difference is
0.53. ``tie_tolerance = 0`` gives the strict argmax.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydantic import Field

from prefgrasp_core.config import StrictModel
from prefgrasp_core.interfaces import GlobalContext, LocalContext, Rollout, Simulator, Task, Trajectory

from . import optimum, physics

__all__ = ["BallThrowConfig", "BallThrowSimulator", "BallThrowTask"]


class BallThrowConfig(StrictModel):
    init_speed: float = Field(10.0, gt=0, le=18.0, description="tip speed (m/s) of the initial policies' mean throw")
    init_angle_std: float = Field(0.25, gt=0, description="std (rad) of the initial policies' joint angles")
    init_velocity_std: float = Field(1.5, gt=0, description="std (rad/s) of the initial policies' joint velocities")
    cache_dir: str | None = Field(None, description="where best reachable rewards are cached")
    tie_tolerance: float = Field(
        0.02,
        ge=0,
        description="options whose best reachable rewards differ by less "
        "count as equally correct (the optimum is accurate to "
        "0.014)",
    )


class BallThrowSimulator(Simulator):
    """Executes a throw: ``setup = (option, goal_x)``."""

    name = "ballthrow-analytic"

    def __init__(self, config=None):
        self.config = config

    def _execute(self, setup, omega, *, record, seed) -> Trajectory:
        option, goal_x = setup
        th = physics.throw(int(option), omega, goal_x=goal_x)
        traj = Trajectory(
            release_pos=th.release_pos,
            release_vel=th.release_vel,
            speed=th.speed,
            angle=th.angle,
            hit=th.hit,
            t_hit=th.t_hit,
            distance=th.distance,
        )
        if record:
            traj.frames = th.path(60)
        return traj


class BallThrowTask(Task):
    name = "ballthrow"
    option_names = physics.OPTION_NAMES
    context_dim = 1
    param_dim = 6
    outcome_dim = 2
    outcome_names = ("distance", "speed")
    outcome_units = ("m", "m/s")

    def __init__(self, config: BallThrowConfig | None = None, registry=None):
        self.config = config or BallThrowConfig()
        self.simulator = BallThrowSimulator()
        self._best: dict[float, np.ndarray] = {}

    @staticmethod
    def _context(s: float) -> GlobalContext:
        return GlobalContext(key=f"s={s:.6f}", features=np.array([s], dtype=float))

    def sample_global_context(self, rng):
        lo, hi = physics.CONTEXT_RANGE
        return self._context(float(rng.uniform(lo, hi)))

    def evaluation_contexts(self, n, rng):
        """n evenly spaced goals (cell midpoints of [2, 10]): every part of the range, the crossing included, is
        tested equally often, rather than whatever a random draw happens to cluster (``rng`` is not used)."""
        lo, hi = physics.CONTEXT_RANGE
        return [self._context(float(s)) for s in lo + (hi - lo) * (np.arange(n) + 0.5) / n]

    def candidates(self, context, option, n, rng):
        return [LocalContext(s=context.features.copy())]

    def initial_policy(self, option):
        """A 45-degree throw at ``init_speed``: the straight arm tilted back, all joints turning together."""
        c = self.config
        w = c.init_speed / 1.2  # straight arm, qdot = [w, w, w]: tip speed = (0.2 + 0.4 + 0.6) w
        if option == 0:
            mean = np.array([3 * math.pi / 4, 0.0, 0.0, -w, -w, -w])
        else:
            mean = np.array([math.pi / 4, 0.0, 0.0, w, w, w])
        std = np.array([c.init_angle_std] * 3 + [c.init_velocity_std] * 3)
        return mean, np.diag(std**2)

    def initial_contexts(self, option, n, rng, options: Sequence[int]):
        """Each learned option gets an equal share of [2, 10], in the order of ``options`` (K = 1: all of it)."""
        lo, hi = physics.CONTEXT_RANGE
        j, m = list(options).index(option), len(options)
        a, b = lo + (hi - lo) * j / m, lo + (hi - lo) * (j + 1) / m
        return [self._context(float(s)) for s in rng.uniform(a, b, size=n)]

    def _execute(self, index, context, local, option, omega, *, phase, record, seed):
        traj = self.simulator.execute((option, float(local.s[0])), omega, record=record, seed=seed)
        outcome = np.array([float(traj["distance"]), float(traj["speed"])])
        return Rollout(
            index=index,
            option=option,
            context=context,
            local=local,
            omega=omega,
            outcome=outcome,
            phase=phase,
            info={"hit": np.asarray(traj["hit"]).tolist()},
            frames=traj.frames,
        )

    def context_words(self, context) -> str:
        return f"goal at x = {float(context.features[0]):.2f} m"

    def rollout_summary(self, rollout) -> list[str]:
        if not rollout.valid:
            return ["not executed"]
        return [
            f"the ball lands {float(rollout.outcome[0]):.2f} m from the goal",
            f"released at {float(rollout.outcome[1]):.1f} m/s",
        ]

    def true_reward(self, rollout) -> float:
        return float(physics.true_reward(rollout.outcome[0], rollout.outcome[1]))

    def correct_options(self, context) -> set[int]:
        """Options within ``tie_tolerance`` of the best reachable reward at ``context`` (see the module docstring)."""
        best = np.asarray(self.best_rewards(context), dtype=float)
        top = float(np.max(best))
        return {int(k) for k in np.flatnonzero(best >= top - self.config.tie_tolerance)} | {int(np.argmax(best))}

    def best_rewards(self, context):
        s = float(context.features[0])
        if s not in self._best:
            self._best[s] = optimum.best_rewards(np.array([s]), cache_dir=self.config.cache_dir)[0]
        return self._best[s]
