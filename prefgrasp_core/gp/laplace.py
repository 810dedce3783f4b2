r"""The Laplace/Newton solve for the MAP latent utilities of the preference GP (Eq. 2.8-2.11).

Thesis §2.1.2 (Eq. 2.7-2.12) and §3.1.2 (Eq. 3.3-3.6); the likelihood terms are in
:mod:`prefgrasp_core.gp.probit`, the solved state in :mod:`prefgrasp_core.gp.laplace_state`.

``N`` points carry latent utilities ``f ~ N(0, K)``; each of the ``M`` preferences is a row
``[v_k, u_k]`` of ``pairs`` (M, 2), ``z = A f / s``, ``s = sqrt(2) sigma_n``. The likelihood derivatives are

.. math:: \nabla \log p(D|f) = A^T r / s, \qquad
          \Gamma = -\nabla^2 \log p(D|f) = A^T \mathrm{diag}(w) A, \quad w = h(z) / s^2 \ge 0.

* Newton step (Eq. 2.9, 2.10) ``f' = Sigma (Gamma f + grad log p(D|f))``, tracked together with
  ``a = K^-1 f`` via ``a' = b - L^T B^-1 L K b`` (``b = Gamma f + grad log p``) and ``f' = K a'``,
  with step halving on ``S(f) = -sum_k log Phi(z_k) + 1/2 a^T K a`` and stopping when the Newton
  decrement ``lambda^2 = grad S^T H^-1 grad S = ||f' - f||_H^2`` (the affine-invariant gradient
  norm; ``lambda^2 / 2`` estimates ``S(f) - S(f_MAP)``) satisfies ``lambda^2 <= tol^2 (1 + |S|)``.
  The stopping rule is strict because ``log|B|`` depends on ``f`` to first order: an error
  ``lambda`` in ``f`` moves ``log Z`` by ``O(lambda)``, which would make the evidence noisy
  for the hyperparameter optimiser;
* predictive (Eq. 3.4, 3.5) ``mu* = kappa^T a``,
  ``Sigma* = K** - kappa^T L^T B^-1 L kappa`` (``= K** - kappa^T (K + Gamma^-1)^-1 kappa``).

The cost drivers are ``O(m^3)`` factorisations of ``B``. A Laplace solve warm-started from a nearby
MAP (the previous evidence evaluation's, or the state before a preference was added) takes one Newton
step and then *chord* steps, Newton steps that reuse that step's factor (``O(n^2 + m^2)`` each,
converging linearly while ``Gamma`` changes little); one more factorisation at the point reached
confirms the decrement criterion and is the factor the state keeps. Adding preferences to a solved
state extends its factor by a block instead of refactorising (:func:`laplace_add_pairs`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg

from prefgrasp_core.errors import ConfigError, InvalidData, ModelFittingError
from prefgrasp_core.gp.growing_cholesky import extend_cholesky
from prefgrasp_core.gp.laplace_state import LaplaceState, _prior_state
from prefgrasp_core.gp.likelihoods import PROBIT, Likelihood, RowLikelihood
from prefgrasp_core.gp.linalg import check_finite_1d, cholesky_jitter
from prefgrasp_core.gp.probit import _diff, _scatter, pair_cross_gram
from prefgrasp_core.validation import as_pairs, as_ties

__all__ = ["check_pairs", "laplace_add_pairs", "laplace_posterior", "laplace_predictive"]

_ARMIJO = 1e-4
_MAX_HALVINGS = 40
_FLOOR = 1e-8  # relative decrement below which stagnation is attributed to rounding
_CHORD_START = 1e-2  # relative Newton decrement below which chord steps take over
_MAX_CHORD = 20
_CHORD_RATE = 0.1  # chord steps stop unless each shrinks the decrement this much (else refactorising pays)

#: Preferences (m, 2) of ``[winner, loser]`` rows into ``n`` points, as int64
#: (:func:`prefgrasp_core.validation.as_pairs`; the old name, kept for callers).
check_pairs = as_pairs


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


def _objective(f: np.ndarray, a: np.ndarray, pairs: np.ndarray, rl: RowLikelihood) -> float:
    return float(-np.sum(rl.log_lik(_diff(f, pairs) / rl.s)) + 0.5 * a @ f)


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
    """Block Cholesky: the lower factor of ``[[L11 L11^T, B12], [B12^T, B22]]`` from ``L11``
    (:func:`~prefgrasp_core.gp.growing_cholesky.extend_cholesky`); ``O(m^2 k)`` for ``k`` new rows."""
    return extend_cholesky(L11, B12, B22)[0]


def _factorise(K, C, pairs, rl, f, chol=None):
    """Likelihood terms, the Cholesky factor of ``B`` at ``f`` (``chol`` if given) and the Newton
    target ``(a', f')``."""
    n = f.shape[0]
    s = rl.s
    Af = _diff(f, pairs)
    z = Af / s
    log_cdf, r, h, dh = rl.terms(z)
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


def laplace_posterior(
    K: Any,
    pairs: Any,
    noise: float,
    f_init: Any = None,
    tol: float = 1e-8,
    max_iter: int = 100,
    a_init: Any = None,
    ties: Any = None,
    likelihood: Likelihood | None = None,
) -> LaplaceState:
    """Newton's method for the MAP latent values and the Laplace approximation (Eq. 2.9, 2.10).

    Args:
        K: prior covariance (n, n) at the compared points (not inverted; may be singular).
        pairs: preferences (m, 2) ``[winner, loser]``; ``m == 0`` (and no ties) returns the prior.
        noise: ``sigma_n`` (> 0) of Eq. 2.7.
        ties: "equal" answers (t, 2) ``[i, j]``; they need a ``likelihood`` with a tie band. The state's
            rows are ``pairs`` followed by ``ties`` (``state.tie`` marks them).
        likelihood: per-comparison likelihood (:mod:`prefgrasp_core.gp.likelihoods`); default the
            two-outcome probit of Eq. 2.7.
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
    pairs, rl = comparison_rows(pairs, ties, n, _check_noise(noise), likelihood)
    if pairs.shape[0] == 0:
        return _prior_state(n, rl.noise, rl.likelihood)
    if a_init is not None:
        a_init = check_finite_1d(a_init, "a_init", n)
    elif f_init is not None:
        f_init = check_finite_1d(f_init, "f_init", n)
    C = pair_cross_gram(K, pairs, pairs)
    if a_init is None and f_init is not None:
        return _newton(K, C, pairs, rl, f_init, None, None, tol, max_iter, f_only=True)
    f, a, S = _start(K, pairs, rl, a_init)
    return _newton(K, C, pairs, rl, f, a, S, tol, max_iter)


