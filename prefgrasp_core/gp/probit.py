r"""The probit likelihood of a preference and the incidence-matrix algebra of the pairs (Eq. 2.7, 2.8, 3.6).

With ``s = sqrt(2) sigma_n`` a preference ``[v_k, u_k]`` has likelihood ``Phi(z_k)``,
``z_k = (f_{v_k} - f_{u_k}) / s``, i.e. ``z = A f / s`` with ``A`` the (M, N) signed incidence matrix
(+1 at the winner, -1 at the loser). ``r = phi(z)/Phi(z)`` is computed in log space (never 0/0) and
``h(z) = r^2 + z r = -d^2 log Phi / dz^2`` lies in (0, 1). ``A`` is never built densely: ``A x`` gathers
(:func:`_diff`), ``A^T beta`` scatters (:func:`_scatter`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse
from scipy.special import log_ndtr, ndtr

__all__ = ["pair_cross_gram", "predictive_preference"]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def _probit_terms(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``log Phi(z)``, ``r = phi/Phi``, ``h = r^2 + z r`` in [0, 1] and ``h' = r - h (2 r + z)``."""
    log_cdf = log_ndtr(z)
    r = np.exp(-0.5 * z * z - _HALF_LOG_2PI - log_cdf)
    h = np.clip(r * (r + z), 0.0, 1.0)
    dh = r - h * (2.0 * r + z)
    return log_cdf, r, h, dh


def _diff(x: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """``A x``: winner minus loser entries (rows, if ``x`` is 2-D)."""
    return x[pairs[:, 0]] - x[pairs[:, 1]]


def _scatter(beta: np.ndarray, pairs: np.ndarray, n: int) -> np.ndarray:
    """``A^T beta`` for ``beta`` (m,), shape (n,)."""
    return np.bincount(pairs[:, 0], beta, n) - np.bincount(pairs[:, 1], beta, n)


def _incidence(pairs: np.ndarray, n: int) -> scipy.sparse.csr_matrix:
    m = pairs.shape[0]
    rows = np.repeat(np.arange(m), 2)
    data = np.tile([1.0, -1.0], m)
    return scipy.sparse.csr_matrix((data, (rows, pairs.ravel())), shape=(m, n))


def pair_cross_gram(K: np.ndarray, pairs_a: np.ndarray, pairs_b: np.ndarray) -> np.ndarray:
    """``A_a K A_b^T`` (m_a, m_b) by gathering rows and columns:
    ``K[v_k, v_l] - K[v_k, u_l] - K[u_k, v_l] + K[u_k, u_l]``."""
    rows = K[pairs_a[:, 0]]  # indexing, not np.take: a strided K (a view of a growing buffer) is not copied
    rows -= K[pairs_a[:, 1]]
    out = np.take(rows, pairs_b[:, 0], axis=1)
    out -= np.take(rows, pairs_b[:, 1], axis=1)
    return out


def predictive_preference(mean_diff: Any, var_diff: Any, noise: float) -> np.ndarray:
    """Eq. 3.6: ``Phi(mean_diff / sqrt(2 sigma_n^2 + var_diff))``, ``var_diff = S_rr + S_ss - 2 S_rs``."""
    var_diff = np.maximum(np.asarray(var_diff, dtype=float), 0.0)
    return ndtr(np.asarray(mean_diff, dtype=float) / np.sqrt(2.0 * noise * noise + var_diff))
