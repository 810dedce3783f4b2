"""Physics of the ball-throwing toy task (thesis §4.1.1, Eqs. 4.1–4.5), as pure functions.

Setting
-------
A planar arm with three revolute joints and links ``l1 = l2 = l3 = 0.2 m`` is mounted at
``p_base = [-4, 0]`` (option 0, "left") or ``[16, 0]`` (option 1, "right").  The motion
parameters are ``ω = [q1, q2, q3, q̇1, q̇2, q̇3]``: joint angles and joint velocities at ball
release.  The absolute angle of link ``i`` is ``θ_i = q1 + … + qi``, measured from +x, so

    p0 = p_base + Σ_i l_i [cos θ_i, sin θ_i]                    (forward kinematics)
    v0 = Σ_i l_i θ̇_i [−sin θ_i, cos θ_i] = J(q) q̇,  θ̇_i = q̇1 + … + q̇i.

After release the ball flies under gravity only (Eq. 4.1)

    p(t) = [x0 + v_x t,  y0 + v_y t − g t² / 2],   g = 9.81 m/s²,

until it first meets the ground ``y = h(x)`` for ``t > 0``.  The throwing angle and speed are
``β = atan2(v_y, v_x)`` (Eq. 4.3, with the quadrant-aware arctangent so that throws to the left
get ``β ∈ (π/2, π]``) and ``v0 = ‖v0‖`` (Eq. 4.4).  The goal of context ``s ∈ [2, 10]`` is
``p_goal = [s, h(s)]`` and the outcome is ``o = [‖p_goal − p_hit‖, v0]``.

Landscape
---------
``h(x) = −1 + Σ_k a_k exp(−(x − μ_k)² / (2 σ_k²))`` with the five hills of ``HILLS``:

* a hill at x = 2.3 (top 0.50 m; ``h(2.6) ≈ 0.44`` like the goal in the thesis's Fig. 4.1);
* a low shoulder at x = 4.6 (a plateau ≈ −0.27 m over x ≈ 3.8–4.6) and a valley at x ≈ 5.5;
* the highest, steep hill at x = 7.0 (top 1.0 m), which shields the goals behind it: for
  s ≈ 6.0–6.5 (right arm) and s ≈ 7.5–8.0 (left arm) clearing it costs so much energy that
  the best throw lands 1.5–2.3 m short, in front of the hill;
* a gentle hill at x = 10.0 (top −0.1 m) and a narrow one at x = 12.6 (top 0.11 m) between
  the right arm and the goals, which blocks flat throws of the right arm.

Far from the hills the ground is flat at ``y = −1`` (``LANDSCAPE_FLOOR``, also a strict lower
bound because all hills are positive), i.e. both arms stand on 1 m pedestals and can never
reach into the ground (reach 0.6 m).  The hills are not mirror-symmetric about x = 6, so the
context where both options are equally good is not 6: it is ≈ 6.32 (see ``optimum``).

Reward and its constants (Eq. 4.5)
----------------------------------
``R = −‖p_goal − p_hit‖ − κ · ½ m v0² + c`` with ``m = MASS = 4 kg``.  The thesis gives neither
the scale of the energy term nor ``c``; in joules the energy would swamp the distance
(≈ 130 J for a 7 m throw), so an energy scale ``κ = ENERGY_SCALE`` is introduced (a deviation
from the thesis, which writes the bare ``½ m v0²``).

Choice of κ.  Near the optimum the ball is thrown at ≈ 45°, where the range grows as
``d range / d(v0²) ≈ 1/g``, while the energy term costs ``κ m / 2`` per unit ``v0²``.  If
``κ m / 2 > 1/g ≈ 0.102`` a longer throw never pays: with ``κ = 1/16`` (``κ m / 2 = 0.125``)
the best "throw" is a ≈ 2 m lob off the pedestal that lands 4–12 m from the goal.  We take
``κ = 1/32``, so ``R = −dist − v0²/16 + c``: reaching the goal pays (``g κ m / 2 ≈ 0.61 < 1``),
and the best throw is usually the cheapest throw that clears the hills and lands on the goal,
costing ≈ 0.61 · (distance + rise); behind a steep hill, landing short in front of it can be
better.  An outcome model therefore has to learn both that the distance matters (1 per metre)
and that speed is expensive (quadratically) — neither can be maximised in isolation.

Choice of c.  With κ = 1/32 the best reward of the better option over s ∈ [2, 10] is
``c − 6.3`` (at the crossing context ≈ 6.32) to ``c − 3.4`` (at s = 10).  ``c = C = 7.5`` puts
these between ≈ 1.2 and ≈ 4.1 (context average ≈ 2.8), the order of the thesis's Figs. 4.3 and
4.6, where learned policies converge to average rewards of ≈ 1.9–2.05.

Motion parameter bounds (``PARAM_BOUNDS``, not given in the thesis)
------------------------------------------------------------------
``q1 ∈ [0, π]`` (the first link points into the upper half plane), ``q2, q3 ∈ [−π/2, π/2]``,
``q̇1, q̇2, q̇3 ∈ [−15, 15] rad/s``.  The fastest tip speed is 18 m/s (straight arm, all joints
at 15 rad/s); the longest useful throw (14 m over the hills) needs ≈ 12 m/s, and the best
throws typically run two joints at their velocity limit.  The same bounds serve both options
(``q1 ∈ [0, π]`` lets either arm lean towards or away from its goal).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from prefgrasp_core.errors import BackendError, InvalidData

__all__ = [
    "LINK_LENGTHS",
    "BASES",
    "OPTION_NAMES",
    "G",
    "MASS",
    "ENERGY_SCALE",
    "C",
    "CONTEXT_RANGE",
    "PARAM_BOUNDS",
    "HILLS",
    "LANDSCAPE_FLOOR",
    "landscape",
    "check_option",
    "forward_kinematics",
    "jacobian",
    "tip_velocity",
    "release_state",
    "first_contact_time",
    "Throw",
    "throw",
    "outcome",
    "true_reward",
]

LINK_LENGTHS: tuple[float, float, float] = (0.2, 0.2, 0.2)
BASES: tuple[tuple[float, float], tuple[float, float]] = ((-4.0, 0.0), (16.0, 0.0))
OPTION_NAMES: tuple[str, str] = ("left", "right")
G = 9.81
MASS = 4.0
ENERGY_SCALE = 1.0 / 32.0
C = 7.5
CONTEXT_RANGE: tuple[float, float] = (2.0, 10.0)

_HALF_PI = 0.5 * math.pi
PARAM_BOUNDS = np.array(
    [
        [0.0, math.pi],
        [-_HALF_PI, _HALF_PI],
        [-_HALF_PI, _HALF_PI],
        [-15.0, 15.0],
        [-15.0, 15.0],
        [-15.0, 15.0],
    ]
)
PARAM_BOUNDS.setflags(write=False)

LANDSCAPE_FLOOR = -1.0
# (amplitude a_k [m], centre μ_k [m], width σ_k [m]) of each Gaussian hill.
HILLS: tuple[tuple[float, float, float], ...] = (
    (1.5, 2.3, 1.0),
    (0.6, 4.6, 0.6),
    (2.0, 7.0, 0.7),
    (0.9, 10.0, 0.9),
    (1.1, 12.6, 0.5),
)

_LINKS = np.asarray(LINK_LENGTHS)
_BASES = np.asarray(BASES)
_HILL_A = np.array([hill[0] for hill in HILLS])
_HILL_MU = np.array([hill[1] for hill in HILLS])
_HILL_INV2S2 = np.array([0.5 / hill[2] ** 2 for hill in HILLS])
_HILL_TERMS = tuple((float(a), float(mu), 0.5 / s**2) for a, mu, s in HILLS)

# Horizontal spacing of the coarse search grid for the first ground contact: much finer than
# the narrowest hill (σ = 0.5 m, curvature ≤ 4.4 /m), so a crossing can only be missed if the
# ball clips a hilltop by less than a millimetre (depth ≤ curvature · dx² / 8).
_GRID_DX = 0.04
_GRID_MIN_POINTS = 64
_GRID_MAX_POINTS = 4096
_MAX_HORIZON = 1.0e4


def landscape(x):
    """Ground height ``h(x) = −1 + Σ_k a_k exp(−(x − μ_k)² / (2 σ_k²))`` (hills in ``HILLS``).

    ``x`` is a float or an array of any shape; the result has the same shape (a float for a
    float).  Smooth, deterministic, defined for all x and bounded below by ``LANDSCAPE_FLOOR``.
    """
    if isinstance(x, float) or np.ndim(x) == 0:
        xf = float(x)
        height = LANDSCAPE_FLOOR
        for a, mu, k in _HILL_TERMS:
            d = xf - mu
            height += a * math.exp(-k * d * d)
        return height
    arr = np.asarray(x, dtype=float)
    d = arr[..., None] - _HILL_MU
    return LANDSCAPE_FLOOR + np.exp(-(d * d) * _HILL_INV2S2) @ _HILL_A


def check_option(option) -> int:
    """``option`` as an int, after checking it is 0 (left) or 1 (right)."""
    if isinstance(option, bool) or not isinstance(option, (int, np.integer)):
        raise InvalidData(f"option must be the integer 0 ({OPTION_NAMES[0]}) or 1 ({OPTION_NAMES[1]}), got {option!r}")
    if option not in (0, 1):
        raise InvalidData(f"option must be 0 ({OPTION_NAMES[0]}) or 1 ({OPTION_NAMES[1]}), got {option}")
    return int(option)


def _finite_array(x, last_dim: int, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != last_dim:
        raise InvalidData(f"{name} must have shape (..., {last_dim}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidData(f"{name} contains NaN or infinite values: {arr!r}; pass finite numbers")
    return arr


def _absolute_angles(q: np.ndarray) -> np.ndarray:
    return np.cumsum(q, axis=-1)


def forward_kinematics(option: int, q) -> np.ndarray:
    """End-effector position ``p = p_base + Σ_i l_i [cos θ_i, sin θ_i]``, ``θ_i = q1 + … + qi``.

    ``q``: joint angles, shape ``(3,)`` or ``(n, 3)``; returns shape ``(2,)`` or ``(n, 2)``.
    """
    option = check_option(option)
    theta = _absolute_angles(_finite_array(q, 3, "q"))
    offset = np.stack([np.cos(theta) @ _LINKS, np.sin(theta) @ _LINKS], axis=-1)
    return _BASES[option] + offset


def jacobian(q) -> np.ndarray:
    """Jacobian ``J = ∂p/∂q`` of the tip position, shape ``(2, 3)`` (or ``(n, 2, 3)``).

    Column ``j`` is ``Σ_{i≥j} l_i [−sin θ_i, cos θ_i]``; it does not depend on the base.
    """
    theta = _absolute_angles(_finite_array(q, 3, "q"))
    terms_x = -np.sin(theta) * _LINKS
    terms_y = np.cos(theta) * _LINKS
    # reverse cumulative sums: column j collects links j..3
    cols_x = np.flip(np.cumsum(np.flip(terms_x, -1), -1), -1)
    cols_y = np.flip(np.cumsum(np.flip(terms_y, -1), -1), -1)
    return np.stack([cols_x, cols_y], axis=-2)


def tip_velocity(option: int, q, qdot) -> np.ndarray:
    """End-effector velocity ``v = J(q) q̇``, shape ``(2,)`` (or ``(n, 2)`` for batched input).

    ``option`` is validated for a uniform signature; the velocity does not depend on the base.
    """
    check_option(option)
    qdot = _finite_array(qdot, 3, "qdot")
    return np.einsum("...ij,...j->...i", jacobian(q), qdot)


def release_state(option: int, omega) -> tuple[np.ndarray, np.ndarray]:
    """Tip position ``p0`` and velocity ``v0 = J(q) q̇`` (both (2,)) for ``omega = [q, q̇]`` (6,).

    Scalar fast path of ``forward_kinematics``/``tip_velocity`` (no validation; ``throw`` and the
    optimiser call it many times).
    """
    q1, q2, q3, d1, d2, d3 = (float(w) for w in omega)
    l1, l2, l3 = LINK_LENGTHS
    t1, t2, t3 = q1, q1 + q2, q1 + q2 + q3
    w1, w2, w3 = d1, d1 + d2, d1 + d2 + d3
    c1, c2, c3 = math.cos(t1), math.cos(t2), math.cos(t3)
    s1, s2, s3 = math.sin(t1), math.sin(t2), math.sin(t3)
    bx, by = BASES[option]
    p0 = np.array([bx + l1 * c1 + l2 * c2 + l3 * c3, by + l1 * s1 + l2 * s2 + l3 * s3])
    v0 = np.array(
        [
            -(l1 * w1 * s1 + l2 * w2 * s2 + l3 * w3 * s3),
            l1 * w1 * c1 + l2 * w2 * c2 + l3 * w3 * c3,
        ]
    )
    return p0, v0


@dataclass(frozen=True, eq=False)
class Throw:
    """One simulated throw.

    ``release_pos``/``release_vel`` (2,) are ``p0`` and ``v0`` at release; ``speed = ‖v0‖``
    (Eq. 4.4), ``angle = β = atan2(v_y, v_x)`` (Eq. 4.3); ``hit`` (2,) is the first ground
    contact at time ``t_hit ≥ 0`` (``0`` if released below the ground); ``goal`` (2,) and
    ``distance = ‖goal − hit‖`` are ``None`` when no goal was given.
    """

    release_pos: np.ndarray
    release_vel: np.ndarray
    speed: float
    angle: float
    hit: np.ndarray
    t_hit: float
    goal: np.ndarray | None = None
    distance: float | None = None

    def path(self, n: int = 60) -> np.ndarray:
        """Ball positions at ``n`` equally spaced times in ``[0, t_hit]`` (Eq. 4.1), ``(n, 2)``."""
        if n < 2:
            raise InvalidData(f"path needs at least 2 points, got n={n}")
        t = np.linspace(0.0, self.t_hit, n)
        return _ballistic(self.release_pos, self.release_vel, t)


def _ballistic(p0: np.ndarray, v0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Eq. 4.1 at times ``t`` (m,): returns ``(m, 2)``."""
    x = p0[0] + v0[0] * t
    y = p0[1] + v0[1] * t - 0.5 * G * t * t
    return np.stack([x, y], axis=-1)


