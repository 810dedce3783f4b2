r"""Gaussian-process preference learning with the Laplace approximation (Chu & Ghahramani 2005).

Thesis §2.1.2 (Eq. 2.7-2.12) and §3.1.2 (Eq. 3.3-3.6).

Model
-----
``N`` points ``X`` (N, d) carry latent utilities ``f ~ N(0, K)``. Each of the ``M`` preferences is
a row ``[v_k, u_k]`` of an integer array ``pairs`` (M, 2): point ``v_k`` (winner) was preferred to
``u_k`` (loser). With ``s = sqrt(2) sigma_n`` the Thurstone likelihood (Eq. 2.7, 2.8) is

.. math:: p(v_k \succ u_k | f) = \Phi(z_k), \qquad z_k = (f_{v_k} - f_{u_k}) / s, \qquad z = A f / s,

with ``A`` the (M, N) signed incidence matrix (+1 at the winner, -1 at the loser). Writing
``r = phi(z)/Phi(z)`` (computed in log space, never 0/0) and ``h(z) = r^2 + z r``
(``= -d^2 log Phi / dz^2``, in (0, 1)), the likelihood derivatives are

.. math:: \nabla \log p(D|f) = A^T r / s, \qquad
          \Gamma = -\nabla^2 \log p(D|f) = A^T \mathrm{diag}(w) A, \quad w = h(z) / s^2 \ge 0.

``Gamma = L^T L`` with the sparse ``L = diag(sqrt w) A`` (two non-zeros a row). Everything is
computed in M-space with ``B = I_M + L K L^T`` (M, M), whose eigenvalues are >= 1, so ``K`` is
never inverted and a singular ``Gamma`` (e.g. a point in no comparison) is harmless:

* posterior covariance (Eq. 2.10c) ``Sigma = (K^-1 + Gamma)^-1 = K - K L^T B^-1 L K``;
* Newton step (Eq. 2.9, 2.10) ``f' = Sigma (Gamma f + grad log p(D|f))``, tracked together with
  ``a = K^-1 f`` via ``a' = b - L^T B^-1 L K b`` (``b = Gamma f + grad log p``) and ``f' = K a'``,
  with step halving on ``S(f) = -sum_k log Phi(z_k) + 1/2 a^T K a`` and stopping when the Newton
  decrement ``lambda^2 = grad S^T H^-1 grad S = ||f' - f||_H^2`` (the affine-invariant gradient
  norm; ``lambda^2 / 2`` estimates ``S(f) - S(f_MAP)``) satisfies ``lambda^2 <= tol^2 (1 + |S|)``.
  The stopping rule is strict because ``log|B|`` depends on ``f`` to first order: an error
  ``lambda`` in ``f`` moves ``log Z`` by ``O(lambda)``, which would make the evidence noisy
  for the hyperparameter optimiser;
* predictive (Eq. 3.4, 3.5) ``mu* = kappa^T a``,
  ``Sigma* = K** - kappa^T L^T B^-1 L kappa`` (``= K** - kappa^T (K + Gamma^-1)^-1 kappa``);
* predictive preference (Eq. 3.6)
  ``p(r > s | D) = Phi((mu_r - mu_s) / sqrt(2 sigma_n^2 + Sigma_rr + Sigma_ss - 2 Sigma_rs))``;
* evidence (Eq. 2.12c) ``log Z = -S(f_MAP) - 1/2 log|B|`` (``|I + K Gamma| = |B|``).

Evidence gradient
-----------------
The thesis prints the gradient in terms of ``H`` and ``Gamma`` and leaves the dependence of
``f_MAP`` on the hyperparameters implicit. We implement the full derivative in M-space. With
``R = L^T B^-1 L = (K + Gamma^-1)^-1``, ``e_k = 1 - (B^-1)_kk = w_k (A Sigma A^T)_kk``,
``g_f = d(-1/2 log|B|)/d f_MAP = -1/2 A^T (e h'/(h s))`` and ``v = (I - R K) g_f``:

.. math:: \frac{\partial \log Z}{\partial \theta_j}
          = \tfrac12 a^T \dot K_j a - \tfrac12 \mathrm{tr}(R \dot K_j) + v^T \dot K_j a,

where ``dK_j`` is already taken with respect to the log-space kernel parameter ``theta_j``; the
last term is the implicit part ``g_f^T d f_MAP / d theta_j`` with
``d f_MAP = (I + K Gamma)^-1 dK a``. For ``log sigma_n`` (``z`` scales as ``1/sigma_n``):

.. math:: \frac{\partial \log Z}{\partial \log \sigma_n}
          = -\sum_k r_k z_k + \tfrac12 \sum_k e_k (z_k h'_k / h_k + 2) + g_f^T \Sigma q,
          \qquad q = A^T ((h z - r) / s),

``q`` being ``d grad log p(D|f) / d log sigma_n`` at fixed ``f``. Both are checked against
central finite differences of ``log Z`` in the tests.

Computation
-----------
The cost drivers are ``O(m^3)`` operations on ``B``; everything is float64 and ``K`` is never
inverted.

* ``B`` is factorised in place by LAPACK and its factor kept in Fortran order, so that solves
  with it make no copies. A Laplace solve warm-started from a nearby MAP (the previous evidence
  evaluation's, or the state before a preference was added) takes one Newton step and then
  *chord* steps, Newton steps that reuse that step's factor (``O(n^2 + m^2)`` each, converging
  linearly while ``Gamma`` changes little); one more factorisation at the point reached confirms
  the decrement criterion and is the factor the state keeps. Adding preferences to a solved state
  extends its factor by a block instead of refactorising (:func:`laplace_add_pairs`).
* The evidence gradient contracts the kernel derivatives with a single weight matrix
  ``G = (a/2 + v) a^T - R/2`` (:func:`_gradient_weights`); the built-in kernels compute
  ``sum_ik dK_p[i, k] G[i, k]`` one hyperparameter at a time (squared distances of one input
  dimension at a time), never the (n, n, P) tensor. The trace term needs ``B^-1`` explicitly,
  once per evaluation.
* :meth:`GPPreference.fit` searches the hyperparameters by a bounded quasi-Newton method; for
  more than 256 preferences it goes coarse to fine over nested quarter-size pair subsets, seeding
  each level with the optimum, the MAP and a finite-difference Hessian of the level below, so
  that few evaluations on all pairs are needed.

Identifiability and noise
-------------------------
Only the ratio of the signal scale ``sigma_f`` to ``sigma_n`` enters the likelihood, so the two are
nearly non-identifiable from preferences alone. :class:`GPPreference` therefore keeps
``sigma_n`` fixed by default (``fit_noise=False``, ``noise=1.0``, the synthetic oracle's noise)
and learns the kernel hyperparameters only; ``fit_noise=True`` adds ``log sigma_n`` as the last
entry of the optimised vector.

Ties and skipped comparisons are not the model's business: the learner drops them before
calling :meth:`GPPreference.fit`. Repeated and contradicting pairs are allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.sparse
from scipy.special import log_ndtr, ndtr

from prefgrasp_core.errors import ConfigError, InvalidData, InvalidPreference, ModelFittingError
from prefgrasp_core.gp.kernels import Kernel, kernel_from_spec
from prefgrasp_core.gp.linalg import Standardizer, check_finite_1d, check_finite_2d, cholesky_jitter

__all__ = [
    "GPPreference",
    "LaplaceState",
    "WEAK_LENGTHSCALE_PRIOR",
    "check_pairs",
    "hyperprior_log_density",
    "laplace_posterior",
    "laplace_predictive",
    "laplace_evidence_gradient",
    "laplace_add_pairs",
    "pair_cross_gram",
    "predictive_preference",
]

_LOG_2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_ARMIJO = 1e-4
_MAX_HALVINGS = 40
_FLOOR = 1e-8  # relative decrement below which stagnation is attributed to rounding
_SUBSET_PAIRS = 128  # smallest pair subset of the coarse-to-fine hyperparameter search
_CHORD_START = 1e-2  # relative Newton decrement below which chord steps take over
_MAX_CHORD = 20
_CHORD_RATE = 0.1  # chord steps stop unless each shrinks the decrement this much (else refactorising pays)
_QN_DECREASE_TOL = 1e-4  # nats: stop the quasi-Newton on all pairs when less is predicted (large m)
_QN_SMALL_DECREASE_TOL = 1e-9  # the same where evaluations are cheap (m <= 2 * _SUBSET_PAIRS, subsets)


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------
def check_pairs(pairs: Any, n_points: int) -> np.ndarray:
    """Validate preferences and return them as an int64 array (m, 2) of ``[winner, loser]`` rows.

    ``m == 0`` is allowed (any empty input becomes shape (0, 2)).

    Raises:
        InvalidPreference: not an integer array of shape (m, 2), an index outside ``[0, n_points)``,
            or a row comparing a point with itself (the message names the offending row).
    """
    arr = np.asarray(pairs)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidPreference(
            f"pairs must have shape (m, 2) with rows [winner, loser], got shape {arr.shape}."
        )
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
        raise InvalidPreference(
            f"pairs must hold integer point indices, got dtype {arr.dtype}; convert with "
            "np.asarray(pairs, dtype=int) after checking the values are whole numbers."
        )
    arr = arr.astype(np.int64)
    bad = np.flatnonzero((arr < 0).any(axis=1) | (arr >= n_points).any(axis=1))
    if bad.size:
        k = int(bad[0])
        raise InvalidPreference(
            f"pairs row {k} = {arr[k].tolist()} refers to a point outside [0, {n_points}); "
            f"{bad.size} row(s) are out of range. Indices must address rows of X."
        )
    same = np.flatnonzero(arr[:, 0] == arr[:, 1])
    if same.size:
        k = int(same[0])
        raise InvalidPreference(
            f"pairs row {k} = {arr[k].tolist()} compares point {arr[k, 0]} with itself; "
            "drop self-comparisons (and ties) before fitting."
        )
    return arr


def _check_kernel_matrix(K: Any) -> np.ndarray:
    K = np.asarray(K, dtype=float)
    if K.ndim != 2 or K.shape[0] != K.shape[1] or K.shape[0] == 0:
        raise InvalidData(f"K must be a non-empty square covariance matrix (n, n), got shape {K.shape}.")
    if not np.all(np.isfinite(K)):
        raise InvalidData("K contains NaN/inf entries; check the kernel hyperparameters and inputs.")
    return K


def _check_noise(noise: Any) -> float:
    noise = float(noise)
    if not (np.isfinite(noise) and noise > 0.0):
        raise ConfigError(f"the preference noise sigma_n must be finite and positive, got {noise}.")
    return noise


# ---------------------------------------------------------------------------------------------
# probit likelihood terms
# ---------------------------------------------------------------------------------------------
def _probit_terms(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``log Phi(z)``, ``r = phi/Phi``, ``h = r^2 + z r`` in [0, 1] and ``h' = r - h (2 r + z)``."""
    log_cdf = log_ndtr(z)
    r = np.exp(-0.5 * z * z - _HALF_LOG_2PI - log_cdf)
    h = np.clip(r * (r + z), 0.0, 1.0)
    dh = r - h * (2.0 * r + z)
    return log_cdf, r, h, dh


