r"""Keeping a Laplace solution of the preference GP (Eq. 2.8-2.11) valid as points and comparisons arrive.

Two updates, both with the kernel hyperparameters fixed:

* :func:`extend_points` — new points that are in no comparison yet. Their likelihood terms are absent, so the MAP
  of the old points is unchanged and ``a = K^-1 f`` is 0 at the new ones; their ``f`` is the predictive mean
  ``kappa^T a`` (Eq. 3.4) and ``B = I + L K L^T`` (M, M), which involves only compared points, keeps its factor.
  Exact, ``O(n q)`` for ``q`` new points.
* :func:`add_comparisons` — new preferences (or ties) appended to a state. The factor of ``B`` is extended by a
  block for the new rows (:func:`~prefgrasp_core.gp.growing_cholesky.extend_cholesky`, ``O(m^2 k)``), and the MAP
  is found by chord steps with that factor (``O(n^2 + m^2)`` each; :mod:`prefgrasp_core.gp.laplace`): Newton
  steps whose Hessian ``K^-1 + Gamma_0`` keeps the old comparisons' weights ``w`` where they were factorised. The
  MAP meets the same decrement tolerance as a full solve; the state's Hessian (its ``w`` and ``chol_B``, hence the
  posterior covariance Eq. 2.10c and ``log|B|``) is the one at the weights factorised, which differ from the
  weights at the new MAP by the change of ``f`` since then. When the chord steps stall (the weights have moved
  too far), the solve continues with full Newton steps, which refactorise at the MAP. The caller refactorises
  at its hyperparameter refits anyway (:meth:`prefgrasp_core.gp.preference.GPPreference.fit`); where the exact
  Laplace covariance matters (the Eq. 3.7 information gain compares posteriors), :func:`refresh_hessian`
  refactorises once at the MAP.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import scipy.linalg

from prefgrasp_core.errors import InvalidData
from prefgrasp_core.gp.growing_cholesky import GrowingMatrix
from prefgrasp_core.gp.laplace import _chord_steps, _extended_start, _factorise, _newton, _objective, _solved_state
from prefgrasp_core.gp.laplace_state import LaplaceState
from prefgrasp_core.gp.probit import _diff, _scatter

__all__ = ["extend_points", "add_comparisons", "refresh_hessian"]


def extend_points(state: LaplaceState, K_cross: np.ndarray) -> LaplaceState:
    """The same solution on ``n + q`` points, the ``q`` new ones in no comparison.

    Args:
        state: a Laplace solution on ``n`` points.
        K_cross: prior covariance (n, q) between the old and the new points.
    """
    K_cross = np.asarray(K_cross, dtype=float)
    n = state.n_points
    if K_cross.ndim != 2 or K_cross.shape[0] != n:
        raise InvalidData(f"K_cross must be (n, q) with n = {n} points of the state, got {K_cross.shape}.")
    q = K_cross.shape[1]
    if q == 0:
        return state
    f = np.concatenate([state.f, K_cross.T @ state.a])
    return dataclasses.replace(state, f=f, a=np.concatenate([state.a, np.zeros(q)]))


def add_comparisons(
    K: Any,
    state: LaplaceState,
    new_pairs: Any,
    new_ties: Any = None,
    tol: float = 1e-8,
    max_iter: int = 100,
    gram: GrowingMatrix | None = None,
) -> LaplaceState:
    """The Laplace solution after appending ``new_pairs`` (k, 2) and then ``new_ties`` (t, 2) to ``state``'s rows,
    ``K`` (n, n), noise and likelihood unchanged (see the module docstring for what is kept of the old Hessian).

    Returns a state whose ``f`` and ``a`` are the MAP to the decrement tolerance ``tol`` of
    :func:`~prefgrasp_core.gp.laplace.laplace_posterior`; ``n_factor`` counts the full factorisations of ``B`` (0
    when the chord steps converged). ``gram``: a buffer holding ``state.gram`` in which the gram of the comparisons
    grows in place (:class:`~prefgrasp_core.gp.growing_cholesky.GrowingMatrix`; default: a new array).
    """
    start = _extended_start(K, state, new_pairs, new_ties, gram)
    if start is None:
        return state
    pairs, rl, C, S, sw, chol = start
    K = np.asarray(K, dtype=float)
    s, f, a = rl.s, state.f, state.a
    factors = (None, None, None, None, None, None, sw, chol)  # what the chord steps read: sqrt w and the factor
    last: list[float] = []
    f, a, S, steps = _chord_steps(K, pairs, rl, f, a, S, factors, tol, max_iter, decrement=last)
    dec = last[0] if last else _chord_decrement(K, pairs, rl, f, a, sw, chol)
    if not dec <= tol * tol * (1.0 + abs(S)):  # stalled: full Newton steps from here (they refactorise)
        return _newton(K, C, pairs, rl, f, a, S, tol, max_iter)
    z = _diff(f, pairs) / s
    log_lik, r, _, dh = rl.terms(z)
    w = sw * sw
    return LaplaceState(
        f=f,
        a=a,
        pairs=pairs,
        noise=rl.noise,
        z=z,
        log_cdf=log_lik,
        r=r,
        h=w * s * s,  # the weights of the Hessian kept, consistent with chol_B
        dh=dh,
        w=w,
        sqrt_w=sw,
        gram=C,
        chol_B=chol,
        logdet_B=float(2.0 * np.sum(np.log(np.diag(chol)))),
        objective=_objective(f, a, pairs, rl),
        decrement=dec,
        n_iter=steps,
        converged=True,
        n_factor=0,
        tie=rl.tie,
        likelihood=rl.likelihood,
        hessian_at_map=False,
    )


def refresh_hessian(K: Any, state: LaplaceState) -> LaplaceState:
    """``state`` with its Hessian (weights, factor of ``B``, ``log|B|``) recomputed at its ``f``: one
    factorisation, ``O(m^3)``. A state whose Hessian is at its MAP already is returned as it is."""
    if state.hessian_at_map or state.n_pairs == 0:
        return state
    K = np.asarray(K, dtype=float)
    rl = state.row_likelihood()
    factors, _, _ = _factorise(K, state.gram, state.pairs, rl, state.f)
    return _solved_state(state.gram, state.pairs, rl, state.f, state.a, factors, state.decrement, state.n_iter, True, 1)


def _chord_decrement(K, pairs, rl, f, a, sw, chol) -> float:
    """``-u^T df`` of the next chord step at ``(f, a)``: the decrement for the kept Hessian (0 at the MAP)."""
    n = f.shape[0]
    r = rl.terms(_diff(f, pairs) / rl.s)[1]
    u = a - _scatter(r / rl.s, pairs, n)
    t, info = scipy.linalg.lapack.dpotrs(chol, sw * _diff(K @ u, pairs), lower=1)
    if info != 0:
        return np.inf
    df = K @ (_scatter(sw * t, pairs, n) - u)
    dec = -float(u @ df)
    return dec if np.isfinite(dec) else np.inf