def _fall_time(y0: float, vy: float, depth: float) -> float:
    """Time ``t > 0`` at which ``y0 + vy t − g t²/2 = y0 − depth`` (depth > 0)."""
    return (vy + math.sqrt(vy * vy + 2.0 * G * depth)) / G


def first_contact_time(p0, v0, ground: Callable | None = None) -> float:
    """Smallest ``t ≥ 0`` with ``y(t) = h(x(t))`` on the parabola (Eq. 4.1) from ``p0``, ``v0``.

    ``0`` if the release is below the ground (or on it and moving into it).  Otherwise a grid in
    time, one point per ≈ 4 cm of horizontal travel, brackets the first sign change of
    ``y(t) − h(x(t))`` and Brent's method refines it to ≈ 1e-13 s.  ``ground`` defaults to
    ``landscape``; a replacement must accept floats and arrays and be bounded below.
    """
    floor = LANDSCAPE_FLOOR if ground is None else None
    ground = landscape if ground is None else ground
    x0, y0 = float(p0[0]), float(p0[1])
    vx, vy = float(v0[0]), float(v0[1])

    def gap(t: float) -> float:
        return y0 + vy * t - 0.5 * G * t * t - float(ground(x0 + vx * t))

    gap0 = gap(0.0)
    if gap0 < 0.0:
        return 0.0
    if gap0 == 0.0:
        step = 1e-6
        slope = (float(ground(x0 + step)) - float(ground(x0 - step))) / (2 * step)
        if vy - slope * vx <= 0.0:  # on the ground and moving into it
            return 0.0

    if floor is not None:
        horizon = _fall_time(y0, vy, max(y0 - floor, 0.0) + 1e-3)
    else:
        horizon = _fall_time(y0, vy, 1.0 + max(y0 - float(ground(x0)), 0.0))
    t_start = 0.0
    while t_start < _MAX_HORIZON:
        n = int(abs(vx) * (horizon - t_start) / _GRID_DX)
        n = min(max(n, _GRID_MIN_POINTS), _GRID_MAX_POINTS)
        t = np.linspace(t_start, horizon, n)
        gaps = y0 + (vy - 0.5 * G * t) * t - np.asarray(ground(x0 + vx * t), dtype=float)
        below = np.flatnonzero(gaps[1:] <= 0.0)
        if below.size:
            i = int(below[0]) + 1
            lo, hi = float(t[i - 1]), float(t[i])
            gap_lo, gap_hi = gap(lo), gap(hi)
            if gap_lo <= 0.0 and lo > 0.0:
                return lo  # the grid's gap was positive there: a contact at rounding level
            if gap_lo <= 0.0:
                # the release touches the ground while moving out of it: halve towards 0
                # until the ball is strictly above the ground again
                for _ in range(60):
                    mid = 0.5 * hi
                    gap_mid = gap(mid)
                    if gap_mid > 0.0:
                        lo = mid
                        break
                    hi, gap_hi = mid, gap_mid
                else:
                    return 0.0
            if gap_hi >= 0.0:
                return hi  # zero, or positive only by rounding (the grid found it ≤ 0)
            return brentq(gap, lo, hi, xtol=1e-13, rtol=4 * np.finfo(float).eps)
        t_start, horizon = horizon, 2.0 * horizon
    raise BackendError(
        f"the ball released at {(x0, y0)} with velocity {(vx, vy)} did not reach the ground "
        f"within {_MAX_HORIZON} s; the ground function must be bounded below"
    )