# ---------------------------------------------------------------------------------------------
# incidence-matrix helpers
# ---------------------------------------------------------------------------------------------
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
    rows = np.take(K, pairs_a[:, 0], axis=0)
    rows -= np.take(K, pairs_a[:, 1], axis=0)
    out = np.take(rows, pairs_b[:, 0], axis=1)
    out -= np.take(rows, pairs_b[:, 1], axis=1)
    return out


# ---------------------------------------------------------------------------------------------
# Laplace approximation
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LaplaceState:
    """Laplace approximation ``N(f, (K^-1 + Gamma)^-1)`` of the latent posterior (Eq. 2.10c).

    Attributes:
        f: MAP latent values (n,). a: ``K^-1 f`` (n,), with ``f = K a``.
        pairs: preferences (m, 2). noise: ``sigma_n``.
        z, log_cdf, r, h, dh: likelihood terms per preference at ``f`` (m,) (see module docs).
        w: Hessian weights ``h / (2 sigma_n^2)`` (m,); sqrt_w: their square roots.
        gram: ``A K A^T`` (m, m). chol_B: lower Cholesky factor of ``B = I + L K L^T`` (m, m),
            zero above the diagonal, stored in Fortran order (LAPACK solves use it without a copy).
        logdet_B: ``log|B| = log|I + K Gamma|``. objective: ``S(f)``.
        decrement: last Newton decrement ``lambda^2``. n_iter: accepted Newton (and chord) steps.
        converged: whether the decrement criterion was met.
        n_factor: Cholesky factorisations of ``B`` computed (the cost driver, ``O(m^3)`` each).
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

    def B_solve(self, x: np.ndarray) -> np.ndarray:
        """``B^-1 x`` for ``x`` (m,) or (m, q)."""
        out, info = scipy.linalg.lapack.dpotrs(self.chol_B, x, lower=1)
        if info != 0:
            raise ModelFittingError(f"solving with B failed (LAPACK info {info}).")
        return out

    def apply_R(self, x: np.ndarray) -> np.ndarray:
        """``R x = L^T B^-1 L x = (K + Gamma^-1)^-1 x`` for ``x`` (n,), by two triangular solves."""
        if self.n_pairs == 0:
            return np.zeros_like(x)
        t = self.B_solve(self.sqrt_w * _diff(x, self.pairs))
        return _scatter(self.sqrt_w * t, self.pairs, self.n_points)

    def project(self, Kx: np.ndarray) -> np.ndarray:
        """``chol_B^-1 L Kx`` for cross-covariances ``Kx`` (n, q) -> (m, q)."""
        P = self.sqrt_w[:, None] * _diff(Kx, self.pairs)
        return scipy.linalg.solve_triangular(self.chol_B, P, lower=True, check_finite=False)

    def covariance(self, K: np.ndarray) -> np.ndarray:
        """Posterior covariance at the training points ``K - K L^T B^-1 L K`` (n, n)."""
        V = self.project(K)
        return K - V.T @ V


def _objective(f: np.ndarray, a: np.ndarray, pairs: np.ndarray, s: float) -> float:
    return float(-np.sum(log_ndtr(_diff(f, pairs) / s)) + 0.5 * a @ f)


def _cholesky_B(C: np.ndarray, sw: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor (Fortran order, zero upper part) of ``B = I + diag(sw) C diag(sw)``.

    ``B`` is built once and factorised in place by LAPACK. Its eigenvalues are >= 1, so the
    factorisation fails only through rounding with extreme weights; the jittered
    factorisation of :func:`cholesky_jitter` is the fallback.
    """
    B = C * sw[:, None]
    B *= sw[None, :]
    B[np.diag_indices_from(B)] += 1.0
    # B is symmetric, so its transpose (a Fortran-ordered view) is B itself: no copy is made
    Lb, info = scipy.linalg.lapack.dpotrf(B.T, lower=1, clean=1, overwrite_a=1)
    if info == 0:
        return Lb
    B = C * sw[:, None] * sw[None, :]
    B[np.diag_indices_from(B)] += 1.0
    L, _ = cholesky_jitter(0.5 * (B + B.T))
    return np.asfortranarray(L)


def _extend_cholesky(L11: np.ndarray, B12: np.ndarray, B22: np.ndarray) -> np.ndarray:
    """Block Cholesky: the lower factor of ``[[L11 L11^T, B12], [B12^T, B22]]`` from ``L11``.

    ``L21 = (L11^-1 B12)^T`` and ``L22 = chol(B22 - L21 L21^T)``; ``O(m^2 k)`` for ``k`` new rows.
    """
    m, k = B12.shape
    out = np.zeros((m + k, m + k), order="F")
    out[:m, :m] = L11
    if m:
        L21t = scipy.linalg.solve_triangular(L11, B12, lower=True, check_finite=False)
        out[m:, :m] = L21t.T
        B22 = B22 - L21t.T @ L21t
    L22, _ = cholesky_jitter(0.5 * (B22 + B22.T))
    out[m:, m:] = L22
    return out


