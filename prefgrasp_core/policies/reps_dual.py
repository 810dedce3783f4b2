r"""The sample dual of contextual REPS, its gradient and the sample weights (Eq. 2.21-2.23).

With V(s) = phi_V(s)^T v the dual (Eq. 2.22) over N samples (s_i, R_i) is

    g(eta, v) = eta * eps + v^T phi_hat + eta * log (1/N) sum_i exp((R_i - V(s_i)) / eta),

phi_hat = (1/N) sum_i phi_V(s_i), minimised over (log eta, v) by L-BFGS-B with the analytic gradient
(:func:`reps_dual`). At the optimum the weights d_i proportional to exp((R_i - V(s_i)) / eta)
(Eq. 2.23) have KL(d || uniform) = eps (or less, if the bound cannot be reached) and match the
observed feature mean.

Rewards are standardised before the dual is solved. REPS weights are invariant to a shift of R (the
normalisation of d cancels it, and g only moves by the shift) and a scaling R -> c R only rescales
the optimum to (c eta, c v); reported eta and dual values are in the original reward units. If all
rewards are identical, every eta gives uniform weights; the dual is then skipped and eta is reported
as +inf (infinitely soft weighting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize

from prefgrasp_core.errors import ConfigError, InvalidData
from prefgrasp_core.gp.linalg import check_finite_1d, check_finite_2d

__all__ = ["DualSolution", "reps_dual", "solve_reps_dual"]

# Bounds of eta in standardised reward units. Below 1e-8 the weights are a hard argmax anyway.
_ETA_MIN = 1e-8
_ETA_MAX = 1e8


@dataclass
class DualSolution:
    """Result of :func:`solve_reps_dual`: eta, v and dual value in original reward units."""

    eta: float
    v: np.ndarray
    weights: np.ndarray
    dual_value: float
    converged: bool


def _log_mean_exp(A: np.ndarray) -> tuple[float, np.ndarray]:
    """``log (1/N) sum_i exp(A_i)`` and the softmax ``p_i = exp(A_i) / sum_j exp(A_j)``, stably."""
    m = float(np.max(A))
    e = np.exp(A - m)
    s = float(np.sum(e))
    return m + math.log(s / A.shape[0]), e / s


def reps_dual(
    params: np.ndarray, R: np.ndarray, Phi_V: np.ndarray, phi_hat: np.ndarray, epsilon: float
) -> tuple[float, np.ndarray]:
    """Sample dual of contextual REPS (Eq. 2.22) and its gradient.

    Args:
        params: (1 + k,) = [log eta, v].
        R: (N,) rewards; Phi_V: (N, k) value features phi_V(s_i); phi_hat: (k,) their target mean.
        epsilon: KL bound eps > 0.

    With A_i = (R_i - phi_V(s_i)^T v) / eta and p = softmax(A),

        g       = eta eps + v^T phi_hat + eta log mean_i exp(A_i)
        dg/dlog eta = eta (eps + log mean_i exp(A_i) - sum_i p_i A_i) = eta (eps - KL(p || uniform))
        dg/dv   = phi_hat - Phi_V^T p.

    Returns:
        ``(g, grad)`` with grad of shape (1 + k,).
    """
    log_eta = float(params[0])
    v = params[1:]
    eta = math.exp(log_eta)
    A = (R - Phi_V @ v) / eta
    lme, p = _log_mean_exp(A)
    g = eta * epsilon + float(v @ phi_hat) + eta * lme
    grad = np.empty_like(params, dtype=float)
    grad[0] = eta * (epsilon + lme - float(p @ A))
    grad[1:] = phi_hat - Phi_V.T @ p
    return g, grad


def _weights_and_kl(R: np.ndarray, V: np.ndarray, eta: float) -> tuple[np.ndarray, float]:
    A = (R - V) / eta
    _, p = _log_mean_exp(A)
    return p, _kl_to_uniform(p)


def _kl_to_uniform(d: np.ndarray) -> float:
    """KL(d || uniform) = sum_i d_i log(N d_i), with 0 log 0 = 0."""
    nz = d > 0.0
    return float(np.sum(d[nz] * np.log(d.shape[0] * d[nz])))


def solve_reps_dual(R: Any, Phi_V: Any, epsilon: float) -> DualSolution:
    """Minimise the REPS dual (Eq. 2.22) and return the normalised weights d (Eq. 2.23).

    Args:
        R: (N,) rewards, N >= 2, finite.
        Phi_V: (N, k) value features of the sampled contexts; phi_hat is their column mean.
        epsilon: KL bound eps > 0.

    The rewards are standardised first (see the module docstring). The optimisation runs over
    (log eta, v) with log eta bounded to [log 1e-8, log 1e8] (standardised units). Because
    dg/deta = eps - KL(d || uniform), a converged solution satisfies KL <= eps. As a safeguard
    against an early stop of the optimiser, if the KL still exceeds eps, eta is increased by a
    one-dimensional root search on KL(eta) = eps for the found v (KL decreases in eta).
    """
    R, Phi_V, epsilon = _check_dual_inputs(R, Phi_V, epsilon)
    N, k = Phi_V.shape
    mean_R = float(np.mean(R))
    std_R = float(np.std(R))
    if not std_R > 1e-12 * max(1.0, abs(mean_R)):
        # All rewards equal: the weights are uniform for every eta.
        return DualSolution(
            eta=math.inf,
            v=np.zeros(k),
            weights=np.full(N, 1.0 / N),
            dual_value=mean_R,
            converged=True,
        )
    Z = (R - mean_R) / std_R
    phi_hat = Phi_V.mean(axis=0)
    x, converged = _minimise_dual(Z, Phi_V, phi_hat, epsilon)
    eta_std = math.exp(float(x[0]))
    v_std = x[1:]
    V = Phi_V @ v_std
    d, kl = _weights_and_kl(Z, V, eta_std)
    if kl > epsilon * (1.0 + 1e-6) + 1e-10:
        x[0], eta_std, d = _enforce_kl_bound(Z, V, epsilon, float(x[0]))
        converged = False
    g_std, _ = reps_dual(x, Z, Phi_V, phi_hat, epsilon)
    # Back to original units: eta, v scale with std_R; the shift adds mean_R to g (and to V's
    # constant part, which is only identifiable through phi_hat and is left in g).
    return DualSolution(
        eta=eta_std * std_R,
        v=v_std * std_R,
        weights=d,
        dual_value=g_std * std_R + mean_R,
        converged=converged,
    )


def _check_dual_inputs(R: Any, Phi_V: Any, epsilon: float) -> tuple[np.ndarray, np.ndarray, float]:
    R = check_finite_1d(R, "R")
    Phi_V = check_finite_2d(Phi_V, "Phi_V")
    N = R.shape[0]
    if N < 2:
        raise InvalidData(f"R needs at least 2 samples for a REPS update, got {N}.")
    if Phi_V.shape[0] != N:
        raise InvalidData(f"Phi_V has {Phi_V.shape[0]} rows but R has {N} entries.")
    epsilon = float(epsilon)
    if not (math.isfinite(epsilon) and epsilon > 0.0):
        raise ConfigError(f"epsilon must be a positive finite KL bound, got {epsilon}.")
    return R, Phi_V, epsilon


def _minimise_dual(Z: np.ndarray, Phi_V: np.ndarray, phi_hat: np.ndarray, epsilon: float) -> tuple[np.ndarray, bool]:
    """L-BFGS-B on the dual of the standardised rewards ``Z`` from (log eta, v) = 0: ``(x, converged)``."""
    k = Phi_V.shape[1]
    x0 = np.zeros(1 + k)
    bounds = [(math.log(_ETA_MIN), math.log(_ETA_MAX))] + [(None, None)] * k
    res = scipy.optimize.minimize(
        reps_dual,
        x0,
        args=(Z, Phi_V, phi_hat, epsilon),
        jac=True,
        method="L-BFGS-B",
        bounds=bounds,
        options={"maxiter": 5000, "ftol": 1e-14, "gtol": 1e-10},
    )
    x = np.asarray(res.x, dtype=float)
    # L-BFGS-B may report a line-search failure once it is at machine precision; a vanishing
    # gradient is the convergence test that matters.
    converged = bool(res.success) or float(np.max(np.abs(res.jac))) < 1e-6
    return x, converged


def _enforce_kl_bound(Z: np.ndarray, V: np.ndarray, epsilon: float, log_eta: float):
    """``(log eta, eta, d)`` with KL(d(eta) || uniform) = eps, by a root search above ``log_eta``."""

    def excess(t: float) -> float:
        return _weights_and_kl(Z, V, math.exp(t))[1] - epsilon

    t = scipy.optimize.brentq(excess, log_eta, math.log(_ETA_MAX), xtol=1e-12)
    eta_std = math.exp(t)
    d, _ = _weights_and_kl(Z, V, eta_std)
    return t, eta_std, d
