"""The best true reward each option can reach at a context — for evaluation only.

Used to compute regret and the "correct option" (the option whose best throw is better, thesis
Fig. 4.3b).  The learner never sees these numbers.

Method (deterministic, no random numbers)
-----------------------------------------
The reward (Eq. 4.5) depends on ``ω`` only through the release position ``p0(q)`` and
velocity ``v0 = J(q) q̇``.  For a release point ``p0`` and an elevation ``e`` towards the goal,
the speed whose parabola (Eq. 4.2) passes exactly through the goal is

    v² = g Δx² / (2 cos² e (Δx tan e − Δy)),   Δx = |s − x0|, Δy = h(s) − y0,

and the joint velocities are the least-norm solution ``q̇ = J⁺ v0`` (clipped to the bounds).
This parameterises "exact hits" by ``z = (q1, q2, q3, e)``.

1. Candidates: a fixed grid of poses × elevations; the exact-hit speed is computed in closed
   form and the parabola is checked against the hills at 48 points before the goal.  The
   cheapest unblocked candidates (lowest ``v²``, i.e. lowest energy cost) are kept.
2. Polish: Nelder–Mead over ``z`` from each kept candidate, objective = the true reward of the
   resulting ``ω`` simulated with ``physics.throw`` (so hills that block a throw are honoured).
3. Short throws: a Nelder–Mead over ``(z, log speed factor)`` from the best point, again on the
   simulated true reward, so a throw that lands short of the goal is found if it is better.

Every reported reward is the simulated reward of the returned ``ω`` (a lower bound on the true
optimum within ``PARAM_BOUNDS``; in checks against denser grids it is within ≈ 1e-3).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from prefgrasp_core.errors import InvalidData

from . import physics as ph

__all__ = ["best_throw", "best_rewards", "correct_option", "physics_fingerprint"]

# Bump when the search changes in a way that changes its results (invalidates caches).
_SOLVER_VERSION = 1
_CONTEXT_DECIMALS = 6
_CACHE_ENV = "PREFGRASP_CACHE_DIR"

_ELEVATION_RANGE = (math.radians(3.0), math.radians(87.0))
_N_KEPT = 2
_BLOCK_SAMPLES = np.linspace(0.0, 0.97, 48)


def _pose_grid() -> np.ndarray:
    q1 = np.linspace(*ph.PARAM_BOUNDS[0], 13)
    q2 = np.linspace(*ph.PARAM_BOUNDS[1], 5)
    q3 = np.linspace(*ph.PARAM_BOUNDS[2], 5)
    return np.stack(np.meshgrid(q1, q2, q3, indexing="ij"), axis=-1).reshape(-1, 3)


_POSES = _pose_grid()
_POSE_JACOBIANS = ph.jacobian(_POSES)
_ELEVATIONS = np.linspace(*_ELEVATION_RANGE, 29)
_RESIDUAL_PENALTY = 10.0
_MAXFEV_EXACT = 350
_MAXFEV_SHORT = 250
_Z_LOWER = np.concatenate([ph.PARAM_BOUNDS[:3, 0], [_ELEVATION_RANGE[0]]])
_Z_UPPER = np.concatenate([ph.PARAM_BOUNDS[:3, 1], [_ELEVATION_RANGE[1]]])
_Z_LO, _Z_HI = tuple(map(float, _Z_LOWER)), tuple(map(float, _Z_UPPER))
_QDOT_LO = tuple(map(float, ph.PARAM_BOUNDS[3:, 0]))
_QDOT_HI = tuple(map(float, ph.PARAM_BOUNDS[3:, 1]))


def _exact_hit_speed_sq(p0: np.ndarray, goal: np.ndarray, elevation) -> np.ndarray:
    """``v²`` of the parabola from ``p0`` through ``goal`` at ``elevation`` (inf if impossible)."""
    dx = np.abs(goal[0] - p0[..., 0])
    dy = goal[1] - p0[..., 1]
    denom = 2.0 * np.cos(elevation) ** 2 * (dx * np.tan(elevation) - dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        v2 = np.where(denom > 1e-12, ph.G * dx * dx / denom, np.inf)
    return v2


def _least_norm_qdot(jac: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """``q̇ = Jᵀ (J Jᵀ)⁻¹ v`` for ``jac`` (..., 2, 3) and ``vel`` (..., 2); NaN where J is singular."""
    jjt = jac @ np.swapaxes(jac, -1, -2)
    det = jjt[..., 0, 0] * jjt[..., 1, 1] - jjt[..., 0, 1] * jjt[..., 1, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.stack(
            [
                np.stack([jjt[..., 1, 1], -jjt[..., 0, 1]], axis=-1),
                np.stack([-jjt[..., 1, 0], jjt[..., 0, 0]], axis=-1),
            ],
            axis=-2,
        ) / np.where(det > 1e-12, det, np.nan)[..., None, None]
    return np.einsum("...ji,...jk,...k->...i", jac, inv, vel)


def _omega_from(option: int, goal: np.ndarray, z, log_speed_factor: float = 0.0):
    """``(ω, velocity residual)`` of the (scaled) exact-hit throw described by ``z``, or None.

    ``ω`` always lies in ``PARAM_BOUNDS`` (joint velocities clipped); the residual
    ``‖J q̇ − v_wanted‖`` says how far clipping moved the release velocity.  Scalar code: this
    runs inside the optimiser's objective.
    """
    q1, q2, q3, elevation = (min(max(float(z[i]), _Z_LO[i]), _Z_HI[i]) for i in range(4))
    l1, l2, l3 = ph.LINK_LENGTHS
    t1, t2, t3 = q1, q1 + q2, q1 + q2 + q3
    c1, c2, c3 = math.cos(t1), math.cos(t2), math.cos(t3)
    s1, s2, s3 = math.sin(t1), math.sin(t2), math.sin(t3)
    bx, by = ph.BASES[option]
    x0 = bx + l1 * c1 + l2 * c2 + l3 * c3
    y0 = by + l1 * s1 + l2 * s2 + l3 * s3
    dx, dy = abs(goal[0] - x0), goal[1] - y0
    denom = 2.0 * math.cos(elevation) ** 2 * (dx * math.tan(elevation) - dy)
    if denom <= 1e-12:
        return None
    speed = math.sqrt(ph.G * dx * dx / denom) * math.exp(log_speed_factor)
    direction = 1.0 if goal[0] >= x0 else -1.0
    vx, vy = direction * speed * math.cos(elevation), speed * math.sin(elevation)
    # Jacobian columns (Σ_{i≥j} l_i [−sin θ_i, cos θ_i]) and least-norm q̇ = Jᵀ (J Jᵀ)⁻¹ v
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
    qdot = [
        min(max(jx * ux + jy * uy, _QDOT_LO[i]), _QDOT_HI[i])
        for i, (jx, jy) in enumerate(((jx1, jy1), (jx2, jy2), (jx3, jy3)))
    ]
    rx = jx1 * qdot[0] + jx2 * qdot[1] + jx3 * qdot[2] - vx
    ry = jy1 * qdot[0] + jy2 * qdot[1] + jy3 * qdot[2] - vy
    return np.array([q1, q2, q3, *qdot]), math.hypot(rx, ry)


def _reward_of(option: int, omega: np.ndarray, s: float) -> float:
    """Simulated true reward of ``omega`` at context ``s`` (same numbers as ``physics.throw``)."""
    p0, v0 = ph.release_state(option, omega)
    t = ph.first_contact_time(p0, v0)
    hx, hy = p0[0] + v0[0] * t, p0[1] + v0[1] * t - 0.5 * ph.G * t * t
    distance = math.hypot(s - hx, ph.landscape(s) - hy)
    return -distance - ph.ENERGY_SCALE * 0.5 * ph.MASS * float(v0 @ v0) + ph.C


def _candidates(option: int, goal: np.ndarray) -> np.ndarray:
    """Up to ``_N_KEPT`` starting points ``z``: the cheapest exact hits that clear the hills and
    whose least-norm joint velocities lie within the bounds."""
    p0 = ph.forward_kinematics(option, _POSES)  # (P, 2)
    v2 = _exact_hit_speed_sq(p0[:, None, :], goal, _ELEVATIONS[None, :])  # (P, E)
    pi, ei = np.nonzero(np.isfinite(v2))
    elev = _ELEVATIONS[ei]
    x0, y0 = p0[pi, 0], p0[pi, 1]
    speed = np.sqrt(v2[pi, ei])
    direction = np.sign(goal[0] - x0)
    vel = np.stack([direction * speed * np.cos(elev), speed * np.sin(elev)], axis=-1)
    qdot = _least_norm_qdot(_POSE_JACOBIANS[pi], vel)
    with np.errstate(invalid="ignore"):
        reachable = np.all(np.abs(qdot) <= ph.PARAM_BOUNDS[3:, 1], axis=1)
    # parabola (Eq. 4.2) at fractions of the way to the goal; must stay above the ground
    xs = x0[:, None] + (goal[0] - x0)[:, None] * _BLOCK_SAMPLES
    dxs = np.abs(xs - x0[:, None])
    ys = (
        y0[:, None]
        + dxs * np.tan(elev)[:, None]
        - ph.G * dxs**2 / (2.0 * v2[pi, ei][:, None] * np.cos(elev)[:, None] ** 2)
    )
    clear = np.all(ys > ph.landscape(xs), axis=1)
    cost = np.where(clear & reachable, v2[pi, ei], np.inf)
    order = np.argsort(cost, kind="stable")
    chosen: list[np.ndarray] = []
    for k in order:
        if not math.isfinite(cost[k]):
            break
        z = np.concatenate([_POSES[pi[k]], [elev[k]]])
        # keep starts that differ in pose or elevation, so the polish explores distinct basins
        if all(np.max(np.abs(z - other)) > 0.3 for other in chosen):
            chosen.append(z)
        if len(chosen) == _N_KEPT:
            break
    if not chosen:  # nothing feasible on the grid: start from a steep lob of an upright arm
        chosen.append(np.array([0.5 * math.pi, 0.3, 0.3, _ELEVATION_RANGE[1]]))
    return np.array(chosen)


def best_throw(option: int, s: float) -> tuple[float, np.ndarray]:
    """Best true reward (Eq. 4.5) option ``option`` can reach at context ``s``, and its ``ω`` (6,).

    Deterministic: grid candidates, then Nelder–Mead polishing on the simulated reward (see
    the module docstring).  The returned reward equals ``true_reward`` of ``throw(option, ω, s)``.
    """
    option = ph._check_option(option)
    s = float(s)
    if not math.isfinite(s):
        raise InvalidData(f"context s must be finite, got {s!r}")
    goal = np.array([s, float(ph.landscape(s))])
    bounds_z = list(zip(_Z_LOWER, _Z_UPPER))
    found: list[tuple[float, np.ndarray]] = []  # (simulated reward, ω)

    def objective(w: np.ndarray) -> float:
        made = _omega_from(option, goal, w[:4], float(w[4]) if w.size == 5 else 0.0)
        if made is None:
            return 1e3
        omega, residual = made
        reward = _reward_of(option, omega, s)
        found.append((reward, omega))
        # the residual penalty steers away from unreachable velocities; rankings use the reward
        return -reward + _RESIDUAL_PENALTY * residual

    nm_options = {"xatol": 1e-6, "fatol": 1e-8, "adaptive": True}
    starts = _candidates(option, goal)
    polished = [
        minimize(objective, z0, method="Nelder-Mead", bounds=bounds_z,
                 options={**nm_options, "maxfev": _MAXFEV_EXACT})
        for z0 in starts
    ]
    best_z = min(polished, key=lambda res: res.fun).x
    minimize(objective, np.concatenate([best_z, [0.0]]), method="Nelder-Mead",
             bounds=bounds_z + [(-1.5, 0.3)], options={**nm_options, "maxfev": _MAXFEV_SHORT})
    omega = max(found, key=lambda item: item[0])[1]
    # dropping the ball (no joint velocity) is always possible; it wins only if energy dominates
    drop = np.concatenate([omega[:3], np.zeros(3)])
    if _reward_of(option, drop, s) > _reward_of(option, omega, s):
        omega = drop
    th = ph.throw(option, omega, goal_x=s)
    return ph.true_reward(th.distance, th.speed), omega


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
    ctx = np.round(_validate_contexts(contexts), _CONTEXT_DECIMALS)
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