def comparison_rows(
    pairs: Any, ties: Any, n: int, noise: float, likelihood: Likelihood | None = None
) -> tuple[np.ndarray, RowLikelihood]:
    """The rows ``[pairs; ties]`` (m + t, 2) of one problem and the likelihood bound to them.

    Raises:
        InvalidPreference: bad ``pairs`` or ``ties`` (:func:`~prefgrasp_core.validation.as_pairs`).
        ConfigError: ties given to a likelihood without a tie band.
    """
    likelihood = PROBIT if likelihood is None else likelihood
    pairs = as_pairs(pairs, n)
    ties = as_ties(ties, n)
    if ties.shape[0] == 0:
        return pairs, likelihood.bind(None, noise)
    tie = np.concatenate([np.zeros(pairs.shape[0], dtype=bool), np.ones(ties.shape[0], dtype=bool)])
    return np.vstack([pairs, ties]), likelihood.bind(tie, noise)


def _start(K, pairs, rl, a_init=None):
    """Newton's start ``(f, a, S)``: ``f = K a_init`` if that beats the cold start ``f = 0``
    (``S = m log 2`` for the two-outcome likelihoods), else the cold start."""
    n = K.shape[0]
    cold = rl.cold_objective(pairs.shape[0])
    if a_init is not None:
        f0 = K @ a_init
        S0 = _objective(f0, a_init, pairs, rl)
        if S0 < cold:
            return f0, a_init, S0
    return np.zeros(n), np.zeros(n), cold


def _newton(K, C, pairs, rl, f, a, S, tol, max_iter, first_chol=None, f_only=False):
    """Damped Newton iterations from ``(f, a)`` with ``S = S(f)``.

    ``first_chol`` is the factor of ``B`` at the start if the caller already has it. With
    ``f_only`` the start's ``a`` and ``S`` are unknown (``f`` is a warm start from another
    covariance): the first, undamped Newton step needs only ``f`` and is kept if it beats the
    cold start (:func:`_warm_start_step`). After a full step taken close to the optimum
    (``lambda^2 <= _CHORD_START (1 + |S|)``) the iteration continues with chord steps
    (:func:`_chord_steps`), which reuse the factor just computed; the factorisation at the point
    they reach confirms convergence (and is the one the state needs anyway), so a solve typically
    costs two factorisations.
    """
    n_steps, n_factor, converged, dec2_prev = 0, 0, False, np.inf
    chol = first_chol
    if f_only:
        factors, a_new, f_new = _factorise(K, C, pairs, rl, f, chol)
        n_factor += chol is None
        chol = None
        f, a, S, n_steps = _warm_start_step(K, pairs, rl, factors, a_new, f_new, tol, max_iter)
    while True:
        factors, a_new, f_new = _factorise(K, C, pairs, rl, f, chol)
        n_factor += chol is None
        chol = None
        df, da, dec2 = _newton_decrement(f, a, f_new, a_new, factors[6], pairs)
        scale = 1.0 + abs(S)
        if _newton_converged(dec2, dec2_prev, scale, tol):
            converged = True
            break
        if n_steps >= max_iter:
            break
        t, S_t = _newton_line_search(f, a, S, df, da, dec2, pairs, rl)
        if t is None:
            # no further decrease representable in floating point: we are at the optimum up
            # to rounding if the decrement is tiny, otherwise report non-convergence
            converged = dec2 <= _FLOOR * scale
            break
        f, a, S = f + t * df, a + t * da, S_t
        n_steps += 1
        dec2_prev = dec2
        if t == 1.0 and dec2 <= _CHORD_START * scale and n_steps < max_iter:
            f, a, S, n_chord = _chord_steps(K, pairs, rl, f, a, S, factors, tol, max_iter - n_steps)
            n_steps += n_chord
            if n_chord:
                dec2_prev = np.inf  # the next decrement is not a Newton step's successor
    return _solved_state(C, pairs, rl, f, a, factors, dec2, n_steps, converged, n_factor)


