r"""The approximate (Laplace) evidence of the preference GP and its analytic gradient (Eq. 2.12).

``log Z = -S(f_MAP) - 1/2 log|B|`` (Eq. 2.12c, :attr:`LaplaceState.log_evidence`).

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
central finite differences of ``log Z`` in the tests. The formulas hold for any likelihood of
``z = d / s`` with ``s`` proportional to ``sigma_n`` (probit, logit; :mod:`prefgrasp_core.gp.likelihoods`).

With a tie band ``b = delta / s`` the likelihood also depends on ``psi = log delta``. In general, for a
likelihood parameter ``psi`` at fixed ``f`` with per-row derivatives ``l_psi``, ``g_psi`` (of the
gradient ``r / s``) and ``w_psi`` (of the weights), ``d log Z / d psi = sum l_psi - 1/2 sum_k
(A Sigma A^T)_kk w_psi,k + g_f^T Sigma A^T g_psi``; with ``d b / d psi = b``:

.. math:: \frac{\partial \log Z}{\partial \log \delta}
          = b \sum_k l_{b,k} - \tfrac{b}{2} \sum_k e_k h_{b,k} / h_k + g_f^T \Sigma A^T (b\, r_b / s),

and, since ``b`` scales as ``1 / sigma_n`` like ``z``, the ``log sigma_n`` derivative above loses
exactly this term.

The gradient contracts the kernel derivatives with a single weight matrix
``G = (a/2 + v) a^T - R/2`` (:func:`_gradient_weights`); the built-in kernels compute
``sum_ik dK_p[i, k] G[i, k]`` one hyperparameter at a time (squared distances of one input
dimension at a time), never the (n, n, P) tensor. The trace term needs ``B^-1`` explicitly,
once per evaluation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from prefgrasp_core.errors import ModelFittingError
from prefgrasp_core.gp.hyperprior import hyperprior_log_density
from prefgrasp_core.gp.kernels import Kernel
from prefgrasp_core.gp.laplace import _newton, _start
from prefgrasp_core.gp.laplace_state import LaplaceState, _prior_state
from prefgrasp_core.gp.likelihoods import Likelihood
from prefgrasp_core.gp.probit import _incidence, _scatter, pair_cross_gram

if TYPE_CHECKING:
    from prefgrasp_core.gp.preference import GPPreference

__all__ = ["laplace_evidence_gradient"]


def _gradient_weights(K: np.ndarray, state: LaplaceState, noise_gradient: bool, At=None, band_gradient=False):
    """``G`` (n, n) with ``d log Z / d theta_p = sum_ik dK_p[i, k] G[i, k]``, the noise derivative
    (or None) and the ``log delta`` derivative (or None; ``band_gradient`` needs a tie band).

    ``G = (a/2 + v) a^T - R/2`` collects the three terms of the module docstring's formula;
    ``R = A^T Q A`` with ``Q = diag(sqrt w) B^-1 diag(sqrt w)`` is formed once from the
    explicit ``B^-1`` that the trace term needs anyway.
    """
    n, m = state.n_points, state.n_pairs
    pairs, sw, a = state.pairs, state.sqrt_w, state.a
    s = state.likelihood.scale(state.noise)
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
    band_part = None
    if state.likelihood.tie_band is not None and (band_gradient or noise_gradient):
        rl = state.row_likelihood()
        b = rl.b
        l_b, r_b, h_b = rl.band_terms(state.z)
        e_over_h = np.divide(e, state.h, out=np.zeros(m), where=state.h > 1e-300)
        qb = _scatter(b * r_b / s, pairs, n)
        Kqb = K @ qb
        band_part = float(b * np.sum(l_b) - 0.5 * b * np.sum(e_over_h * h_b) + g_f @ (Kqb - K @ (R @ Kqb)))
    if not noise_gradient:
        return G, None, band_part
    z, r, h = state.z, state.r, state.h
    explicit = -np.sum(r * z) + 0.5 * np.sum(e * (z * dh_over_h + 2.0))
    q = _scatter((h * z - r) / s, pairs, n)
    Kq = K @ q
    sigma_q = Kq - K @ (R @ Kq)
    noise_part = float(explicit + g_f @ sigma_q)
    if band_part is not None:
        noise_part -= band_part  # b scales as 1 / sigma_n like z: its share of the noise derivative
    return G, noise_part, band_part if band_gradient else None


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
    G, noise_part, _ = _gradient_weights(K, state, noise_gradient)
    grad = np.tensordot(G, dK, axes=([0, 1], [0, 1]))
    return grad if noise_part is None else np.append(grad, noise_part)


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

    def __init__(
        self,
        model: GPPreference,
        kernel: Kernel,
        Z: np.ndarray,
        pairs: np.ndarray,
        f_init,
        a_init=None,
        tie: np.ndarray | None = None,
        banded: bool = False,
    ):
        """``pairs`` (m, 2) are the rows, ``tie`` (m,) marks the tie rows (None: all strict); ``banded``: the
        model's likelihood has a tie band (its data hold ties, even where this subset of rows has none)."""
        self.model, self.kernel, self.Z, self.pairs, self.f_init = model, kernel, Z, pairs, f_init
        self.a_init = a_init
        self.tie, self.banded = tie, banded
        # (x, state, K, -log Z, -gradient) of the latest successful evaluation
        self.last: tuple[np.ndarray, LaplaceState, np.ndarray, float, np.ndarray] | None = None
        self._At = None  # A^T, built on first use
        self.n_evals = 0
        self.n_newton = 0

    def evaluate(self, x: np.ndarray, eval_gradient: bool):
        """``(log Z, gradient or None, state, K, kernel)`` at ``x``."""
        model, pairs = self.model, self.pairs
        theta, noise, band = model._split(x, self.kernel, self.banded)
        k = self.kernel.clone_with_theta(theta)
        K, _ = model._gram(k, self.Z, False)
        rl = Likelihood(model.likelihood, band).bind(self.tie, noise)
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
            f, a, S = _start(K, pairs, rl)
        if pairs.shape[0]:
            state = _newton(K, C, pairs, rl, f, a, S, model.newton_tol, model.max_newton_iter, f_only=f_only)
        else:
            state = _prior_state(K.shape[0], noise, rl.likelihood)
        self.n_newton += state.n_iter
        if not eval_gradient:
            return state.log_evidence, None, state, K, k
        if state.n_pairs == 0:
            return state.log_evidence, np.zeros(np.size(x)), state, K, k
        if self._At is None:
            self._At = _incidence(pairs, K.shape[0]).T.tocsr()
        fit_band = self.banded and model.fit_tie_band
        G, noise_part, band_part = _gradient_weights(K, state, model.fit_noise, self._At, fit_band)
        grad = k._gradient_dot(self.Z, G)  # sum_ik dK_p[i, k] G[i, k] without the (n, n, P) tensor
        if noise_part is not None:
            grad = np.append(grad, noise_part)
        if band_part is not None:
            grad = np.append(grad, band_part)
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
