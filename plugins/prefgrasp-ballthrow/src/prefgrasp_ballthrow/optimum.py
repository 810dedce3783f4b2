"""The best true reward each option can reach at a context — for evaluation only.

Used to compute regret and the "correct option" (the option whose best throw is better, thesis
Fig. 4.3b).  The learner never sees these numbers.

Method (deterministic, no random numbers)
-----------------------------------------
Every throw lands somewhere, so a throw can be described by where it lands instead of by its
joint velocities: ``z = (q1, q2, q3, e, u)`` is the pose, an elevation ``e`` and an aim point
``a = [s − σ u, h(s − σ u)]`` on the ground ``u`` metres short of the goal (``σ = +1`` for the
left arm, ``−1`` for the right).  The release speed whose parabola (Eq. 4.2) passes through ``a``
is

    v² = g Δx² / (2 cos² e (Δx tan e − Δy)),   Δx = |a_x − x0|, Δy = a_y − y0,

and if the parabola stays above the ground before ``a``, the ball lands at ``a`` and

    R(z) = −‖p_goal − a‖ − κ m v² / 2 + c        (Eq. 4.5, in closed form).

The joint velocities are any ``q̇`` with ``J q̇ = v0`` inside the bounds (least-norm solution
plus a multiple of the null-space direction of the 2×3 Jacobian) or, if none exists, the one
violating the bounds least, clipped.  Aiming short matters: when a hill shields the goal,
landing in front of it can beat the steep, expensive throw over it.

1. Candidates: a grid of poses × elevations × aim offsets, scored with ``R(z)``; the best ones
   whose velocity is reachable and whose parabola clears the hills are kept, one per region.
2. Polish: Nelder–Mead on ``R(z)`` from each candidate.  Blocked parabolas (checked at 199
   points, with a 2 mm safety margin so that the simulation cannot clip a hilltop the check
   missed) and velocity lost to clipping ``q̇`` are penalised.
3. Each polished ``ω`` is simulated with ``physics.throw``; the best simulated one wins.

The reported reward is ``true_reward`` of ``physics.throw`` with the returned ``ω``: always
reachable, a lower bound on the optimum within ``PARAM_BOUNDS``.  Against a much heavier search
(8 starts, 10× the evaluations) it was on average 0.003 and at worst 0.014 lower over 34
option–context pairs; an independent random search in ``ω`` never beat it.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from prefgrasp_core.errors import InvalidData

from . import physics as ph

__all__ = ["best_throw", "best_rewards", "correct_option", "physics_fingerprint"]

# Bump when the search changes in a way that changes its results (invalidates caches).
_SOLVER_VERSION = 3
_CONTEXT_DECIMALS = 6
_CACHE_ENV = "PREFGRASP_CACHE_DIR"

_ELEVATION_RANGE = (math.radians(3.0), math.radians(87.0))
_SHORT_RANGE = (-1.0, 6.0)  # aim offsets u [m]; negative = beyond the goal
_ELEVATIONS = np.linspace(*_ELEVATION_RANGE, 22)
_SHORTS = np.linspace(*_SHORT_RANGE, 29)
_GRID_BLOCK_SAMPLES = np.linspace(0.0, 0.97, 32)  # coarse clearance check of the candidates
_BLOCK_SAMPLES = np.arange(1, 200) / 200.0  # fine clearance check while polishing
_CLEARANCE = 2e-3  # [m], ramps to 0 over the last _CLEARANCE_RAMP metres before the aim point
_CLEARANCE_RAMP = 0.2
_CHUNK = 512
_SORTED_HEAD = 4096
_N_KEPT = 3
_MAXFEV = 300
_RESIDUAL_PENALTY = 10.0  # per m/s of release velocity lost to the joint-velocity bounds
_BLOCKED_PENALTY = (1.0, 100.0)  # jump, and slope per metre of penetration
_ENERGY_PER_V2 = ph.ENERGY_SCALE * 0.5 * ph.MASS


def _pose_grid() -> np.ndarray:
    q1 = np.linspace(*ph.PARAM_BOUNDS[0], 9)
    q2 = np.linspace(*ph.PARAM_BOUNDS[1], 5)
    q3 = np.linspace(*ph.PARAM_BOUNDS[2], 5)
    return np.stack(np.meshgrid(q1, q2, q3, indexing="ij"), axis=-1).reshape(-1, 3)


_POSES = _pose_grid()
_POSE_JACOBIANS = ph.jacobian(_POSES)
_Z_LOWER = np.concatenate([ph.PARAM_BOUNDS[:3, 0], [_ELEVATION_RANGE[0], _SHORT_RANGE[0]]])
_Z_UPPER = np.concatenate([ph.PARAM_BOUNDS[:3, 1], [_ELEVATION_RANGE[1], _SHORT_RANGE[1]]])
_Z_SCALE = _Z_UPPER - _Z_LOWER
_Z_LO, _Z_HI = tuple(map(float, _Z_LOWER)), tuple(map(float, _Z_UPPER))
_QDOT_BOUND = float(ph.PARAM_BOUNDS[3, 1])
if not np.allclose(ph.PARAM_BOUNDS[3:], [[-_QDOT_BOUND, _QDOT_BOUND]] * 3):
    raise AssertionError("optimum assumes symmetric, equal joint-velocity bounds")


def _aim_speed_sq(x0, y0, ax, ay, elevation):
    """``v²`` of the parabola from ``(x0, y0)`` through ``(ax, ay)`` at ``elevation`` (Eq. 4.2
    solved for ``v0``); ``inf`` where no parabola at that elevation reaches the point."""
    dx = np.abs(ax - x0)
    denom = 2.0 * np.cos(elevation) ** 2 * (dx * np.tan(elevation) - (ay - y0))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(denom > 1e-12, ph.G * dx * dx / denom, np.inf)


def _least_norm_qdot(jac: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """``q̇ = Jᵀ (J Jᵀ)⁻¹ v`` for ``jac`` (..., 2, 3), ``vel`` (..., 2); NaN where J is singular."""
    jjt = jac @ np.swapaxes(jac, -1, -2)
    det = jjt[..., 0, 0] * jjt[..., 1, 1] - jjt[..., 0, 1] * jjt[..., 1, 0]
    adj = np.stack(
        [
            np.stack([jjt[..., 1, 1], -jjt[..., 0, 1]], axis=-1),
            np.stack([-jjt[..., 1, 0], jjt[..., 0, 0]], axis=-1),
        ],
        axis=-2,
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = adj / np.where(det > 1e-12, det, np.nan)[..., None, None]
    return np.einsum("...ji,...jk,...k->...i", jac, inv, vel)


def _reachable(jac: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """Whether some ``q̇`` within the bounds gives ``J q̇ = v``, for (N, 2, 3) and (N, 2) input."""
    base = _least_norm_qdot(jac, vel)  # (N, 3)
    null = np.cross(jac[:, 0, :], jac[:, 1, :])  # (N, 3), spans the null space of each J
    with np.errstate(divide="ignore", invalid="ignore"):
        r1, r2 = (-_QDOT_BOUND - base) / null, (_QDOT_BOUND - base) / null
    degenerate = np.abs(null) < 1e-12
    inside = np.abs(base) <= _QDOT_BOUND
    lo = np.where(degenerate, np.where(inside, -np.inf, np.inf), np.minimum(r1, r2))
    hi = np.where(degenerate, np.where(inside, np.inf, -np.inf), np.maximum(r1, r2))
    ok = np.max(lo, axis=1) <= np.min(hi, axis=1)
    return ok & np.all(np.isfinite(base), axis=1)


def _within_bounds(base, null) -> list[float]:
    """A joint velocity ``base + t·null`` inside the bounds if one exists, else the one with the
    smallest largest-violation, clipped to the bounds.

    With ``|q̇_i| ≤ b`` the feasible ``t`` form an interval; ``t = 0`` (the least-norm solution)
    is kept if it is feasible, else the interval's midpoint is used.
    """
    bound = _QDOT_BOUND
    t_lo, t_hi = -math.inf, math.inf
    for a_i, n_i in zip(base, null):
        if abs(n_i) < 1e-12:
            if abs(a_i) > bound:
                t_lo, t_hi = math.inf, -math.inf
            continue
        r1, r2 = (-bound - a_i) / n_i, (bound - a_i) / n_i
        t_lo, t_hi = max(t_lo, min(r1, r2)), min(t_hi, max(r1, r2))
    if t_lo <= t_hi:
        t = 0.0 if t_lo <= 0.0 <= t_hi else 0.5 * (t_lo + t_hi)
    else:
        # minimise max_i |a_i + t n_i|: the optimum is where two of the |·| lines cross
        options = [0.0]
        for i in range(3):
            for j in range(i + 1, 3):
                for sign in (1.0, -1.0):
                    den = null[i] - sign * null[j]
                    if abs(den) > 1e-12:
                        options.append((sign * base[j] - base[i]) / den)
        t = min(options, key=lambda c: max(abs(a + c * n) for a, n in zip(base, null)))
    return [min(max(a + t * n, -bound), bound) for a, n in zip(base, null)]


def _side(option: int) -> float:
    """``σ``: +1 if the arm throws towards +x (left base), −1 otherwise."""
    return 1.0 if ph.BASES[option][0] < ph.CONTEXT_RANGE[0] else -1.0


class _Aimed(NamedTuple):
    omega: np.ndarray  # (6,), within PARAM_BOUNDS
    residual: float  # ‖J q̇ − v_wanted‖ [m/s] lost to clipping q̇
    release: tuple[float, float]
    speed: float
    elevation: float
    aim: tuple[float, float]


def _aim(option: int, s: float, z) -> _Aimed | None:
    """The throw described by ``z`` (5,), or None if no parabola reaches its aim point.

    Scalar code: this runs inside the optimiser's objective.
    """
    q1, q2, q3, elevation, short = (min(max(float(z[i]), _Z_LO[i]), _Z_HI[i]) for i in range(5))
    l1, l2, l3 = ph.LINK_LENGTHS
    t1, t2, t3 = q1, q1 + q2, q1 + q2 + q3
    c1, c2, c3 = math.cos(t1), math.cos(t2), math.cos(t3)
    s1, s2, s3 = math.sin(t1), math.sin(t2), math.sin(t3)
    bx, by = ph.BASES[option]
    x0 = bx + l1 * c1 + l2 * c2 + l3 * c3
    y0 = by + l1 * s1 + l2 * s2 + l3 * s3
    ax = s - _side(option) * short
    ay = ph.landscape(ax)
    dx = abs(ax - x0)
    denom = 2.0 * math.cos(elevation) ** 2 * (dx * math.tan(elevation) - (ay - y0))
    if denom <= 1e-12 or dx < 1e-9:
        return None
    speed = math.sqrt(ph.G * dx * dx / denom)
    direction = 1.0 if ax >= x0 else -1.0
    vx, vy = direction * speed * math.cos(elevation), speed * math.sin(elevation)
    # Jacobian columns Σ_{i≥j} l_i [−sin θ_i, cos θ_i]; least-norm q̇ = Jᵀ (J Jᵀ)⁻¹ v
    jx3, jy3 = -l3 * s3, l3 * c3
    jx2, jy2 = jx3 - l2 * s2, jy3 + l2 * c2
    jx1, jy1 = jx2 - l1 * s1, jy2 + l1 * c1
    a = jx1 * jx1 + jx2 * jx2 + jx3 * jx3
    b = jx1 * jy1 + jx2 * jy2 + jx3 * jy3
    d = jy1 * jy1 + jy2 * jy2 + jy3 * jy3
    det = a * d - b * b
    if det <= 1e-12:
        return None
    ux, uy = (d * vx - b * vy) / det, (a * vy - b * vx) / det
    least_norm = (jx1 * ux + jy1 * uy, jx2 * ux + jy2 * uy, jx3 * ux + jy3 * uy)
    # every q̇ = least_norm + t·n gives the same tip velocity (n spans the null space of J)
    null = (jx2 * jy3 - jx3 * jy2, jx3 * jy1 - jx1 * jy3, jx1 * jy2 - jx2 * jy1)
    qdot = _within_bounds(least_norm, null)
    rx = jx1 * qdot[0] + jx2 * qdot[1] + jx3 * qdot[2] - vx
    ry = jy1 * qdot[0] + jy2 * qdot[1] + jy3 * qdot[2] - vy
    return _Aimed(
        omega=np.array([q1, q2, q3, *qdot]),
        residual=math.hypot(rx, ry),
        release=(x0, y0),
        speed=speed,
        elevation=elevation,
        aim=(ax, ay),
    )


def _penetration(aimed: _Aimed) -> float:
    """Largest depth [m] by which the parabola (Eq. 4.2) dips below ground + safety margin
    before the aim point (0 if it clears)."""
    (x0, y0), (ax, _) = aimed.release, aimed.aim
    e, v = aimed.elevation, aimed.speed
    dxs = abs(ax - x0) * _BLOCK_SAMPLES
    xs = x0 + (ax - x0) * _BLOCK_SAMPLES
    ys = y0 + dxs * math.tan(e) - ph.G * dxs * dxs / (2.0 * v * v * math.cos(e) ** 2)
    margin = np.minimum(_CLEARANCE, _CLEARANCE / _CLEARANCE_RAMP * (abs(ax - x0) - dxs))
    return max(0.0, float(np.max(ph.landscape(xs) + margin - ys)))


def _closed_form_reward(s: float, aimed: _Aimed) -> float:
    """Eq. 4.5 for a ball that lands at the aim point."""
    ax, ay = aimed.aim
    miss = math.hypot(s - ax, ph.landscape(s) - ay)
    return -miss - _ENERGY_PER_V2 * aimed.speed**2 + ph.C


def _simulated_reward(option: int, omega: np.ndarray, s: float) -> float:
    th = ph.throw(option, omega, goal_x=s)
    return ph.true_reward(th.distance, th.speed)


def _best_first(values: np.ndarray):
    """Chunks of indices of the finite entries of ``values`` (1-D), highest values first.

    Only the leading part is sorted up front; the (rarely needed) rest lazily.
    """
    remaining = np.flatnonzero(np.isfinite(values))
    while remaining.size:
        head = min(_SORTED_HEAD, remaining.size)
        if head < remaining.size:
            part = np.argpartition(-values[remaining], head - 1)
            lead, remaining = remaining[part[:head]], remaining[part[head:]]
        else:
            lead, remaining = remaining, remaining[:0]
        lead = lead[np.argsort(-values[lead], kind="stable")]
        for start in range(0, lead.size, _CHUNK):
            yield lead[start : start + _CHUNK]


def _candidates(option: int, s: float) -> np.ndarray:
    """Up to ``_N_KEPT`` distinct starting points ``z`` (k, 5), best closed-form reward first."""
    p0 = ph.forward_kinematics(option, _POSES)  # (P, 2)
    ax = s - _side(option) * _SHORTS  # (U,)
    ay = ph.landscape(ax)
    miss = np.hypot(s - ax, ph.landscape(s) - ay)  # (U,)
    v2 = _aim_speed_sq(
        p0[:, 0, None, None],
        p0[:, 1, None, None],
        ax[None, None, :],
        ay[None, None, :],
        _ELEVATIONS[None, :, None],
    )  # (P, E, U)
    score = (-miss[None, None, :] - _ENERGY_PER_V2 * v2 + ph.C).ravel()
    chosen: list[np.ndarray] = []
    for flat in _best_first(score):
        pose, elev_i, aim_i = np.unravel_index(flat, v2.shape)
        elev = _ELEVATIONS[elev_i]
        px, py, tx, vv = p0[pose, 0], p0[pose, 1], ax[aim_i], v2[pose, elev_i, aim_i]
        speed = np.sqrt(vv)
        vel = np.stack([np.sign(tx - px) * speed * np.cos(elev), speed * np.sin(elev)], axis=-1)
        reachable = _reachable(_POSE_JACOBIANS[pose], vel)
        xs = px[:, None] + (tx - px)[:, None] * _GRID_BLOCK_SAMPLES
        dxs = np.abs(xs - px[:, None])
        ys = (
            py[:, None] + dxs * np.tan(elev)[:, None] - ph.G * dxs**2 / (2.0 * vv[:, None] * np.cos(elev)[:, None] ** 2)
        )
        clear = np.all(ys > ph.landscape(xs), axis=1)
        for k in np.flatnonzero(reachable & clear):
            z = np.concatenate([_POSES[pose[k]], [elev[k], _SHORTS[aim_i[k]]]])
            # keep starts that differ clearly, so the polish explores distinct basins
            if all(np.max(np.abs(z - other) / _Z_SCALE) > 0.15 for other in chosen):
                chosen.append(z)
                if len(chosen) == _N_KEPT:
                    return np.array(chosen)
    if not chosen:  # nothing feasible on the grid: a steep lob from an upright arm
        chosen.append(np.array([0.5 * math.pi, 0.3, 0.3, _ELEVATION_RANGE[1], 0.0]))
    return np.array(chosen)


def best_throw(option: int, s: float) -> tuple[float, np.ndarray]:
    """Best true reward (Eq. 4.5) option ``option`` can reach at context ``s``, and its ``ω`` (6,).

    Deterministic: grid candidates, Nelder–Mead on the closed-form reward of aimed throws, then
    simulation of the polished throws (see the module docstring).  The returned reward is
    ``true_reward`` of ``throw(option, ω, goal_x=s)``.
    """
    option = ph.check_option(option)
    s = float(s)
    if not math.isfinite(s):
        raise InvalidData(f"context s must be finite, got {s!r}")

    def objective(z: np.ndarray) -> float:
        aimed = _aim(option, s, z)
        if aimed is None:
            return 1e3
        value = -_closed_form_reward(s, aimed) + _RESIDUAL_PENALTY * aimed.residual
        depth = _penetration(aimed)
        if depth > 0.0:
            value += _BLOCKED_PENALTY[0] + _BLOCKED_PENALTY[1] * depth
        return value

    options = {"xatol": 1e-7, "fatol": 1e-9, "adaptive": True, "maxfev": _MAXFEV}
    polished = []
    for z0 in _candidates(option, s):
        res = minimize(objective, z0, method="Nelder-Mead", bounds=list(zip(_Z_LOWER, _Z_UPPER)), options=options)
        for z in (res.x, z0):  # the start too, in case the polish ended somewhere blocked
            aimed = _aim(option, s, z)
            if aimed is not None:
                polished.append(aimed.omega)
    # dropping the ball (no joint velocity) is always possible; it wins only if energy dominates
    polished.append(np.array([0.5 * math.pi, 0.0, 0.0, 0.0, 0.0, 0.0]))
    rewards = [_simulated_reward(option, omega, s) for omega in polished]
    best = int(np.argmax(rewards))
    return rewards[best], polished[best]


def physics_fingerprint() -> str:
    """Hash of every constant the best rewards depend on (cache key)."""
    constants = {
        "links": ph.LINK_LENGTHS,
        "bases": ph.BASES,
        "g": ph.G,
        "mass": ph.MASS,
        "energy_scale": ph.ENERGY_SCALE,
        "c": ph.C,
        "bounds": np.asarray(ph.PARAM_BOUNDS).tolist(),
        "hills": ph.HILLS,
        "floor": ph.LANDSCAPE_FLOOR,
        "solver": _SOLVER_VERSION,
    }
    blob = json.dumps(constants, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _validate_contexts(contexts) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(contexts, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise InvalidData(f"contexts must be a non-empty 1-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidData(f"contexts contain NaN or infinite values: {arr!r}")
    return arr


def _cache_file(cache_dir) -> Path:
    if cache_dir is None:
        env = os.environ.get(_CACHE_ENV)
        cache_dir = Path(env) if env else Path.home() / ".cache" / "prefgrasp"
    return Path(cache_dir) / f"ballthrow_best_rewards_{physics_fingerprint()}.json"


def _read_cache(path: Path) -> dict[str, list[float]]:
    """Cached ``{context key: [reward left, reward right]}``; empty if missing or corrupt."""
    try:
        data = json.loads(path.read_text())
        if data.get("physics") != physics_fingerprint():
            return {}
        entries = data["rewards"]
        return {
            str(k): [float(v[0]), float(v[1])]
            for k, v in entries.items()
            if len(v) == 2 and all(math.isfinite(float(x)) for x in v)
        }
    except (OSError, ValueError, TypeError, KeyError, AttributeError, IndexError):
        return {}


def _write_cache(path: Path, entries: dict[str, list[float]]) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        merged = {**_read_cache(path), **entries}  # keep what a concurrent writer added
        payload = json.dumps({"physics": physics_fingerprint(), "rewards": merged}, sort_keys=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(payload)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        pass  # an unwritable cache only costs recomputation


def best_rewards(contexts, cache_dir: str | os.PathLike | None = None) -> np.ndarray:
    """Best reachable true reward per option, shape ``(n, 2)`` for ``contexts`` ``(n,)``.

    Contexts are rounded to 6 decimals (and evaluated at the rounded value).  Results are cached
    in a JSON file in ``cache_dir`` (default ``$PREFGRASP_CACHE_DIR``, else ``~/.cache/prefgrasp``)
    named after a hash of the physics constants; a corrupt file is ignored and rewritten.
    """
    ctx = np.round(_validate_contexts(contexts), _CONTEXT_DECIMALS) + 0.0  # no "-0.000000"
    keys = [f"{c:.{_CONTEXT_DECIMALS}f}" for c in ctx]
    path = _cache_file(cache_dir)
    cached = _read_cache(path)
    new: dict[str, list[float]] = {}
    for key in dict.fromkeys(keys):
        if key not in cached:
            new[key] = [best_throw(k, float(key))[0] for k in range(2)]
    if new:
        _write_cache(path, new)
    table = {**cached, **new}
    return np.array([table[k] for k in keys])


def correct_option(contexts, cache_dir: str | os.PathLike | None = None) -> np.ndarray:
    """Index of the option with the higher best reward at each context, shape ``(n,)`` int."""
    return np.argmax(best_rewards(contexts, cache_dir), axis=1).astype(int)