def _warm_start_step(K, pairs, rl, factors, a_new, f_new, tol, max_iter):
    """The undamped Newton step from a warm start ``f`` (``a``, ``S`` unknown) and chord steps after it,
    or the cold start ``f = 0`` if the step does not beat it. Returns ``(f, a, S, steps taken)``."""
    S_new = _objective(f_new, a_new, pairs, rl) if np.all(np.isfinite(f_new)) else np.inf
    cold = rl.cold_objective(pairs.shape[0])
    if S_new < cold:
        # the Hessian at the warm start is close to the one here: finish with chord steps
        return _chord_steps(K, pairs, rl, f_new, a_new, S_new, factors, tol, max_iter)
    return np.zeros_like(f_new), np.zeros_like(f_new), cold, 0


def _newton_decrement(f, a, f_new, a_new, sw, pairs):
    """The Newton step ``(df, da)`` and its decrement ``lambda^2 = da^T df + ||L df||^2``."""
    df, da = f_new - f, a_new - a
    Ldf = sw * _diff(df, pairs)
    dec2 = float(da @ df + Ldf @ Ldf)
    if not (np.isfinite(dec2) and np.all(np.isfinite(f_new))):
        raise ModelFittingError(
            "the Newton iteration for the preference posterior produced non-finite values; "
            "check the kernel hyperparameters (variance far too large?) and the noise."
        )
    return df, da, dec2


def _newton_converged(dec2: float, dec2_prev: float, scale: float, tol: float) -> bool:
    if dec2 <= tol * tol * scale:
        return True
    # Newton converges quadratically; a decrement that stops shrinking this close to
    # the optimum is the rounding floor of its computation, not a real residual
    return dec2 <= _FLOOR * scale and dec2 > 0.25 * dec2_prev


def _newton_line_search(f, a, S, df, da, dec2, pairs, rl):
    """Step halving along ``(df, da)`` until Armijo holds: ``(t, S(f + t df))``, or ``(None, None)``."""
    s = rl.s
    Af, Adf = _diff(f, pairs), _diff(df, pairs)
    af, cross, dd = a @ f, a @ df + da @ f, da @ df
    t = 1.0
    for _ in range(_MAX_HALVINGS):
        S_t = float(-np.sum(rl.log_lik((Af + t * Adf) / s)) + 0.5 * (af + t * cross + t * t * dd))
        if S_t <= S - _ARMIJO * t * dec2:
            return t, S_t
        t *= 0.5
    return None, None


def _solved_state(C, pairs, rl, f, a, factors, dec2, n_steps, converged, n_factor) -> LaplaceState:
    z, log_cdf, r, h, dh, w, sw, Lb = factors
    return LaplaceState(
        f=f,
        a=a,
        pairs=pairs,
        noise=rl.noise,
        z=z,
        log_cdf=log_cdf,
        r=r,
        h=h,
        dh=dh,
        w=w,
        sqrt_w=sw,
        gram=C,
        chol_B=Lb,
        logdet_B=float(2.0 * np.sum(np.log(np.diag(Lb)))),
        objective=_objective(f, a, pairs, rl),
        decrement=dec2,
        n_iter=n_steps,
        converged=converged,
        n_factor=n_factor,
        tie=rl.tie,
        likelihood=rl.likelihood,
    )


