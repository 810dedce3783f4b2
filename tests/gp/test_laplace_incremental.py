"""Incremental Laplace updates of the preference GP against full solves (Eq. 2.8-2.11)."""

from __future__ import annotations

import numpy as np
import pytest

from prefgrasp_core.components.reward_models import GPPreferenceConfig, GPPreferenceModel
from prefgrasp_core.gp.kernels import SquaredExponential
from prefgrasp_core.gp.laplace import laplace_posterior
from prefgrasp_core.gp.laplace_incremental import add_comparisons, extend_points
from prefgrasp_core.gp.likelihoods import Likelihood


def _problem(n=60, m=80, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 3.0, size=(n, 2))
    K = SquaredExponential(lengthscale=[1.0, 1.5], variance=2.0)(X) + 1e-6 * np.eye(n)
    utility = X[:, 0] - 0.5 * X[:, 1] ** 2
    pairs = rng.integers(0, n, size=(m, 2))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    swap = utility[pairs[:, 0]] + rng.standard_normal(len(pairs)) < utility[pairs[:, 1]]
    pairs[swap] = pairs[swap, ::-1]
    return X, K, pairs


def test_new_points_extend_the_solution_exactly():
    _, K, pairs = _problem()
    n = 50
    pairs = pairs[(pairs < n).all(axis=1)]
    state = laplace_posterior(K[:n, :n], pairs, 1.0)
    extended = extend_points(state, K[:n, n:])
    full = laplace_posterior(K, pairs, 1.0)
    np.testing.assert_allclose(extended.f, full.f, atol=1e-6, rtol=0)
    np.testing.assert_allclose(extended.f[n:], K[n:, :n] @ np.linalg.solve(K[:n, :n], state.f), atol=1e-6)
    assert np.all(extended.a[n:] == 0.0) and extended.chol_B is state.chol_B


@pytest.mark.parametrize("k", [1, 4])
def test_added_comparisons_reach_the_full_solve_map(k):
    _, K, pairs = _problem()
    state = laplace_posterior(K, pairs[:-k], 1.0)
    added = add_comparisons(K, state, pairs[-k:])
    full = laplace_posterior(K, pairs, 1.0)
    assert added.converged and added.n_factor == 0  # chord steps only: no refactorisation
    np.testing.assert_allclose(added.f, full.f, atol=1e-6, rtol=0)
    np.testing.assert_allclose(added.objective, full.objective, atol=1e-9, rtol=0)
    # the kept Hessian is the one at the previous MAP for the old rows: close to the new one
    np.testing.assert_allclose(added.covariance(K), full.covariance(K), atol=0.05)
    np.testing.assert_allclose(added.chol_B @ added.chol_B.T, _B(K, added), atol=1e-10)


def _B(K, state):
    A = np.zeros((state.n_pairs, K.shape[0]))
    A[np.arange(state.n_pairs), state.pairs[:, 0]] = 1.0
    A[np.arange(state.n_pairs), state.pairs[:, 1]] = -1.0
    L = state.sqrt_w[:, None] * A
    return np.eye(state.n_pairs) + L @ K @ L.T


def test_many_answers_one_by_one_stay_at_the_map():
    _, K, pairs = _problem(m=120)
    state = laplace_posterior(K, pairs[:40], 1.0)
    for i in range(40, len(pairs)):
        state = add_comparisons(K, state, pairs[i : i + 1])
    full = laplace_posterior(K, pairs, 1.0)
    np.testing.assert_allclose(state.f, full.f, atol=1e-6, rtol=0)


def test_added_ties_match_the_full_solve():
    _, K, pairs = _problem()
    band = Likelihood("probit", 0.5)
    ties = np.array([[3, 7], [10, 11]])
    state = laplace_posterior(K, pairs, 1.0, ties=ties[:1], likelihood=band)
    added = add_comparisons(K, state, np.zeros((0, 2), dtype=np.int64), new_ties=ties[1:])
    full = laplace_posterior(K, pairs, 1.0, ties=ties, likelihood=band)
    np.testing.assert_allclose(added.f, full.f, atol=1e-6, rtol=0)


def test_a_large_move_falls_back_to_newton_and_still_converges():
    _, K, pairs = _problem()
    state = laplace_posterior(K, pairs[:5], 1.0)
    added = add_comparisons(K, state, pairs[5:])  # 70 new answers at once: the old weights are far off
    full = laplace_posterior(K, pairs, 1.0)
    assert added.converged
    np.testing.assert_allclose(added.f, full.f, atol=1e-6, rtol=0)


def _model(incremental: bool) -> GPPreferenceModel:
    model = GPPreferenceModel(2, GPPreferenceConfig(n_restarts=0), option_dim=False)
    model.model.standardize_x = False  # the incremental path keeps the scaling: compare without one
    model.incremental = incremental
    return model


def test_the_model_refit_after_answers_matches_a_full_refit():
    X, _, pairs = _problem()
    inside = (pairs < 40).all(axis=1)
    first = pairs[inside][:30]
    pairs = np.vstack([first, pairs[inside][30:32], pairs[~inside][:2]])  # later answers appended
    models = {flag: _model(flag) for flag in (False, True)}
    for model in models.values():
        model.fit(X[:40], first, rng=np.random.default_rng(0), optimize=True)
    for model in models.values():
        model.fit(X, pairs, optimize=False)
    assert models[True].model.state_.n_factor == 0  # the incremental path: chord steps, no factorisation
    assert models[True].model.kernel_.theta.tolist() == models[False].model.kernel_.theta.tolist()
    np.testing.assert_allclose(models[True].model.latent_, models[False].model.latent_, atol=1e-6, rtol=0)
    gains = [m.information_gain(np.vstack([X, X[:1] + 0.1]), pairs, (0, 60)) for m in models.values()]
    np.testing.assert_allclose(gains[0], gains[1], rtol=1e-6)  # the gate refreshes the kept Hessian