def throw(
    option: int,
    omega,
    goal_x: float | None = None,
    ground: Callable | None = None,
) -> Throw:
    """Simulate a throw with motion parameters ``omega = [q (3), q̇ (3)]`` (Eqs. 4.1, 4.3, 4.4).

    The release state is the tip's position and velocity; the hit point is the first
    intersection of the parabola with the ground for ``t > 0`` (a grid in time every ≈ 4 cm of
    horizontal travel, then Brent's method on ``y(t) − h(x(t))``).  A release below the ground
    hits immediately at the release point.  ``ground`` replaces ``landscape`` (for tests); it
    must accept floats and arrays and be bounded below.  ``goal_x`` (the context ``s``) adds
    ``goal = [s, h(s)]`` and ``distance``.
    """
    option = check_option(option)
    omega = _finite_array(omega, 6, "omega")
    if omega.shape != (6,):
        raise InvalidData(f"omega must have shape (6,), got {omega.shape}")
    p0, v0 = release_state(option, omega)
    ground_fn = landscape if ground is None else ground
    t_hit = first_contact_time(p0, v0, ground)
    hit = _ballistic(p0, v0, np.array([t_hit]))[0]

    goal = distance = None
    if goal_x is not None:
        gx = float(goal_x)
        if not math.isfinite(gx):
            raise InvalidData(f"goal_x must be finite, got {goal_x!r}")
        goal = np.array([gx, float(ground_fn(gx))])
        distance = float(math.hypot(goal[0] - hit[0], goal[1] - hit[1]))
        goal.setflags(write=False)
    for arr in (p0, v0, hit):
        arr.setflags(write=False)
    return Throw(
        release_pos=p0,
        release_vel=v0,
        speed=float(math.hypot(v0[0], v0[1])),
        angle=float(math.atan2(v0[1], v0[0])),
        hit=hit,
        t_hit=float(t_hit),
        goal=goal,
        distance=distance,
    )


def outcome(th: Throw) -> np.ndarray:
    """Outcome ``o = [‖p_goal − p_hit‖, v0]`` of a throw made with a goal, shape ``(2,)``."""
    if th.distance is None:
        raise InvalidData("this throw has no goal, so no outcome; call throw(..., goal_x=s)")
    return np.array([th.distance, th.speed])


def true_reward(distance, speed):
    """Eq. 4.5 with the energy scale κ: ``R = −distance − κ · ½ · m · speed² + c``.

    With the module constants ``R = −distance − speed²/16 + 7.5``.  Accepts floats (returns a
    float) or arrays of equal shape (returns an array).  Negative or non-finite input is refused.
    """
    d = np.asarray(distance, dtype=float)
    v = np.asarray(speed, dtype=float)
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(v))):
        raise InvalidData(f"distance and speed must be finite, got {distance!r}, {speed!r}")
    if np.any(d < 0) or np.any(v < 0):
        raise InvalidData(f"distance and speed are norms and cannot be negative: {distance!r}, {speed!r}")
    r = -d - ENERGY_SCALE * 0.5 * MASS * v * v + C
    return float(r) if r.ndim == 0 else r
