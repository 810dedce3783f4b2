r"""The Laplace approximation of the latent posterior, as a solved state (Eq. 2.10c, 2.12c).

``Gamma = L^T L`` with the sparse ``L = diag(sqrt w) A`` (two non-zeros a row) is the negative Hessian of
the log likelihood. Everything is computed in M-space with ``B = I_M + L K L^T`` (M, M), whose
eigenvalues are >= 1, so ``K`` is never inverted and a singular ``Gamma`` (e.g. a point in no
comparison) is harmless:

* posterior covariance (Eq. 2.10c) ``Sigma = (K^-1 + Gamma)^-1 = K - K L^T B^-1 L K``;
* evidence (Eq. 2.12c) ``log Z = -S(f_MAP) - 1/2 log|B|`` (``|I + K Gamma| = |B|``).

``B`` is factorised in place by LAPACK and its factor kept in Fortran order, so that solves with it
make no copies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from prefgrasp_core.errors import ModelFittingError
from prefgrasp_core.gp.likelihoods import PROBIT, Likelihood, RowLikelihood
from prefgrasp_core.gp.probit import _diff

__all__ = ["LaplaceState"]


@dataclass(frozen=True)
class LaplaceState:
    """Laplace approximation ``N(f, (K^-1 + Gamma)^-1)`` of the latent posterior (Eq. 2.10c).

    Attributes:
        f: MAP latent values (n,). a: ``K^-1 f`` (n,), with ``f = K a``.
        pairs: comparisons (m, 2): preferences ``[winner, loser]``, then ties ``[i, j]`` (marked by ``tie``).
        noise: ``sigma_n``.
        z, log_cdf, r, h, dh: likelihood terms per comparison at ``f`` (m,): ``z = A f / s``, ``log p``, its
            derivatives in ``z`` (:mod:`prefgrasp_core.gp.likelihoods`; ``log_cdf`` is ``log Phi(z)`` for the probit).
        w: Hessian weights ``h / s^2`` (m,) (``s = sqrt(2) sigma_n`` for the probit); sqrt_w: their square roots.
        gram: ``A K A^T`` (m, m). chol_B: lower Cholesky factor of ``B = I + L K L^T`` (m, m),
            zero above the diagonal, stored in Fortran order (LAPACK solves use it without a copy).
        logdet_B: ``log|B| = log|I + K Gamma|``. objective: ``S(f)``.
        decrement: last Newton decrement ``lambda^2``. n_iter: accepted Newton (and chord) steps.
        converged: whether the decrement criterion was met.
        n_factor: Cholesky factorisations of ``B`` computed (the cost driver, ``O(m^3)`` each).
        tie: (m,) bool mask of the tie rows, or None when every row is a strict preference.
        likelihood: the per-comparison likelihood (default the probit of Eq. 2.7).
        hessian_at_map: False when ``w`` and ``chol_B`` were kept from an earlier point while comparisons were
            added (:mod:`prefgrasp_core.gp.laplace_incremental`): ``f`` is the MAP, the Hessian an approximation.
    """

    f: np.ndarray
    a: np.ndarray
    pairs: np.ndarray
    noise: float
    z: np.ndarray
    log_cdf: np.ndarray
    r: np.ndarray
    h: np.ndarray
    dh: np.ndarray
    w: np.ndarray
    sqrt_w: np.ndarray
    gram: np.ndarray
    chol_B: np.ndarray
    logdet_B: float
    objective: float
    decrement: float
    n_iter: int
    converged: bool
    n_factor: int = 0
    tie: np.ndarray | None = None
    likelihood: Likelihood = PROBIT
    hessian_at_map: bool = True

    def row_likelihood(self) -> RowLikelihood:
        """The likelihood bound to this state's rows and noise."""
        return self.likelihood.bind(self.tie, self.noise)

    @property
    def n_ties(self) -> int:
        return 0 if self.tie is None else int(np.count_nonzero(self.tie))

    @property
    def n_points(self) -> int:
        return self.f.shape[0]

    @property
    def n_pairs(self) -> int:
        return self.pairs.shape[0]

    @property
    def log_evidence(self) -> float:
        """Laplace log marginal likelihood ``log Z = -S(f) - 1/2 log|B|`` (Eq. 2.12c)."""
        return -self.objective - 0.5 * self.logdet_B

    def B_inverse(self) -> np.ndarray:
        """``B^-1`` (m, m), from the Cholesky factor."""
        m = self.n_pairs
        if m == 0:
            return np.zeros((0, 0))
        inv, info = scipy.linalg.lapack.dpotri(self.chol_B, lower=1)
        if info != 0:
            raise ModelFittingError(f"inverting B failed (LAPACK info {info}).")
        # dpotri fills the lower triangle of a copy of chol_B, whose upper triangle is zero
        full = inv + inv.T
        full[np.diag_indices_from(full)] = np.diag(inv)
        return full

    def project(self, Kx: np.ndarray) -> np.ndarray:
        """``chol_B^-1 L Kx`` for cross-covariances ``Kx`` (n, q) -> (m, q)."""
        P = self.sqrt_w[:, None] * _diff(Kx, self.pairs)
        return scipy.linalg.solve_triangular(self.chol_B, P, lower=True, check_finite=False)

    def covariance(self, K: np.ndarray) -> np.ndarray:
        """Posterior covariance at the training points ``K - K L^T B^-1 L K`` (n, n)."""
        V = self.project(K)
        return K - V.T @ V


def _prior_state(n: int, noise: float, likelihood: Likelihood = PROBIT) -> LaplaceState:
    e = np.zeros(0)
    return LaplaceState(
        f=np.zeros(n),
        a=np.zeros(n),
        pairs=np.zeros((0, 2), dtype=np.int64),
        noise=noise,
        z=e,
        log_cdf=e,
        r=e,
        h=e,
        dh=e,
        w=e,
        sqrt_w=e,
        gram=np.zeros((0, 0)),
        chol_B=np.zeros((0, 0), order="F"),
        logdet_B=0.0,
        objective=0.0,
        decrement=0.0,
        n_iter=0,
        converged=True,
        likelihood=likelihood,
    )