def _factorise(K, C, pairs, s, f, chol=None):
    """Likelihood terms, the Cholesky factor of ``B`` at ``f`` (``chol`` if given) and the Newton
    target ``(a', f')``."""
    n = f.shape[0]
    Af = _diff(f, pairs)
    z = Af / s
    log_cdf, r, h, dh = _probit_terms(z)
    w = h / (s * s)
    sw = np.sqrt(w)
    Lb = _cholesky_B(C, sw) if chol is None else chol
    b = _scatter(w * Af + r / s, pairs, n)
    Kb = K @ b
    t, info = scipy.linalg.lapack.dpotrs(Lb, sw * _diff(Kb, pairs), lower=1)
    if info != 0:
        raise ModelFittingError(f"solving with B failed (LAPACK info {info}).")
    a_new = b - _scatter(sw * t, pairs, n)
    f_new = K @ a_new
    return (z, log_cdf, r, h, dh, w, sw, Lb), a_new, f_new


def _prior_state(n: int, noise: float) -> LaplaceState:
    e = np.zeros(0)
    return LaplaceState(
        f=np.zeros(n), a=np.zeros(n), pairs=np.zeros((0, 2), dtype=np.int64), noise=noise,
        z=e, log_cdf=e, r=e, h=e, dh=e, w=e, sqrt_w=e, gram=np.zeros((0, 0)),
        chol_B=np.zeros((0, 0), order="F"), logdet_B=0.0, objective=0.0, decrement=0.0, n_iter=0,
        converged=True,
    )


def laplace_posterior(
    K: Any,
    pairs: Any,
    noise: float,
    f_init: Any = None,
    tol: float = 1e-8,
    max_iter: int = 100,
    a_init: Any = None,
) -> LaplaceState:
    """Newton's method for the MAP latent values and the Laplace approximation (Eq. 2.9, 2.10).

    Args:
        K: prior covariance (n, n) at the compared points (not inverted; may be singular).
        pairs: preferences (m, 2) ``[winner, loser]``; ``m == 0`` returns the prior.
        noise: ``sigma_n`` (> 0) of Eq. 2.7.
        f_init: warm start (n,) for ``f``. Since ``a = K^-1 f_init`` is not available, one full
            Newton step is taken from it (the Newton target needs only ``f``); if that is worse
            than the cold start ``f = 0`` (``S = m log 2``) the cold start is used.
        a_init: warm start (n,) for ``a``; the start is ``f = K a_init`` and needs no extra
            factorisation. Best when ``K`` is unchanged (e.g. one preference added, as in the
            active-learning criterion; :func:`laplace_add_pairs` is faster still there); after a
            change of ``K`` the ``f_init`` start is usually closer. Takes precedence over ``f_init``.
        tol: stop when the Newton decrement satisfies ``lambda^2 <= tol^2 (1 + |S|)`` (see module
            docs), or when ``lambda^2 <= 1e-8 (1 + |S|)`` stops shrinking (rounding floor).
        max_iter: maximum number of Newton steps.

    Returns:
        :class:`LaplaceState`; the factorisation held in it is the one at the returned ``f``.

    Raises:
        InvalidData / InvalidPreference: bad ``K``, ``pairs`` or warm starts.
        ModelFittingError: the iteration produced non-finite values.
    """
    K = _check_kernel_matrix(K)
    n = K.shape[0]
    pairs = check_pairs(pairs, n)
    noise = _check_noise(noise)
    if pairs.shape[0] == 0:
        return _prior_state(n, noise)
    if a_init is not None:
        a_init = check_finite_1d(a_init, "a_init", n)
    elif f_init is not None:
        f_init = check_finite_1d(f_init, "f_init", n)
    C = pair_cross_gram(K, pairs, pairs)
    if a_init is None and f_init is not None:
        return _newton(K, C, pairs, noise, f_init, None, None, tol, max_iter, f_only=True)
    f, a, S = _start(K, pairs, math.sqrt(2.0) * noise, a_init)
    return _newton(K, C, pairs, noise, f, a, S, tol, max_iter)


def _start(K, pairs, s, a_init=None):
    """Newton's start ``(f, a, S)``: ``f = K a_init`` if that beats the cold start ``f = 0``
    (``S = m log 2``), else the cold start."""
    n = K.shape[0]
    if a_init is not None:
        f0 = K @ a_init
        S0 = _objective(f0, a_init, pairs, s)
        if S0 < pairs.shape[0] * _LOG_2:
            return f0, a_init, S0
    return np.zeros(n), np.zeros(n), pairs.shape[0] * _LOG_2


def _newton(K, C, pairs, noise, f, a, S, tol, max_iter, first_chol=None, f_only=False):
    """Damped Newton iterations from ``(f, a)`` with ``S = S(f)``.

    ``first_chol`` is the factor of ``B`` at the start if the caller already has it. With
    ``f_only`` the start's ``a`` and ``S`` are unknown (``f`` is a warm start from another
    covariance): the first, undamped Newton step needs only ``f`` and is kept if it beats the
    cold start. After a full step taken close to the optimum (``lambda^2 <= _CHORD_START
    (1 + |S|)``) the iteration continues with chord steps (:func:`_chord_steps`), which reuse the
    factor just computed; the factorisation at the point they reach confirms convergence (and is
    the one the state needs anyway), so a solve typically costs two factorisations.
    """
    s = math.sqrt(2.0) * noise
    n_steps, n_factor, converged, dec2_prev = 0, 0, False, np.inf
    chol = first_chol
    while True:
        factors, a_new, f_new = _factorise(K, C, pairs, s, f, chol)
        n_factor += chol is None
        chol = None
        if f_only:
            f_only = False
            S_new = _objective(f_new, a_new, pairs, s) if np.all(np.isfinite(f_new)) else np.inf
            if S_new < pairs.shape[0] * _LOG_2:
                f, a, S = f_new, a_new, S_new
                # the Hessian at the warm start is close to the one here: finish with chord steps
                f, a, S, n_chord = _chord_steps(K, pairs, s, f, a, S, factors, tol, max_iter)
                n_steps += n_chord
            else:
                f, a, S = np.zeros_like(f), np.zeros_like(f), pairs.shape[0] * _LOG_2
            continue
        df, da = f_new - f, a_new - a
        Ldf = factors[6] * _diff(df, pairs)
        dec2 = float(da @ df + Ldf @ Ldf)
        if not (np.isfinite(dec2) and np.all(np.isfinite(f_new))):
            raise ModelFittingError(
                "the Newton iteration for the preference posterior produced non-finite values; "
                "check the kernel hyperparameters (variance far too large?) and the noise."
            )
        scale = 1.0 + abs(S)
        if dec2 <= tol * tol * scale:
            converged = True
            break
        if dec2 <= _FLOOR * scale and dec2 > 0.25 * dec2_prev:
            # Newton converges quadratically; a decrement that stops shrinking this close to
            # the optimum is the rounding floor of its computation, not a real residual
            converged = True
            break
        if n_steps >= max_iter:
            break
        Af, Adf = _diff(f, pairs), _diff(df, pairs)
        af, cross, dd = a @ f, a @ df + da @ f, da @ df
        t, accepted = 1.0, False
        for _ in range(_MAX_HALVINGS):
            S_t = float(-np.sum(log_ndtr((Af + t * Adf) / s)) + 0.5 * (af + t * cross + t * t * dd))
            if S_t <= S - _ARMIJO * t * dec2:
                accepted = True
                break
            t *= 0.5
        if not accepted:
            # no further decrease representable in floating point: we are at the optimum up
            # to rounding if the decrement is tiny, otherwise report non-convergence
            converged = dec2 <= _FLOOR * scale
            break
        f, a, S = f + t * df, a + t * da, S_t
        n_steps += 1
        dec2_prev = dec2
        if t == 1.0 and dec2 <= _CHORD_START * scale and n_steps < max_iter:
            f, a, S, n_chord = _chord_steps(K, pairs, s, f, a, S, factors, tol, max_iter - n_steps)
            n_steps += n_chord
            if n_chord:
                dec2_prev = np.inf  # the next decrement is not a Newton step's successor

    z, log_cdf, r, h, dh, w, sw, Lb = factors
    return LaplaceState(
        f=f, a=a, pairs=pairs, noise=noise, z=z, log_cdf=log_cdf, r=r, h=h, dh=dh, w=w, sqrt_w=sw,
        gram=C, chol_B=Lb, logdet_B=float(2.0 * np.sum(np.log(np.diag(Lb)))),
        objective=_objective(f, a, pairs, s), decrement=dec2, n_iter=n_steps, converged=converged,
        n_factor=n_factor,
    )