def _chord_steps(K, pairs, rl, f, a, S, factors, tol, max_steps, decrement=None):
    """Newton steps with the Hessian ``K^-1 + Gamma_0`` of an earlier point (its ``B`` factor in
    ``factors``): ``da = -(u - L0^T B0^-1 L0 K u)``, ``df = K da`` for the gradient
    ``u = a - A^T r / s`` of ``S`` at ``f``. ``O(n^2 + m^2)`` each instead of ``O(m^3)``; they
    converge linearly, fast when ``Gamma`` has changed little. Stops when ``-u^T df`` (the
    decrement for that Hessian) is below the Newton tolerance, or when a step fails to decrease
    ``S`` or to shrink the decrement by ``_CHORD_RATE``. Returns ``(f, a, S, steps taken)``; a list given as
    ``decrement`` receives the decrement at the returned point when it was computed there (nothing otherwise).
    """
    n = f.shape[0]
    s = rl.s
    sw, Lb = factors[6], factors[7]
    dec_prev, steps = np.inf, 0
    while steps < min(max_steps, _MAX_CHORD):
        Af = _diff(f, pairs)
        r = rl.terms(Af / s)[1]
        u = a - _scatter(r / s, pairs, n)
        t, info = scipy.linalg.lapack.dpotrs(Lb, sw * _diff(K @ u, pairs), lower=1)
        if info != 0:
            break
        da = _scatter(sw * t, pairs, n) - u
        df = K @ da
        dec = -float(u @ df)
        if not np.isfinite(dec) or dec <= tol * tol * (1.0 + abs(S)) or dec > _CHORD_RATE * dec_prev:
            if decrement is not None and np.isfinite(dec):
                decrement.append(dec)
            break
        S_new = _objective(f + df, a + da, pairs, rl)
        if not S_new <= S:
            if decrement is not None:
                decrement.append(dec)
            break
        f, a, S, dec_prev = f + df, a + da, S_new, dec
        steps += 1
    return f, a, S, steps


def laplace_add_pairs(
    K: Any, state: LaplaceState, new_pairs: Any, tol: float = 1e-8, max_iter: int = 100, new_ties: Any = None
) -> LaplaceState:
    """The Laplace posterior after appending ``new_pairs`` (k, 2) (then ``new_ties``) to ``state.pairs``, same
    ``K``, noise and likelihood.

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
        new_ties: "equal" answers to append after ``new_pairs`` (needs ``state.likelihood`` with a band).
    """
    start = _extended_start(K, state, new_pairs, new_ties)
    if start is None:
        return state
    pairs, rl, C, S, _, chol = start
    K = np.asarray(K, dtype=float)
    f, a = state.f, state.a
    return _newton(K, C, pairs, rl, f, a, S, tol, max_iter, first_chol=chol)


def _extended_start(K: Any, state: LaplaceState, new_pairs: Any, new_ties: Any = None, gram: Any = None):
    """What a solve after appending ``new_pairs`` (then ``new_ties``) to ``state`` starts from, at ``state``'s
    MAP: ``(pairs (m, 2), row likelihood, gram C (m, m), objective S, sqrt w (m,), factor of B (m, m))`` with the
    old rows' weights and factor kept and one block appended (:func:`_extend_cholesky`, ``O(m^2 k)``); None when
    nothing is appended. ``gram``: a :class:`~prefgrasp_core.gp.growing_cholesky.GrowingMatrix` holding
    ``state.gram`` in which C grows in place (default: a new array)."""
    K = np.asarray(K, dtype=float)
    n = state.n_points
    if K.shape != (n, n):
        raise InvalidData(f"K has shape {K.shape} but the state is for {n} points.")
    new_pairs, new_rl = comparison_rows(new_pairs, new_ties, n, state.noise, state.likelihood)
    k = new_pairs.shape[0]
    if k == 0:
        return None
    m0 = state.n_pairs
    rl = state.row_likelihood().extend(m0, new_rl._tie_rows(k))
    pairs = np.vstack([state.pairs, new_pairs])
    C_new = pair_cross_gram(K, new_pairs, pairs)  # (k, m0 + k)
    if gram is not None and gram.holds(state.gram) and state.gram.shape[0] == m0:
        C = gram.extended(m0, C_new[:, :m0].T, C_new[:, m0:])
    else:
        C = np.empty((m0 + k, m0 + k))
        C[:m0, :m0] = state.gram
        C[m0:, :] = C_new
        C[:m0, m0:] = C_new[:, :m0].T
    s = rl.s
    log_new, _, h_new, _ = new_rl.terms(_diff(state.f, new_pairs) / s)
    sw_new = np.sqrt(h_new) / s
    B12 = state.sqrt_w[:, None] * C[:m0, m0:] * sw_new[None, :]
    B22 = sw_new[:, None] * C[m0:, m0:] * sw_new[None, :] + np.eye(k)
    chol = _extend_cholesky(state.chol_B, B12, B22)
    S = state.objective - float(np.sum(log_new))
    return pairs, rl, C, S, np.concatenate([state.sqrt_w, sw_new]), chol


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
