"""CECER covariance shrinkage (Eq. 3.15-3.16) and the Gaussian entropy it controls (Eq. 2.14).

After the weighted ML fit, Sigma = lambda Sigma_q + (1 - lambda) Sigma_omega with lambda chosen so that
the entropy drops by Delta H = alpha * N_eff, N_eff = 1 / sum_i d_i^2; the result is symmetrised and its
eigenvalues floored so that it stays positive definite.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from prefgrasp_core.errors import ConfigError, InvalidData

__all__ = ["cecer_lambda", "gaussian_entropy"]


def gaussian_entropy(cov: Any) -> float:
    """Entropy of N(mu, cov), H = d/2 log(2 pi e) + 1/2 log|cov| (Eq. 2.14)."""
    cov = np.asarray(cov, dtype=float)
    sign, logdet = np.linalg.slogdet(cov)
    if sign <= 0:
        raise InvalidData("gaussian_entropy needs a positive-definite covariance matrix.")
    dim = cov.shape[0]
    return 0.5 * dim * math.log(2.0 * math.pi * math.e) + 0.5 * float(logdet)


def cecer_lambda(Sigma_q: Any, Sigma_omega: Any, delta_H: float, n_grid: int = 1001) -> float:
    """Shrinkage weight lambda of CECER (Eq. 3.15-3.16).

    Finds lambda in [0, 1] minimising |H(Sigma_q) - H(lambda Sigma_q + (1 - lambda) Sigma_omega) - delta_H|.
    With Sigma_q = L L^T and mu_j the eigenvalues of L^-1 Sigma_omega L^-T the entropy reduction is

        f(lambda) = -1/2 sum_j log(lambda + (1 - lambda) mu_j),

    so the exhaustive search over ``n_grid`` equally spaced lambda values is cheap; ties go to the
    largest lambda (closest to the old covariance). If the best grid point has a neighbour on
    the other side of delta_H, lambda is refined by a root search in between, so the reduction
    equals delta_H up to round-off whenever it is achievable.

    When delta_H cannot be reached (Sigma_omega is not that much smaller than Sigma_q), the
    lambda with the reduction closest to delta_H is returned: usually lambda = 0 (pure weighted
    ML estimate, the largest reduction available). If Sigma_omega is larger than Sigma_q in
    every direction, f <= 0 and lambda = 1: CECER with delta_H > 0 never increases the entropy.

    Args:
        Sigma_q: (d, d) positive-definite covariance of the sampling policy.
        Sigma_omega: (d, d) positive-semidefinite new estimate.
        delta_H: target entropy reduction >= 0 (nats).
    """
    Sigma_q = np.asarray(Sigma_q, dtype=float)
    Sigma_omega = np.asarray(Sigma_omega, dtype=float)
    delta_H = float(delta_H)
    if not (math.isfinite(delta_H) and delta_H >= 0.0):
        raise InvalidData(f"delta_H must be a finite non-negative entropy reduction, got {delta_H}.")
    if n_grid < 2:
        raise ConfigError(f"n_grid must be at least 2, got {n_grid}.")
    mu = _whitened_eigenvalues(Sigma_q, Sigma_omega)

    def reduction(lam: np.ndarray | float) -> np.ndarray:
        lam = np.atleast_1d(np.asarray(lam, dtype=float))
        return -0.5 * np.sum(np.log(lam[:, None] + (1.0 - lam[:, None]) * mu[None, :]), axis=1)

    grid = np.linspace(0.0, 1.0, n_grid)
    gap = reduction(grid) - delta_H
    # argmin over the reversed grid = largest lambda among ties
    j = n_grid - 1 - int(np.argmin(np.abs(gap[::-1])))
    lam = float(grid[j])
    if gap[j] == 0.0:
        return lam
    for nb in (j - 1, j + 1):
        if 0 <= nb < n_grid and np.sign(gap[nb]) == -np.sign(gap[j]):
            lo, hi = sorted((grid[j], grid[nb]))
            return float(
                scipy.optimize.brentq(lambda t: float(reduction(t)[0]) - delta_H, lo, hi, xtol=1e-14, rtol=1e-14)
            )
    return lam


def _whitened_eigenvalues(Sigma_q: np.ndarray, Sigma_omega: np.ndarray) -> np.ndarray:
    """Eigenvalues ``mu_j`` (> 0) of ``L^-1 Sigma_omega L^-T`` with ``Sigma_q = L L^T``."""
    L = np.linalg.cholesky(Sigma_q)
    Linv_S = scipy.linalg.solve_triangular(L, Sigma_omega, lower=True)
    M = scipy.linalg.solve_triangular(L, Linv_S.T, lower=True)
    mu = np.linalg.eigvalsh(0.5 * (M + M.T))
    return np.maximum(mu, np.finfo(float).tiny)


def _floor_eigenvalues(S: np.ndarray, min_eigenvalue: float) -> np.ndarray:
    S = 0.5 * (S + S.T)
    vals, vecs = np.linalg.eigh(S)
    if np.all(vals >= min_eigenvalue):
        return S
    vals = np.maximum(vals, min_eigenvalue)
    S = (vecs * vals) @ vecs.T
    return 0.5 * (S + S.T)