def _chord_steps(K, pairs, s, f, a, S, factors, tol, max_steps):
    """Newton steps with the Hessian ``K^-1 + Gamma_0`` of an earlier point (its ``B`` factor in
    ``factors``): ``da = -(u - L0^T B0^-1 L0 K u)``, ``df = K da`` for the gradient
    ``u = a - A^T r / s`` of ``S`` at ``f``. ``O(n^2 + m^2)`` each instead of ``O(m^3)``; they
    converge linearly, fast when ``Gamma`` has changed little. Stops when ``-u^T df`` (the
    decrement for that Hessian) is below the Newton tolerance, or when a step fails to decrease
    ``S`` or to shrink the decrement by ``_CHORD_RATE``. Returns ``(f, a, S, steps taken)``.
    """
    n = f.shape[0]
    sw, Lb = factors[6], factors[7]
    dec_prev, steps = np.inf, 0
    while steps < min(max_steps, _MAX_CHORD):
        Af = _diff(f, pairs)
        r = _probit_terms(Af / s)[1]
        u = a - _scatter(r / s, pairs, n)
        t, info = scipy.linalg.lapack.dpotrs(Lb, sw * _diff(K @ u, pairs), lower=1)
        if info != 0:
            break
        da = _scatter(sw * t, pairs, n) - u
        df = K @ da
        dec = -float(u @ df)
        if not np.isfinite(dec) or dec <= tol * tol * (1.0 + abs(S)) or dec > _CHORD_RATE * dec_prev:
            break
        S_new = _objective(f + df, a + da, pairs, s)
        if not S_new <= S:
            break
        f, a, S, dec_prev = f + df, a + da, S_new, dec
        steps += 1
    return f, a, S, steps


def laplace_add_pairs(
    K: Any, state: LaplaceState, new_pairs: Any, tol: float = 1e-8, max_iter: int = 100
) -> LaplaceState:
    """The Laplace posterior after appending ``new_pairs`` (k, 2) to ``state.pairs``, same ``K`` and noise.

    Equal to ``laplace_posterior(K, vstack([state.pairs, new_pairs]), state.noise, a_init=state.a)``
    but cheaper: Newton starts at ``state``'s MAP, where the weights of the old pairs are
    unchanged, so the first ``B`` is ``state``'s with ``k`` rows and columns appended and its
    Cholesky factor is extended by one block (:func:`_extend_cholesky`, ``O(m^2 k)``) instead of
    recomputed (``O(m^3)``); the gram ``A K A^T`` is extended the same way. Later Newton steps,
    where every weight has moved, refactorise.

    Args:
        K: the prior covariance (n, n) ``state`` was computed with (not checked beyond its shape).
        state: a Laplace solution for ``K``; new_pairs: preferences to append (k, 2).
        tol, max_iter: Newton settings (:func:`laplace_posterior`).
    """
    K = np.asarray(K, dtype=float)
    n = state.n_points
    if K.shape != (n, n):
        raise InvalidData(f"K has shape {K.shape} but the state is for {n} points.")
    new_pairs = check_pairs(new_pairs, n)
    k = new_pairs.shape[0]
    if k == 0:
        return state
    m0 = state.n_pairs
    pairs = np.vstack([state.pairs, new_pairs])
    C = np.empty((m0 + k, m0 + k))
    C[:m0, :m0] = state.gram
    C_new = pair_cross_gram(K, new_pairs, pairs)  # (k, m0 + k)
    C[m0:, :] = C_new
    C[:m0, m0:] = C_new[:, :m0].T
    s = math.sqrt(2.0) * state.noise
    f, a = state.f, state.a
    z_new = _diff(f, new_pairs) / s
    _, _, h_new, _ = _probit_terms(z_new)
    sw_new = np.sqrt(h_new) / s
    B12 = state.sqrt_w[:, None] * C[:m0, m0:] * sw_new[None, :]
    B22 = sw_new[:, None] * C[m0:, m0:] * sw_new[None, :] + np.eye(k)
    chol = _extend_cholesky(state.chol_B, B12, B22)
    S = state.objective - float(np.sum(log_ndtr(z_new)))
    return _newton(K, C, pairs, state.noise, f, a, S, tol, max_iter, first_chol=chol)


