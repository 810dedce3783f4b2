"""A bounded quasi-Newton minimiser for the few, expensive evidence evaluations of the preference GP.

Each evaluation of the evidence costs ``O(m^3)``, and for the larger problems a good Hessian estimate
(from a subset's evidence) is available, which L-BFGS-B cannot take: :func:`_bounded_quasi_newton`
takes one. The objective is a callable ``x -> (value, gradient)`` with a ``last`` attribute
(:class:`prefgrasp_core.gp.evidence._Evidence`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from prefgrasp_core.gp.laplace import _ARMIJO

if TYPE_CHECKING:
    from prefgrasp_core.gp.evidence import _Evidence

__all__: list[str] = []

_QN_DECREASE_TOL = 1e-4  # nats: stop the quasi-Newton on all pairs when less is predicted (large m)
_QN_SMALL_DECREASE_TOL = 1e-9  # the same where evaluations are cheap (m <= 2 * _SUBSET_PAIRS, subsets)


def _minimise(objective: _Evidence, start: np.ndarray, bounds: np.ndarray):
    """Bounded quasi-Newton from ``start`` without a Hessian estimate: ``H0 = max(|g0|_inf, 1) I``
    makes the first step at most one unit of log-hyperparameter long."""
    x = np.clip(np.asarray(start, dtype=float), bounds[:, 0], bounds[:, 1])
    _, g0 = objective(x)
    scale = float(np.max(np.abs(g0))) if np.all(np.isfinite(g0)) and g0.size else 1.0
    return _bounded_quasi_newton(objective, x, np.eye(x.size) * max(scale, 1.0), bounds, _QN_SMALL_DECREASE_TOL)


def _hessian_fd(objective: _Evidence, x: np.ndarray, bounds: np.ndarray, step: float = 0.1) -> np.ndarray:
    """Hessian (P, P) of ``objective`` at ``x`` by forward differences of its gradient (steps into
    the box), symmetrised."""
    last = objective.last
    if last is not None and np.array_equal(last[0], x):
        g0 = last[4]
    else:
        _, g0 = objective(x)
    H = np.empty((x.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = step if x[i] + step <= bounds[i, 1] else -step
        _, g = objective(x + e)
        H[i] = (g - g0) / e[i]
    H = np.where(np.isfinite(H), H, 0.0)
    return 0.5 * (H + H.T)


def _positive_definite(H: np.ndarray) -> np.ndarray:
    """``H`` with its eigenvalues raised to at least ``max(1e-3 max eig, 1e-2)``."""
    vals, vecs = np.linalg.eigh(0.5 * (H + H.T))
    floor = max(1e-3 * float(np.max(np.abs(vals))), 1e-2)
    return (vecs * np.maximum(vals, floor)) @ vecs.T


def _projected_newton_direction(H, g, x, lo, hi) -> np.ndarray:
    """Newton direction on the variables not held at a bound (P,).

    A variable at a bound is held when its gradient points outwards, and also when the Newton
    step of the others would push it outwards: projecting such a step afterwards would keep the
    other components, which were computed assuming it moves, and spoil the direction.
    """
    held = ((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0))
    d = np.zeros_like(x)
    for _ in range(x.size + 1):
        free = ~held
        d[:] = 0.0
        if not np.any(free):
            return d
        d[free] = -np.linalg.solve(H[np.ix_(free, free)], g[free])
        outwards = free & (((x <= lo) & (d < 0)) | ((x >= hi) & (d > 0)))
        if not np.any(outwards):
            return d
        held |= outwards
    return d


def _bfgs_update(H: np.ndarray, step: np.ndarray, change: np.ndarray) -> np.ndarray:
    """BFGS update of the Hessian estimate ``H`` with a secant pair; skipped unless
    ``step^T change > 0`` (which keeps ``H`` positive definite)."""
    curvature = float(step @ change)
    if not curvature > 1e-10 * np.linalg.norm(step) * np.linalg.norm(change):
        return H
    Hs = H @ step
    return H - np.outer(Hs, Hs) / float(step @ Hs) + np.outer(change, change) / curvature


class _Result:
    def __init__(self, x, fun, message):
        self.x, self.fun, self.message = x, fun, message


def _bounded_quasi_newton(
    objective: _Evidence,
    x0: np.ndarray,
    H0: np.ndarray,
    bounds: np.ndarray,
    decrease_tol: float = _QN_DECREASE_TOL,
    max_iter: int = 50,
) -> _Result:
    """Minimise ``objective`` in the box ``bounds`` by projected quasi-Newton steps from ``x0``.

    Each evaluation of the evidence costs ``O(m^3)``, and for the larger problems a good Hessian
    estimate ``H0`` (from a subset's evidence) is available, which L-BFGS-B cannot take. Variables
    at a bound are held fixed where moving them would leave the box
    (:func:`_projected_newton_direction`); the others take the Newton step ``-H_FF^-1 g_F``,
    projected onto the box and backtracked (Armijo). ``H`` is kept positive
    definite and refined by BFGS updates. Stops when the predicted decrease
    ``g_F^T H_FF^-1 g_F / 2`` falls below ``decrease_tol`` (nats), when no step decreases the
    objective, or after ``max_iter`` steps.
    """
    lo, hi = bounds[:, 0], bounds[:, 1]
    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    f, g = objective(x)
    if not np.isfinite(f):
        return _Result(x, f, "the evidence failed at the start")
    H = _positive_definite(H0)
    message = f"stopped after {max_iter} iterations"
    for _ in range(max_iter):
        d = _projected_newton_direction(H, g, x, lo, hi)
        if not np.any(d):
            message = "converged: every variable at a bound"
            break
        predicted = -0.5 * float(g @ d)
        if predicted <= decrease_tol:
            message = f"converged: predicted decrease {predicted:.2g} <= {decrease_tol:g}"
            break
        t, accepted = 1.0, False
        for _ in range(30):
            x_t = np.clip(x + t * d, lo, hi)
            f_t, g_t = objective(x_t)
            if not np.isfinite(f_t):
                t *= 0.25
                continue
            H = _bfgs_update(H, x_t - x, g_t - g)  # a rejected trial still measures curvature
            slope = float(g @ (x_t - x))
            if f_t <= f + _ARMIJO * slope:
                accepted = True
                break
            # minimiser of the quadratic through f, the slope and f_t, safeguarded
            t *= min(max(-0.5 * slope / (f_t - f - slope), 0.1), 0.5)
        if not accepted:
            message = "stopped: no decrease along the quasi-Newton step"
            break
        x, f, g = x_t, f_t, g_t
    return _Result(x, f, message)