def laplace_predictive(
    state: LaplaceState, K_cross: np.ndarray, K_test: np.ndarray, full_cov: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Predictive latent distribution at test points (Eq. 3.4, 3.5).

    Args:
        state: Laplace solution on the training points.
        K_cross: ``kappa`` (n, q), prior covariance between training and test points.
        K_test: prior covariance of the test points, (q, q) if ``full_cov`` else its diagonal (q,).

    Returns:
        ``(mu, var)`` with ``mu = kappa^T a`` (q,) and ``var`` (q,) clipped at 0, or
        ``(mu, cov)`` with ``cov = K** - kappa^T L^T B^-1 L kappa`` (q, q).
    """
    mean = K_cross.T @ state.a
    if state.n_pairs == 0:
        return mean, np.array(K_test, dtype=float, copy=True)
    V = state.project(K_cross)
    if full_cov:
        cov = K_test - V.T @ V
        return mean, 0.5 * (cov + cov.T)
    return mean, np.maximum(K_test - np.sum(V * V, axis=0), 0.0)


def _gradient_weights(K: np.ndarray, state: LaplaceState, noise_gradient: bool, At=None):
    """``G`` (n, n) with ``d log Z / d theta_p = sum_ik dK_p[i, k] G[i, k]``, and the noise derivative.

    ``G = (a/2 + v) a^T - R/2`` collects the three terms of the module docstring's formula;
    ``R = A^T Q A`` with ``Q = diag(sqrt w) B^-1 diag(sqrt w)`` is formed once from the
    explicit ``B^-1`` that the trace term needs anyway.
    """
    n, m = state.n_points, state.n_pairs
    pairs, sw, a = state.pairs, state.sqrt_w, state.a
    s = math.sqrt(2.0) * state.noise
    Binv = state.B_inverse()
    e = np.clip(1.0 - np.diag(Binv), 0.0, 1.0)  # w_k (A Sigma A^T)_kk
    dh_over_h = np.divide(state.dh, state.h, out=np.zeros(m), where=state.h > 1e-300)
    Binv *= sw[:, None]
    Binv *= sw[None, :]  # now Q
    if At is None:
        At = _incidence(pairs, n).T.tocsr()  # A^T (n, m)
    R = At @ np.ascontiguousarray((At @ Binv).T)  # A^T Q A (Q symmetric)
    g_f = -0.5 * _scatter(dh_over_h * e / s, pairs, n)
    v = g_f - R @ (K @ g_f)
    G = np.multiply.outer(0.5 * a + v, a)
    G -= 0.5 * R
    if not noise_gradient:
        return G, None
    z, r, h = state.z, state.r, state.h
    explicit = -np.sum(r * z) + 0.5 * np.sum(e * (z * dh_over_h + 2.0))
    q = _scatter((h * z - r) / s, pairs, n)
    Kq = K @ q
    sigma_q = Kq - K @ (R @ Kq)
    return G, float(explicit + g_f @ sigma_q)


def laplace_evidence_gradient(
    K: np.ndarray, dK: np.ndarray, state: LaplaceState, noise_gradient: bool = False
) -> np.ndarray:
    """Gradient of ``log Z`` (Eq. 2.12c) w.r.t. log kernel parameters (and ``log sigma_n``).

    Includes the implicit dependence through ``f_MAP`` (formulas in the module docstring).
    :class:`GPPreference` computes the same contraction without the (n, n, P) tensor.

    Args:
        K: prior covariance (n, n) the state was computed with.
        dK: ``dK/dtheta`` (n, n, P), ``theta`` in log space (as returned by the kernels).
        state: converged :class:`LaplaceState` for ``K``.
        noise_gradient: append ``d log Z / d log sigma_n``.

    Returns:
        (P,) or (P + 1,) array.
    """
    P = dK.shape[2]
    if state.n_pairs == 0:
        return np.zeros(P + (1 if noise_gradient else 0))
    G, noise_part = _gradient_weights(K, state, noise_gradient)
    grad = np.tensordot(G, dK, axes=([0, 1], [0, 1]))
    return grad if noise_part is None else np.append(grad, noise_part)


# ---------------------------------------------------------------------------------------------
# model
# ---------------------------------------------------------------------------------------------
class GPPreference:
    """GP preference model over outcomes (§3.1.2), Laplace approximation, evidence-fitted kernel.

    Args:
        kernel: a :class:`~prefgrasp_core.gp.kernels.Kernel` (its theta is the optimiser's start);
            ``None`` builds an ARD squared exponential (Eq. 2.2) on the input dimension at fit time.
        noise: ``sigma_n`` of Eq. 2.7 (fixed unless ``fit_noise``).
        fit_noise: also optimise ``log sigma_n`` (off by default: only ``sigma_f / sigma_n`` is
            identifiable from preferences, see module docs).
        noise_bounds: natural-unit bounds of ``sigma_n`` when fitted.
        n_restarts: additional optimiser starts, log-uniform inside the bounds and drawn from
            the ``rng`` given to :meth:`fit`; the first start is always the kernel's theta. Without
            an ``rng`` only that deterministic start is run (``fit_info_["n_starts"]`` records it).
        standardize_x: standardise input columns before the kernel (lengthscales then refer
            to standardised units).
        optimize: maximise the evidence; otherwise keep the kernel's hyperparameters.
        newton_tol, max_newton_iter: Newton stopping rule (:func:`laplace_posterior`).
        jitter: nugget added to the diagonal of ``K``. ``K`` is never inverted; the nugget keeps
            the prior proper when inputs coincide, so that the posterior density (and the KL of
            the active-learning criterion) is defined.
        hyperprior: optional Gamma priors on the kernel's lengthscales and/or variances, e.g.
            ``{"lengthscale": (2.4, 2.7)}`` (concentration, rate; natural units). With it the fit
            maximises ``log Z + log p(theta)`` (MAP-II; an extension, the thesis maximises Eq.
            2.12c alone); ``fit_info_["log_evidence"]`` still reports ``log Z``. A prior applies to
            every hyperparameter whose name contains the key (:func:`hyperprior_log_density`).
    """

    def __init__(
        self,
        kernel: Kernel | None = None,
        noise: float = 1.0,
        fit_noise: bool = False,
        noise_bounds: tuple[float, float] = (1e-2, 1e1),
        n_restarts: int = 1,
        standardize_x: bool = True,
        optimize: bool = True,
        newton_tol: float = 1e-8,
        max_newton_iter: int = 100,
        jitter: float = 1e-8,
        hyperprior: dict | None = None,
    ) -> None:
        if kernel is not None and not isinstance(kernel, Kernel):
            raise ConfigError(f"kernel must be a Kernel instance or None, got {type(kernel).__name__}.")
        self.kernel = kernel
        self.noise = _check_noise(noise)
        self.fit_noise = bool(fit_noise)
        lo, hi = (float(b) for b in noise_bounds)
        if not (0.0 < lo <= hi and np.isfinite(hi)):
            raise ConfigError(f"noise_bounds must be finite, positive and ordered, got {noise_bounds}.")
        self.noise_bounds = (lo, hi)
        if int(n_restarts) < 0:
            raise ConfigError(f"n_restarts counts additional optimiser starts and must be >= 0, got {n_restarts}.")
        self.n_restarts = int(n_restarts)
        self.standardize_x = bool(standardize_x)
        self.optimize = bool(optimize)
        if not (newton_tol > 0.0):
            raise ConfigError(f"newton_tol must be positive, got {newton_tol}.")
        self.newton_tol = float(newton_tol)
        if int(max_newton_iter) < 1:
            raise ConfigError(f"max_newton_iter must be >= 1, got {max_newton_iter}.")
        self.max_newton_iter = int(max_newton_iter)
        if not (jitter >= 0.0):
            raise ConfigError(f"jitter must be non-negative, got {jitter}.")
        self.jitter = float(jitter)
        self.hyperprior = _check_hyperprior(hyperprior)
        self.kernel_: Kernel | None = None
        self.noise_: float = self.noise
        self.X_train_: np.ndarray | None = None
        self.pairs_: np.ndarray | None = None
        self.fit_info_: dict = {}
        self._scaler: Standardizer | None = None
        self._Z: np.ndarray | None = None
        self._K: np.ndarray | None = None
        self._state: LaplaceState | None = None

    # ---- helpers -------------------------------------------------------------------------
    def _require_fitted(self) -> LaplaceState:
        if self._state is None:
            raise ModelFittingError("GPPreference is not fitted; call fit(X, pairs) first.")
        return self._state

    def transform(self, X: Any) -> np.ndarray:
        """The inputs (q, d) as the kernel sees them: standardised with the training statistics.

        Before the first fit there are no statistics and ``X`` is returned validated but unscaled.
        """
        if self._Z is None:
            return check_finite_2d(X, "X")
        return self._transform(X, "X")

    def _transform(self, X: Any, name: str) -> np.ndarray:
        X = check_finite_2d(X, name)
        if X.shape[1] != self._Z.shape[1]:
            raise InvalidData(f"{name} has {X.shape[1]} columns but the model was fitted on {self._Z.shape[1]}.")
        return self._scaler.transform(X) if self._scaler is not None else X

    def _gram(self, kernel: Kernel, Z: np.ndarray, eval_gradient: bool):
        out = kernel(Z, eval_gradient=eval_gradient)
        K, dK = out if eval_gradient else (out, None)
        K = np.array(K, dtype=float)  # own copy: the nugget is added in place
        K[np.diag_indices_from(K)] += self.jitter
        return K, dK

    def _split(self, x: np.ndarray, kernel: Kernel) -> tuple[np.ndarray, float]:
        P = kernel.n_params
        expected = P + (1 if self.fit_noise else 0)
        x = np.asarray(x, dtype=float).ravel()
        if x.shape != (expected,):
            raise InvalidData(
                f"theta must have {expected} entries (kernel theta"
                f"{' + log noise' if self.fit_noise else ''}), got {x.shape[0]}."
            )
        noise = float(np.exp(x[P])) if self.fit_noise else self.noise
        return x[:P], noise

    def _evidence(self, kernel, Z, pairs, x, f_warm, eval_gradient):
        """``(log Z, gradient or None, state, K)`` at the optimiser vector ``x``."""
        logz, grad, state, K, _ = _Evidence(self, kernel, Z, pairs, f_warm).evaluate(x, eval_gradient)
        return logz, grad, state, K

    # ---- fitting -------------------------------------------------------------------------
    def fit(
        self,
        X: Any,
        pairs: Any,
        rng: np.random.Generator | None = None,
        f_init: Any = None,
        optimize: bool | None = None,
    ) -> "GPPreference":
        """Fit the latent posterior and (if ``optimize``) the hyperparameters by evidence maximisation.

        Args:
            X: outcome points (n, d), finite, n >= 1.
            pairs: preferences (m, 2) of integer ``[winner, loser]`` row indices into ``X``; m = 0 gives
                the prior and skips hyperparameter optimisation.
            rng: generator for the ``n_restarts`` random optimiser starts (skipped without it).
            f_init: warm start (n,) for the MAP latent values (e.g. the previous fit's ``latent_``
                extended by predictions for new points).
            optimize: overrides the constructor's ``optimize`` for this call (e.g. ``False`` to
                refit the posterior with the current hyperparameters kept).

        Hyperparameters maximise Eq. 2.12c on the analytic gradient, starting from the current
        hyperparameters: those of the previous fit (same input dimension), else the constructor's
        ``kernel`` (and ``noise``). Refits in a learning loop therefore start near the optimum;
        build a new model for a fit that ignores history. The search is a bounded quasi-Newton
        method; beyond ``2 * _SUBSET_PAIRS`` (256) preferences it runs coarse to fine on nested
        subsets of the pairs (:meth:`_optimise`), because one evaluation costs ``O(m^3)``. Each
        evaluation solves the Laplace problem warm-started from the previous evaluation's MAP.
        Results are stored in ``kernel_``, ``noise_``, ``latent_`` and ``fit_info_`` (log_evidence,
        theta, noise, n_newton (total Newton and chord steps on all pairs), n_evals (evidence
        evaluations on all pairs), n_evals_subset (on subsets), n_starts, converged,
        optimizer_message).

        Raises:
            InvalidData / InvalidPreference: bad inputs. ConfigError: restarts without ``rng``.
            ModelFittingError: every evaluation of the evidence failed.
        """
        X = check_finite_2d(X, "X")
        n, d = X.shape
        pairs = check_pairs(pairs, n)
        if f_init is not None:
            f_init = check_finite_1d(f_init, "f_init", n)
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ConfigError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}.")
        scaler = Standardizer().fit(X) if self.standardize_x else None
        Z = scaler.transform(X) if scaler is not None else X
        refit = self.kernel_ is not None and self._Z is not None and self._Z.shape[1] == d
        if refit:
            kernel, noise0 = self.kernel_, self.noise_  # current hyperparameters
        else:
            kernel = self.kernel if self.kernel is not None else kernel_from_spec("se", d)
            noise0 = self.noise
        kernel = kernel.clone_with_theta(kernel.theta)

        x0 = kernel.theta
        bounds = np.asarray(kernel.bounds, dtype=float).reshape(-1, 2)
        if self.fit_noise:
            lo, hi = np.log(self.noise_bounds)
            x0 = np.append(x0, np.clip(np.log(noise0), lo, hi))
            bounds = np.vstack([bounds, [lo, hi]])

        info = {"n_newton": 0, "n_evals": 0, "n_evals_subset": 0, "n_starts": 0, "optimizer_message": "not optimised"}
        x_best, solved = x0, None
        optimize = self.optimize if optimize is None else bool(optimize)
        if optimize and pairs.shape[0] > 0 and x0.size > 0:
            x_best, solved = self._optimise(kernel, Z, pairs, x0, bounds, rng, f_init, info, refit)

        theta, noise = self._split(x_best, kernel)
        kernel.theta = theta
        if solved is not None:
            state, K = solved
        else:
            K, _ = self._gram(kernel, Z, False)
            state = laplace_posterior(
                K, pairs, noise, f_init=f_init, tol=self.newton_tol, max_iter=self.max_newton_iter
            )
            info["n_newton"] += state.n_iter
        self.kernel_, self.noise_ = kernel, noise
        self.X_train_, self.pairs_ = X, pairs
        self._scaler, self._Z, self._K, self._state = scaler, Z, K, state
        self.fit_info_ = {
            "log_evidence": float(state.log_evidence),
            "theta": [float(t) for t in x_best],
            "noise": float(noise),
            "n_newton": int(info["n_newton"]),
            "n_evals": int(info["n_evals"]),
            "n_evals_subset": int(info["n_evals_subset"]),
            "n_starts": int(info["n_starts"]),
            "converged": bool(state.converged),
            "optimizer_message": str(info["optimizer_message"]),
        }
        return self

    def _optimise(self, kernel, Z, pairs, x0, bounds, rng, f_init, info, refit):
        """Maximise the evidence from each start; returns the best ``x`` and, when available, the
        ``(state, K)`` already computed there.

        Up to ``2 * _SUBSET_PAIRS`` preferences: the bounded quasi-Newton search
        (:func:`_minimise`) on ``-log Z`` from every start. Beyond, coarse to fine, because each
        evaluation costs ``O(m^3)``: nested, evenly spread subsets of the pairs, each a quarter of
        the next (at least ``_SUBSET_PAIRS``), down to one of at most ``2 * _SUBSET_PAIRS``. Every
        start is optimised on the smallest; the deterministic start, and a random one whose
        optimum there was better, then climb the levels. At each level the optimum of the level
        below is the start, its MAP (extended by the prediction ``f = K a``) starts Newton, and
        the Hessian of the level below (forward differences of its gradient, ``P`` cheap
        evaluations) seeds the bounded quasi-Newton search (:func:`_bounded_quasi_newton`), which
        then typically needs 3-5 evaluations. A refit starts the deterministic run on all pairs
        from the current hyperparameters instead.
        """
        starts = [x0]
        if self.n_restarts > 0 and rng is not None:
            if not np.all(np.isfinite(bounds)):
                raise ConfigError("random restarts need finite hyperparameter bounds.")
            starts += [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(self.n_restarts)]
        info["n_starts"] = len(starts)
        levels = _subset_levels(pairs, Z.shape[0])

        created = []  # (level, objective): evaluations are counted once the search is over

        def objective_at(level, f_warm=None, a_warm=None):
            level_pairs, points = levels[level]
            objective = _Evidence(self, kernel, Z if level == 0 else Z[points], level_pairs, f_warm, a_warm)
            created.append((level, objective))
            return objective

        results = []  # (result, objective on all pairs)
        if len(levels) == 1:
            for start in starts:
                objective = objective_at(0, f_init)
                results.append((_minimise(objective, start, bounds), objective))
        else:
            top = len(levels) - 1
            screened = []
            if not (refit and len(starts) == 1):  # a lone refit start needs no screening
                for start in starts:
                    objective = objective_at(top)
                    screened.append((_minimise(objective, start, bounds), objective))
            best = int(np.argmin([res.fun for res, _ in screened])) if screened else 0
            chosen = [0] if best == 0 or not np.isfinite(screened[best][0].fun) else [0, best]
            for i in chosen:
                from_current = i == 0 and refit
                if from_current:
                    x, below, climb = np.clip(x0, bounds[:, 0], bounds[:, 1]), objective_at(1), [0]
                else:
                    res, below = screened[i]
                    x = np.clip(np.asarray(res.x, dtype=float), bounds[:, 0], bounds[:, 1])
                    climb = range(top - 1, -1, -1)
                for level in climb:
                    a_warm = None
                    last = below.last
                    if not from_current and last is not None and np.array_equal(last[0], x):
                        a_warm = np.zeros(levels[level][1].shape[0])
                        a_warm[np.searchsorted(levels[level][1], levels[level + 1][1])] = last[1].a
                    # the evidence's curvature grows slowly with m (about m^(1/3) was measured);
                    # the quasi-Newton updates correct what this estimate gets wrong
                    growth = (levels[level][0].shape[0] / levels[level + 1][0].shape[0]) ** (1.0 / 3.0)
                    hessian = _hessian_fd(below, x, bounds) * growth
                    below = objective_at(level, f_init if level == 0 else None, a_warm)
                    res = _bounded_quasi_newton(below, x, hessian, bounds)
                    x = np.asarray(res.x, dtype=float)
                results.append((res, below))
        for level, objective in created:
            if level == 0:
                info["n_evals"] += objective.n_evals
                info["n_newton"] += objective.n_newton
            else:
                info["n_evals_subset"] += objective.n_evals

        best_x, best_val, best_solved, messages = None, np.inf, None, []
        for res, objective in results:
            messages.append(str(res.message))
            if np.isfinite(res.fun) and res.fun < best_val:
                best_x, best_val = np.asarray(res.x, dtype=float), float(res.fun)
                last = objective.last
                same = last is not None and np.array_equal(last[0], best_x)
                best_solved = (last[1], last[2]) if same else None
        if best_x is None:
            raise ModelFittingError(
                "every evaluation of the preference-model evidence failed; check the data and "
                "the kernel bounds (or fit with optimize=False)."
            )
        info["optimizer_message"] = "; ".join(messages)
        return best_x, best_solved

    # ---- prediction ----------------------------------------------------------------------
    @property
    def latent_(self) -> np.ndarray:
        """MAP latent values at the training points (n,)."""
        return self._require_fitted().f.copy()

    @property
    def state_(self) -> LaplaceState:
        """The Laplace solution at the training points."""
        return self._require_fitted()

    @property
    def K_train_(self) -> np.ndarray:
        """Prior covariance (n, n) at the (standardised) training inputs, including the nugget."""
        self._require_fitted()
        return self._K

    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Laplace posterior at the training points: mean (n,) and covariance (n, n) (Eq. 2.10c)."""
        state = self._require_fitted()
        return state.f.copy(), state.covariance(self._K)

    def predict(self, Xs: Any, full_cov: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Predictive latent mean (q,) and variance (q,) or covariance (q, q) (Eq. 3.4, 3.5)."""
        state = self._require_fitted()
        Zs = self._transform(Xs, "Xs")
        kappa = self.kernel_(self._Z, Zs)
        K_test = self.kernel_(Zs) if full_cov else self.kernel_.diag(Zs)
        return laplace_predictive(state, kappa, K_test, full_cov)

    def prob_prefer(self, Xa: Any, Xb: Any, chunk: int = 512) -> np.ndarray:
        """``p(Xa[i] > Xb[i] | D)`` (q,) from the joint predictive of each pair (Eq. 3.6)."""
        state = self._require_fitted()
        Za, Zb = self._transform(Xa, "Xa"), self._transform(Xb, "Xb")
        if Za.shape[0] != Zb.shape[0]:
            raise InvalidData(f"Xa has {Za.shape[0]} rows but Xb has {Zb.shape[0]}; give one row per pair.")
        out = np.empty(Za.shape[0])
        for start in range(0, Za.shape[0], chunk):
            sl = slice(start, start + chunk)
            ka, kb = self.kernel_(self._Z, Za[sl]), self.kernel_(self._Z, Zb[sl])
            mu_a, mu_b = ka.T @ state.a, kb.T @ state.a
            kab = np.diag(self.kernel_(Za[sl], Zb[sl]))
            var_diff = self.kernel_.diag(Za[sl]) + self.kernel_.diag(Zb[sl]) - 2.0 * kab
            if state.n_pairs:
                Va, Vb = state.project(ka), state.project(kb)
                var_diff = var_diff - np.sum((Va - Vb) ** 2, axis=0)
            out[sl] = predictive_preference(mu_a - mu_b, var_diff, self.noise_)
        return out

    def log_evidence(self, theta: Any = None, eval_gradient: bool = False):
        """Laplace log evidence (Eq. 2.12c) of the training data at ``theta``.

        ``theta`` = kernel theta (log space), plus ``log sigma_n`` as last entry if ``fit_noise``;
        ``None`` means the fitted values. Returns ``log Z`` or ``(log Z, gradient)``.
        The fitted model is not modified.
        """
        state = self._require_fitted()
        if theta is None:
            theta = self.kernel_.theta
            if self.fit_noise:
                theta = np.append(theta, np.log(self.noise_))
        logz, grad, _, _ = self._evidence(self.kernel_, self._Z, self.pairs_, theta, state.f, eval_gradient)
        return (logz, grad) if eval_gradient else logz

    # ---- serialisation -------------------------------------------------------------------
    def _params(self) -> dict:
        return {
            "noise": self.noise,
            "fit_noise": self.fit_noise,
            "noise_bounds": list(self.noise_bounds),
            "n_restarts": self.n_restarts,
            "standardize_x": self.standardize_x,
            "optimize": self.optimize,
            "newton_tol": self.newton_tol,
            "max_newton_iter": self.max_newton_iter,
            "jitter": self.jitter,
            "hyperprior": None if self.hyperprior is None else {k: list(v) for k, v in self.hyperprior.items()},
        }

    def to_dict(self) -> dict:
        """JSON-safe description: settings, initial kernel and (if fitted) data and solution."""
        d = {
            "type": "gp_preference",
            "params": self._params(),
            "kernel": None if self.kernel is None else self.kernel.to_dict(),
            "fitted": None,
        }
        if self._state is not None:
            d["fitted"] = {
                "kernel": self.kernel_.to_dict(),
                "noise": self.noise_,
                "X": self.X_train_.tolist(),
                "pairs": self.pairs_.tolist(),
                "a": self._state.a.tolist(),
                "scaler": None if self._scaler is None else self._scaler.to_dict(),
                "fit_info": self.fit_info_,
            }
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "GPPreference":
        """Rebuild a model written by :meth:`to_dict` (the posterior is re-factorised at the stored solution)."""
        if not isinstance(d, dict) or d.get("type") != "gp_preference":
            raise ConfigError("not a GPPreference dict (expected type 'gp_preference').")
        p = d["params"]
        model = cls(
            kernel=None if d.get("kernel") is None else Kernel.from_dict(d["kernel"]),
            noise=p["noise"], fit_noise=p["fit_noise"], noise_bounds=tuple(p["noise_bounds"]),
            n_restarts=p["n_restarts"], standardize_x=p["standardize_x"], optimize=p["optimize"],
            newton_tol=p["newton_tol"], max_newton_iter=p["max_newton_iter"], jitter=p["jitter"],
            hyperprior=p.get("hyperprior"),
        )
        fitted = d.get("fitted")
        if fitted:
            X = check_finite_2d(fitted["X"], "X")
            pairs = check_pairs(np.asarray(fitted["pairs"], dtype=np.int64).reshape(-1, 2), X.shape[0])
            kernel = Kernel.from_dict(fitted["kernel"])
            scaler = None if fitted.get("scaler") is None else Standardizer.from_dict(fitted["scaler"])
            Z = scaler.transform(X) if scaler is not None else X
            K, _ = model._gram(kernel, Z, False)
            noise = float(fitted["noise"])
            state = laplace_posterior(
                K, pairs, noise, tol=model.newton_tol, max_iter=model.max_newton_iter,
                a_init=np.asarray(fitted["a"], dtype=float),
            )
            model.kernel_, model.noise_ = kernel, noise
            model.X_train_, model.pairs_ = X, pairs
            model._scaler, model._Z, model._K, model._state = scaler, Z, K, state
            model.fit_info_ = dict(fitted.get("fit_info") or {})
        return model


class _Evidence:
    """``-log Z`` and its gradient at optimiser vectors ``x`` for fixed data, warm-started between calls.

    The MAP ``f`` moves little when the hyperparameters change (``a = K^-1 f`` moves a lot), so
    each call starts with an undamped Newton step from the previous call's ``f`` and continues
    with chord steps on that step's factorisation (:func:`_newton`): about two Cholesky
    factorisations per call. The first call starts the same way from ``K a_init`` (a coarser
    level's MAP) or ``f_init``, else cold. Calling again at the last ``x`` returns the cached
    values. The gradient contracts the kernel derivatives with one weight matrix
    (:func:`_gradient_weights`, ``Kernel._gradient_dot``) instead of building ``dK`` (n, n, P).
    """

    def __init__(self, model: GPPreference, kernel: Kernel, Z: np.ndarray, pairs: np.ndarray, f_init, a_init=None):
        self.model, self.kernel, self.Z, self.pairs, self.f_init = model, kernel, Z, pairs, f_init
        self.a_init = a_init
        self.last = None  # (x, state, K, -log Z, -gradient) of the latest successful evaluation
        self._At = None  # A^T, built on first use
        self.n_evals = 0
        self.n_newton = 0

    def evaluate(self, x: np.ndarray, eval_gradient: bool):
        """``(log Z, gradient or None, state, K, kernel)`` at ``x``."""
        model, pairs = self.model, self.pairs
        theta, noise = model._split(x, self.kernel)
        k = self.kernel.clone_with_theta(theta)
        K, _ = model._gram(k, self.Z, False)
        s = math.sqrt(2.0) * noise
        C = pair_cross_gram(K, pairs, pairs)
        f_only = False
        if self.last is not None:
            # the MAP f moves little with the hyperparameters (much less than a = K^-1 f does):
            # start with a Newton step from the previous f
            f, a, S, f_only = self.last[1].f, None, None, True
        elif self.a_init is not None:
            f, a, S, f_only = K @ self.a_init, None, None, True
        elif self.f_init is not None:
            f, a, S, f_only = self.f_init, None, None, True
        else:
            f, a, S = _start(K, pairs, s)
        if pairs.shape[0]:
            state = _newton(K, C, pairs, noise, f, a, S, model.newton_tol, model.max_newton_iter, f_only=f_only)
        else:
            state = _prior_state(K.shape[0], noise)
        self.n_newton += state.n_iter
        if not eval_gradient:
            return state.log_evidence, None, state, K, k
        if state.n_pairs == 0:
            return state.log_evidence, np.zeros(np.size(x)), state, K, k
        if self._At is None:
            self._At = _incidence(pairs, K.shape[0]).T.tocsr()
        G, noise_part = _gradient_weights(K, state, model.fit_noise, self._At)
        grad = k._gradient_dot(self.Z, G)  # sum_ik dK_p[i, k] G[i, k] without the (n, n, P) tensor
        if noise_part is not None:
            grad = np.append(grad, noise_part)
        return state.log_evidence, grad, state, K, k

    def __call__(self, x: np.ndarray):
        if self.last is not None and np.array_equal(self.last[0], x):
            return self.last[3], self.last[4]
        self.n_evals += 1
        try:
            logz, grad, state, K, _ = self.evaluate(x, True)
        except ModelFittingError:
            return np.inf, np.zeros_like(x)
        if not (np.isfinite(logz) and np.all(np.isfinite(grad))):
            return np.inf, np.zeros_like(x)
        value, grad = -logz, -grad
        if self.model.hyperprior is not None:
            log_p, grad_p = hyperprior_log_density(self.model.hyperprior, self.kernel.hyperparameter_names, x)
            value, grad = value - log_p, grad - grad_p
        self.last = (np.array(x, dtype=float), state, K, value, grad)
        return value, grad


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
    objective: _Evidence, x0: np.ndarray, H0: np.ndarray, bounds: np.ndarray,
    decrease_tol: float = _QN_DECREASE_TOL, max_iter: int = 50,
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


def _subset_levels(pairs: np.ndarray, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Nested pair subsets for the coarse-to-fine search: ``[(pairs_l, points_l)]``, level 0
    being all pairs on all ``n`` points; each further level holds an evenly spread quarter (at
    least ``_SUBSET_PAIRS``) of the previous level's pairs, until at most ``2 * _SUBSET_PAIRS``
    remain. ``points_l`` are the sorted indices of the points level ``l`` compares, and
    ``pairs_l`` index into them."""
    levels = [(pairs, np.arange(n))]
    current = pairs  # in the original point indices
    while current.shape[0] > 2 * _SUBSET_PAIRS:
        size = max(current.shape[0] // 4, _SUBSET_PAIRS)
        rows = np.unique(np.linspace(0, current.shape[0] - 1, size).round().astype(np.int64))
        current = current[rows]
        points = np.unique(current.ravel())
        levels.append((np.searchsorted(points, current), points))
    return levels


_HYPERPRIOR_KEYS = ("lengthscale", "variance")

#: Gamma(concentration 2, rate 0.5) on every lengthscale of standardised inputs (mode 2, mean 4), the optional
#: weak prior of ``hyperprior={"lengthscale": WEAK_LENGTHSCALE_PRIOR}`` (``outcome_model.lengthscale_prior``).
#: As a density of theta = log l it is ``2 theta - 0.5 e^theta``: highest at l = 4, 2 nats per e-fold below, and
#: falling doubly exponentially above. The plain evidence of smooth utilities keeps rising along the ridge
#: l, sigma_f^2 -> inf (the linear limit), which the fit follows until sigma_f^2 reaches its bound; the prior keeps
#: the lengthscales from the far end of that ridge. Chosen on
#: seeds 100-139 of ``benchmarks/bench_preference_gp.py``'s problem (whose reported seeds are 0-4): held-out pair
#: accuracy +1.2-1.9 points at N = 25, +0.1-0.25 at N = 100-200, within +-0.02 points at N = 400-800 (random
#: and consecutive pairs, 30-40 seeds each).
WEAK_LENGTHSCALE_PRIOR = (2.0, 0.5)


def _check_hyperprior(hyperprior: Any) -> dict | None:
    if hyperprior is None:
        return None
    if not isinstance(hyperprior, dict) or not hyperprior:
        raise ConfigError(f"hyperprior must be None or a dict like {{'lengthscale': (2.4, 2.7)}}, got {hyperprior!r}.")
    out = {}
    for key, value in hyperprior.items():
        if key not in _HYPERPRIOR_KEYS:
            raise ConfigError(f"unknown hyperprior key {key!r}; valid: {', '.join(_HYPERPRIOR_KEYS)}.")
        try:
            concentration, rate = (float(v) for v in value)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"hyperprior[{key!r}] must be (concentration, rate), got {value!r}.") from exc
        if not (concentration > 0 and rate > 0 and math.isfinite(concentration) and math.isfinite(rate)):
            raise ConfigError(f"hyperprior[{key!r}] needs a positive, finite concentration and rate, got {value!r}.")
        out[key] = (concentration, rate)
    return out


def hyperprior_log_density(hyperprior: dict, names: list[str], x: Any) -> tuple[float, np.ndarray]:
    """``log p(x)`` (up to a constant) and its gradient for log-space hyperparameters ``x``.

    A Gamma(``alpha``, ``beta``) prior on a natural-unit value ``l = e^x`` is, as a density of
    ``x``, ``alpha x - beta e^x + const`` (Jacobian included), with gradient ``alpha - beta e^x``.
    It applies to the entries whose ``names`` contain a key of ``hyperprior``; entries beyond
    ``names`` (``log sigma_n``) get none.
    """
    x = np.asarray(x, dtype=float)
    log_p, grad = 0.0, np.zeros_like(x)
    for i, name in enumerate(names):
        for key, (alpha, beta) in hyperprior.items():
            if key in name:
                log_p += alpha * x[i] - beta * math.exp(x[i])
                grad[i] += alpha - beta * math.exp(x[i])
    return float(log_p), grad


def predictive_preference(mean_diff: Any, var_diff: Any, noise: float) -> np.ndarray:
    """Eq. 3.6: ``Phi(mean_diff / sqrt(2 sigma_n^2 + var_diff))``, ``var_diff = S_rr + S_ss - 2 S_rs``."""
    var_diff = np.maximum(np.asarray(var_diff, dtype=float), 0.0)
    return ndtr(np.asarray(mean_diff, dtype=float) / np.sqrt(2.0 * noise * noise + var_diff))

