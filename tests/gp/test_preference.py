"""GP preference learning (Chu & Ghahramani, Laplace): Newton MAP, dense equivalence,
evidence gradients, ranking recovery, validation and serialisation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.special import log_ndtr, ndtr
from scipy.stats import norm

import prefgrasp_core.gp.hyperopt as hyperopt
import prefgrasp_core.gp.preference as preference
from prefgrasp_core.components.reward_models import GPPreferenceConfig
from prefgrasp_core.errors import ConfigError, InvalidData, InvalidPreference
from prefgrasp_core.gp.evidence import _Evidence
from prefgrasp_core.gp.hyperopt import _subset_levels
from prefgrasp_core.gp.kernels import OptionKernel, SquaredExponential, kernel_from_spec
from prefgrasp_core.gp.laplace import _extend_cholesky
from prefgrasp_core.gp.preference import (
    GPPreference,
    check_pairs,
    laplace_add_pairs,
    laplace_evidence_gradient,
    laplace_posterior,
)
from prefgrasp_core.gp.probit import _probit_terms
from prefgrasp_core.gp.quasi_newton import _bounded_quasi_newton
from prefgrasp_kernels_additive import additive_se


def _gp(**settings) -> GPPreference:
    """A GPPreference with the outcome-model config's settings (the numerics layer has no defaults for them)."""
    config = GPPreferenceConfig()
    base = dict(
        kernel=None,
        noise=config.noise,
        fit_noise=config.fit_noise,
        n_restarts=config.n_restarts,
        standardize_x=True,
        hyperprior=None,
        likelihood=config.likelihood,
        tie_band=config.tie_band,
        fit_tie_band=config.fit_tie_band,
    )
    return GPPreference(**{**base, **settings})


def _random_pairs(rng, n, m):
    pairs = rng.integers(0, n, size=(m, 2))
    return pairs[pairs[:, 0] != pairs[:, 1]]


def _small_problem(seed=0, n=12, m=25, nugget=1e-3):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 3.0, size=(n, 2))
    K = SquaredExponential(lengthscale=[1.0, 1.5], variance=2.0)(X) + nugget * np.eye(n)
    return X, K, _random_pairs(rng, n, m)


def _incidence(pairs, n):
    A = np.zeros((len(pairs), n))
    A[np.arange(len(pairs)), pairs[:, 0]] = 1.0
    A[np.arange(len(pairs)), pairs[:, 1]] = -1.0
    return A


def _dense_laplace(K, pairs, noise, f):
    """Gamma, Sigma and log Z by the textbook dense formulas (Eq. 2.9-2.12) at f."""
    s = math.sqrt(2.0) * noise
    A = _incidence(pairs, K.shape[0])
    z = A @ f / s
    ratio = norm.pdf(z) / norm.cdf(z)
    Gamma = A.T @ np.diag((ratio**2 + z * ratio) / s**2) @ A
    Kinv = np.linalg.inv(K)
    Sigma = np.linalg.inv(Kinv + Gamma)
    S = -np.sum(norm.logcdf(z)) + 0.5 * f @ Kinv @ f
    logz = -S - 0.5 * np.linalg.slogdet(np.eye(K.shape[0]) + K @ Gamma)[1]
    grad = -A.T @ (ratio / s) + Kinv @ f
    return Gamma, Sigma, logz, grad, Kinv


def _utility(o):
    return -o[:, 0] - o[:, 1] ** 2 / 8.0 + 5.0


def _oracle_data(rng, n=100, m=100):
    X = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 8, n)])
    pairs = _random_pairs(rng, n, m + 20)[:m]
    y = _utility(X)
    first_wins = y[pairs[:, 0]] + rng.standard_normal(m) > y[pairs[:, 1]] + rng.standard_normal(m)
    return X, np.where(first_wins[:, None], pairs, pairs[:, ::-1])


# ---- Newton / Laplace ---------------------------------------------------------------------------
@pytest.mark.parametrize("noise", [0.5, 1.0, 2.0])
def test_newton_map_is_stationary_and_matches_dense_laplace(noise):
    _, K, pairs = _small_problem()
    st = laplace_posterior(K, pairs, noise, tol=1e-12)
    assert st.converged
    Gamma, Sigma, logz, grad, Kinv = _dense_laplace(K, pairs, noise, st.f)
    assert np.max(np.abs(grad)) < 1e-7
    np.testing.assert_allclose(st.a, Kinv @ st.f, atol=1e-6)
    np.testing.assert_allclose(st.covariance(K), Sigma, atol=1e-10)
    assert st.log_evidence == pytest.approx(logz, abs=1e-9)
    A = _incidence(pairs, K.shape[0])
    np.testing.assert_allclose(A.T @ np.diag(st.w) @ A, Gamma, atol=1e-12)


def test_warm_starts_reach_the_same_map():
    _, K, pairs = _small_problem(seed=3)
    cold = laplace_posterior(K, pairs, 1.0, tol=1e-12)
    rng = np.random.default_rng(1)
    from_f = laplace_posterior(K, pairs, 1.0, tol=1e-12, f_init=cold.f + 0.3 * rng.standard_normal(K.shape[0]))
    from_bad_f = laplace_posterior(K, pairs, 1.0, tol=1e-12, f_init=1e3 * rng.standard_normal(K.shape[0]))
    from_a = laplace_posterior(K, pairs, 1.0, tol=1e-12, a_init=cold.a)
    for st in (from_f, from_bad_f, from_a):
        assert st.converged
        np.testing.assert_allclose(st.f, cold.f, atol=1e-7)
    assert from_a.n_iter == 0  # already at the optimum


def test_extreme_margins_stay_finite():
    # starting far away puts the contradicted pair at z ~ -1400, where phi/Phi must not be 0/0
    K = 100.0 * np.eye(3)
    pairs = np.array([[0, 1]] * 50 + [[1, 0]] + [[1, 2]] * 50)
    cold = laplace_posterior(K, pairs, 0.05, tol=1e-12)
    far = laplace_posterior(K, pairs, 0.05, tol=1e-12, f_init=np.array([100.0, 0.0, -100.0]))
    for st in (cold, far):
        assert st.converged and np.all(np.isfinite(st.f)) and np.isfinite(st.log_evidence)
        assert np.all((st.h >= 0) & (st.h <= 1))
        assert st.f[0] > st.f[1] > st.f[2]
    np.testing.assert_allclose(far.f, cold.f, atol=1e-8)


def test_probit_ratio_is_stable_in_the_tails():
    z = np.array([-60.0, -20.0, 0.0, 20.0])
    log_cdf, r, h, dh = _probit_terms(z)
    zt = z[:2]
    np.testing.assert_allclose(r[:2], -zt - 1 / zt + 2 / zt**3, rtol=1e-6)  # Mills-ratio asymptotics
    assert r[2] == pytest.approx(math.sqrt(2 / math.pi))
    assert np.all(np.isfinite(log_cdf)) and np.all((h >= 0) & (h <= 1)) and np.all(np.isfinite(dh))
    eps = 1e-6
    zz = np.array([-3.0, -0.5, 0.7, 2.5])
    fd = (_probit_terms(zz + eps)[2] - _probit_terms(zz - eps)[2]) / (2 * eps)
    np.testing.assert_allclose(_probit_terms(zz)[3], fd, rtol=1e-6)
    second = (log_ndtr(zz + 1e-4) - 2 * log_ndtr(zz) + log_ndtr(zz - 1e-4)) / 1e-8
    np.testing.assert_allclose(_probit_terms(zz)[2], -second, rtol=1e-5)  # h = -d2 log Phi / dz2


def test_no_pairs_gives_the_prior():
    _, K, _ = _small_problem()
    st = laplace_posterior(K, np.zeros((0, 2), dtype=int), 1.0)
    np.testing.assert_array_equal(st.f, 0.0)
    assert st.log_evidence == 0.0
    np.testing.assert_allclose(st.covariance(K), K)


def test_predictive_matches_dense_formulas():
    rng = np.random.default_rng(5)
    X, pairs = rng.uniform(0, 3, (15, 2)), _random_pairs(rng, 15, 30)
    model = _gp(
        kernel=SquaredExponential(lengthscale=[1.0, 1.2], variance=1.5),
        optimize=False,
        standardize_x=False,
        jitter=1e-3,
    ).fit(X, pairs)
    Xs = rng.uniform(0, 3, (6, 2))
    k = model.kernel_
    K = k(X) + 1e-3 * np.eye(15)
    f = model.latent_
    _, Sigma, _, _, Kinv = _dense_laplace(K, pairs, 1.0, f)
    kappa = k(X, Xs)
    mu_dense = kappa.T @ Kinv @ f
    # K** - kappa^T (K + Gamma^-1)^-1 kappa, written without inverting the singular Gamma
    cov_dense = k(Xs) - kappa.T @ Kinv @ kappa + kappa.T @ Kinv @ Sigma @ Kinv @ kappa
    mu, cov = model.predict(Xs, full_cov=True)
    np.testing.assert_allclose(mu, mu_dense, atol=1e-8)
    np.testing.assert_allclose(cov, cov_dense, atol=1e-8)
    mu_d, var = model.predict(Xs)
    np.testing.assert_allclose(var, np.diag(cov_dense), atol=1e-8)
    # Eq. 3.6 on pairs (Xs[0], Xs[1]), (Xs[2], Xs[3]), ...
    p = model.prob_prefer(Xs[0::2], Xs[1::2])
    i, j = np.arange(0, 6, 2), np.arange(1, 6, 2)
    var_diff = cov_dense[i, i] + cov_dense[j, j] - 2 * cov_dense[i, j]
    np.testing.assert_allclose(p, ndtr((mu_dense[i] - mu_dense[j]) / np.sqrt(2.0 + var_diff)), atol=1e-10)
    post_mean, post_cov = model.posterior()
    np.testing.assert_allclose(post_mean, f)
    np.testing.assert_allclose(post_cov, Sigma, atol=1e-8)


# ---- evidence gradient -------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kernel, fit_noise",
    [
        (SquaredExponential(lengthscale=[0.8, 1.3], variance=2.0), False),
        (SquaredExponential(lengthscale=[0.8, 1.3], variance=2.0), True),
        (kernel_from_spec("additive-se", 2), True),
    ],
)
def test_evidence_gradient_matches_finite_differences(kernel, fit_noise):
    rng = np.random.default_rng(7)
    X, pairs = rng.uniform(0, 3, (14, 2)), _random_pairs(rng, 14, 30)
    model = _gp(kernel=kernel, noise=0.7, fit_noise=fit_noise, optimize=False, newton_tol=1e-13, jitter=1e-4).fit(
        X, pairs
    )
    theta = model.kernel_.theta
    if fit_noise:
        theta = np.append(theta, math.log(0.7))
    logz, grad = model.log_evidence(theta, eval_gradient=True)
    assert logz == pytest.approx(model.fit_info_["log_evidence"], abs=1e-10)
    h = 1e-5
    fd = np.array(
        [(model.log_evidence(theta + h * e) - model.log_evidence(theta - h * e)) / (2 * h) for e in np.eye(theta.size)]
    )
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-7)
    assert np.max(np.abs(grad)) > 1e-2  # not trivially zero


def test_evidence_optimisation_improves_evidence():
    rng = np.random.default_rng(2)
    X, pairs = _oracle_data(rng, n=40, m=60)
    fixed = _gp(optimize=False).fit(X, pairs)
    fitted = _gp().fit(X, pairs)
    assert fitted.fit_info_["log_evidence"] > fixed.fit_info_["log_evidence"] + 1.0
    _, grad = fitted.log_evidence(eval_gradient=True)
    lo, hi = fitted.kernel_.bounds.T
    interior = (fitted.kernel_.theta > lo + 1e-3) & (fitted.kernel_.theta < hi - 1e-3)
    assert np.all(np.abs(grad[interior]) < 1e-2)  # stationary in the free coordinates


# ---- end to end --------------------------------------------------------------------------------
def test_recovers_ranking_of_known_utility():
    rng = np.random.default_rng(0)
    X, pairs = _oracle_data(rng, n=100, m=100)
    model = _gp().fit(X, pairs, rng=rng)
    test = np.column_stack([rng.uniform(0, 10, 300), rng.uniform(0, 8, 300)])
    ia, ib = rng.integers(0, 300, 2000), rng.integers(0, 300, 2000)
    keep = ia != ib
    ia, ib = ia[keep], ib[keep]
    mu, _ = model.predict(test)
    truth = _utility(test)
    accuracy = np.mean(np.sign(mu[ia] - mu[ib]) == np.sign(truth[ia] - truth[ib]))
    assert accuracy > 0.9
    p = model.prob_prefer(test[ia], test[ib])
    assert np.mean((p > 0.5) == (truth[ia] > truth[ib])) > 0.9


def test_seeded_restarts_are_deterministic():
    X, pairs = _oracle_data(np.random.default_rng(4), n=30, m=40)
    runs = [_gp(n_restarts=2).fit(X, pairs, rng=np.random.default_rng(11)) for _ in range(2)]
    np.testing.assert_array_equal(runs[0].latent_, runs[1].latent_)
    assert runs[0].fit_info_ == runs[1].fit_info_
    assert runs[0].fit_info_["n_starts"] == 3
    single = _gp(n_restarts=0).fit(X, pairs, rng=np.random.default_rng(11))
    assert single.fit_info_["n_starts"] == 1
    assert runs[0].fit_info_["log_evidence"] >= single.fit_info_["log_evidence"] - 1e-9
    no_rng = _gp(n_restarts=2).fit(X, pairs)  # random starts need an rng: only the first runs
    assert no_rng.fit_info_["n_starts"] == 1
    np.testing.assert_array_equal(no_rng.latent_, single.latent_)
    with pytest.raises(ConfigError):
        _gp(n_restarts=-1)


def test_refit_starts_from_current_hyperparameters():
    X, pairs = _oracle_data(np.random.default_rng(8), n=30, m=40)
    model = _gp().fit(X, pairs)
    theta, evals = model.kernel_.theta, model.fit_info_["n_evals"]
    model.fit(X, pairs, f_init=model.latent_)  # same data: already at the optimum
    np.testing.assert_allclose(model.kernel_.theta, theta, atol=1e-4)
    assert model.fit_info_["n_evals"] < evals
    kept = _gp().fit(X, pairs)
    kept.fit(X[:20], pairs[np.all(pairs < 20, axis=1)], optimize=False)
    np.testing.assert_array_equal(kept.kernel_.theta, theta)
    np.testing.assert_allclose(kept.transform(X[:3]), (X[:3] - X[:20].mean(0)) / X[:20].std(0))


def test_without_pairs_the_posterior_is_the_prior():
    X = np.random.default_rng(0).uniform(size=(5, 2))
    model = _gp().fit(X, np.zeros((0, 2), dtype=int))
    assert model.fit_info_["n_evals"] == 0
    mean, var = model.predict(X)
    np.testing.assert_array_equal(mean, 0.0)
    np.testing.assert_allclose(var, model.kernel_.diag(X))
    np.testing.assert_allclose(model.prob_prefer(X[:2], X[2:4]), 0.5)


def test_to_dict_round_trip():
    X, pairs = _oracle_data(np.random.default_rng(6), n=25, m=30)
    model = _gp(fit_noise=True).fit(X, pairs)
    clone = GPPreference.from_dict(json.loads(json.dumps(model.to_dict())))
    Xs = np.random.default_rng(1).uniform(0, 8, (7, 2))
    for full_cov in (False, True):
        for got, want in zip(clone.predict(Xs, full_cov), model.predict(Xs, full_cov)):
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(clone.latent_, model.latent_, rtol=1e-10, atol=1e-12)
    assert clone.fit_info_ == model.fit_info_
    unfitted = GPPreference.from_dict(json.loads(json.dumps(_gp(noise=0.5).to_dict())))
    assert unfitted.noise == 0.5


# ---- validation --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "pairs, fragment",
    [
        ([[0, 1], [2, 2]], "row 1"),
        ([[0, 1], [0, 5]], "row 1"),
        ([[-1, 0]], "row 0"),
        (np.array([[0.0, 1.0]]), "integer"),
        ([[0, 1, 2]], "shape"),
    ],
)
def test_invalid_pairs_are_refused(pairs, fragment):
    X = np.zeros((5, 2)) + np.arange(5)[:, None]
    with pytest.raises(InvalidPreference, match=fragment):
        _gp().fit(X, pairs)


def test_invalid_inputs_are_refused():
    X = np.arange(10.0).reshape(5, 2)
    bad = X.copy()
    bad[2, 1] = np.nan
    with pytest.raises(InvalidData):
        _gp().fit(bad, [[0, 1]])
    with pytest.raises(InvalidData):
        _gp().fit(np.zeros((0, 2)), [])
    model = _gp().fit(X, [[0, 1]])
    with pytest.raises(InvalidData):
        model.predict(np.full((1, 2), np.inf))
    with pytest.raises(InvalidData):
        model.predict(np.zeros((1, 3)))
    with pytest.raises(InvalidData):
        laplace_posterior(np.eye(3) * np.nan, [[0, 1]], 1.0)
    assert check_pairs([], 3).shape == (0, 2)


def test_predictive_variance_shrinks_where_compared():
    X = np.linspace(0, 10, 11)[:, None]
    pairs = np.array([[i, i + 1] for i in range(4)] * 5)  # only the left part is compared
    model = _gp(kernel=SquaredExponential(lengthscale=0.5, variance=1.0, input_dim=1), optimize=False).fit(X, pairs)
    _, var = model.predict(X)
    assert var[:5].max() < var[8:].min()
    mean, _ = model.predict(X)
    assert np.all(np.diff(mean[:5]) < 0)


# ---- fast paths: kernel contractions, low-rank updates, chord steps, optimiser -------------------
@pytest.mark.parametrize(
    "kernel",
    [
        SquaredExponential(lengthscale=[0.7, 1.3, 2.0], variance=1.7),
        SquaredExponential(lengthscale=0.9, variance=0.6, ard=False),
        SquaredExponential(lengthscale=[0.5, 1.5], variance=2.0, active_dims=[2, 1]),
        additive_se(input_dim=3),
        OptionKernel(dim=0) * SquaredExponential(lengthscale=[0.6, 1.4], variance=1.2, active_dims=[1, 2]),
        SquaredExponential(lengthscale=[0.7, 1.3, 2.0], variance=1.5)
        * SquaredExponential(lengthscale=2.0, variance=0.8, active_dims=[1]),
    ],
)
def test_kernel_gradient_contraction_equals_the_tensor_contraction(kernel):
    rng = np.random.default_rng(3)
    X = rng.normal(size=(11, 3))
    X[:, 0] = rng.integers(0, 2, size=11)
    G = rng.normal(size=(11, 11))  # not symmetric: the contraction must not assume it
    _, dK = kernel(X, eval_gradient=True)
    want = np.tensordot(G, dK, axes=([0, 1], [0, 1]))
    np.testing.assert_allclose(kernel._gradient_dot(X, G), want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("fit_noise", [False, True])
def test_model_gradient_without_tensor_equals_tensor_gradient(fit_noise):
    rng = np.random.default_rng(9)
    X, pairs = rng.uniform(0, 3, (16, 2)), _random_pairs(rng, 16, 35)
    model = _gp(
        kernel=additive_se(input_dim=2), noise=0.8, fit_noise=fit_noise, optimize=False, jitter=1e-4, newton_tol=1e-13
    ).fit(X, pairs)
    _, grad = model.log_evidence(eval_gradient=True)
    K, dK = model.kernel_(model.transform(X), eval_gradient=True)
    K[np.diag_indices_from(K)] += 1e-4
    want = laplace_evidence_gradient(K, dK, model.state_, noise_gradient=fit_noise)
    np.testing.assert_allclose(grad, want, rtol=1e-8, atol=1e-10)


def test_block_cholesky_extension_equals_direct_factor():
    rng = np.random.default_rng(0)
    F = rng.normal(size=(9, 9))
    B = F @ F.T + np.eye(9)
    L11 = np.linalg.cholesky(B[:6, :6])
    L = _extend_cholesky(np.asfortranarray(L11), B[:6, 6:], B[6:, 6:])
    np.testing.assert_allclose(L, np.linalg.cholesky(B), atol=1e-12)
    assert L.flags.f_contiguous


@pytest.mark.parametrize("n_before", [0, 25])
def test_adding_pairs_equals_solving_from_scratch(n_before, monkeypatch):
    import prefgrasp_core.gp.laplace as laplace_module

    _, K, pairs = _small_problem(seed=4, m=30)
    before = laplace_posterior(K, pairs[:n_before], 0.8, tol=1e-12)
    new = np.array([[3, 7], [1, 2]])
    extended = []
    extend = laplace_module._extend_cholesky
    monkeypatch.setattr(
        laplace_module, "_extend_cholesky", lambda L11, B12, B22: extended.append(L11) or extend(L11, B12, B22)
    )
    after = laplace_add_pairs(K, before, new, tol=1e-12)
    # the first factor was extended from the old one, not recomputed (how many refactorisations Newton needs after
    # that depends on rounding near the chord threshold, i.e. on the CPU's BLAS kernels and threads)
    assert len(extended) == 1 and extended[0] is before.chol_B
    fresh = laplace_posterior(K, np.vstack([pairs[:n_before], new]), 0.8, tol=1e-12)
    assert after.converged
    np.testing.assert_array_equal(after.pairs, fresh.pairs)
    np.testing.assert_allclose(after.f, fresh.f, atol=1e-9)
    np.testing.assert_allclose(after.gram, fresh.gram, atol=1e-12)
    assert after.logdet_B == pytest.approx(fresh.logdet_B, abs=1e-9)
    assert after.log_evidence == pytest.approx(fresh.log_evidence, abs=1e-9)
    assert laplace_add_pairs(K, after, np.zeros((0, 2), dtype=int)) is after


def test_chord_steps_converge_to_the_newton_map_with_fewer_factorisations():
    _, K, pairs = _small_problem(seed=5, n=30, m=80)
    cold = laplace_posterior(K, pairs, 1.0, tol=1e-12)
    chords = []
    for scale in (1.05, 1.2, 1.5):  # nearby covariances, as between two evidence evaluations
        K2 = K * scale
        ref = laplace_posterior(K2, pairs, 1.0, tol=1e-12)
        warm = laplace_posterior(K2, pairs, 1.0, tol=1e-12, f_init=cold.f)
        np.testing.assert_allclose(warm.f, ref.f, atol=1e-8)
        grad = _dense_laplace(K2, pairs, 1.0, warm.f)[3]
        assert np.max(np.abs(grad)) < 1e-7
        assert warm.n_factor <= ref.n_factor
        chords += [ref.n_iter > ref.n_factor - 1, warm.n_iter > warm.n_factor - 1]
    # chord steps were taken between factorisations (how many, and in which solve, depends on rounding near the
    # chord threshold, i.e. on the CPU's BLAS kernels)
    assert sum(chords) >= 2


def test_B_inverse_is_the_symmetric_inverse():
    _, K, pairs = _small_problem(seed=6)
    st = laplace_posterior(K, pairs, 1.0)
    B = np.eye(st.n_pairs) + st.sqrt_w[:, None] * st.gram * st.sqrt_w[None, :]
    np.testing.assert_allclose(st.B_inverse(), np.linalg.inv(B), atol=1e-12)
    np.testing.assert_array_equal(np.triu(st.chol_B, 1), 0.0)


def test_bounded_quasi_newton_finds_the_constrained_minimum():
    H = np.array([[4.0, 1.0, -1.0], [1.0, 3.0, 0.5], [-1.0, 0.5, 2.0]])
    c = np.array([3.0, -1.0, 0.5])

    def objective(x):
        return 0.5 * x @ H @ x - c @ x, H @ x - c

    bounds = np.array([[-5.0, 0.5], [-5.0, 5.0], [-5.0, 5.0]])  # the unconstrained x_0 ~ 1.1 is cut at 0.5
    res = _bounded_quasi_newton(objective, np.zeros(3), np.eye(3), bounds, decrease_tol=1e-14)
    # KKT: x_0 at its upper bound, the free block stationary, and the gradient pushing outwards
    x_free = np.linalg.solve(H[1:, 1:], c[1:] - H[1:, 0] * 0.5)
    np.testing.assert_allclose(res.x, [0.5, *x_free], atol=1e-7)
    assert objective(res.x)[1][0] < 0.0


def test_subset_levels_are_nested_and_shrink():
    rng = np.random.default_rng(0)
    pairs = _random_pairs(rng, 900, 5000)
    levels = _subset_levels(pairs, 900)
    sizes = [lv[0].shape[0] for lv in levels]
    assert sizes[0] == pairs.shape[0] and sizes[-1] <= 2 * hyperopt._SUBSET_PAIRS
    assert all(b <= max(a // 4 + 1, hyperopt._SUBSET_PAIRS) and b < a for a, b in zip(sizes, sizes[1:]))
    global_rows = {tuple(r) for r in pairs.tolist()}
    for level_pairs, points, tie in levels[1:]:
        assert tie is None  # no ties given
        assert np.all(np.diff(points) > 0)
        assert {tuple(r) for r in points[level_pairs].tolist()} <= global_rows
    assert len(_subset_levels(pairs[: 2 * hyperopt._SUBSET_PAIRS], 900)) == 1


def test_coarse_to_fine_search_reaches_an_optimum_of_the_full_evidence(monkeypatch):
    X, pairs = _oracle_data(np.random.default_rng(12), n=500, m=600)
    fast = _gp().fit(X, pairs)
    assert fast.fit_info_["n_evals_subset"] > 0 and fast.fit_info_["n_evals"] <= 10
    _, grad = fast.log_evidence(eval_gradient=True)
    lo, hi = fast.kernel_.bounds.T
    interior = (fast.kernel_.theta > lo + 1e-3) & (fast.kernel_.theta < hi - 1e-3)
    assert interior.any() and np.all(np.abs(grad[interior]) < 0.05)
    monkeypatch.setattr(hyperopt, "_SUBSET_PAIRS", 10_000)  # one level: optimise on all pairs
    plain = _gp().fit(X, pairs)
    assert plain.fit_info_["n_evals_subset"] == 0
    # (this evidence has two local optima; the coarse-to-fine search found the better one)
    assert fast.fit_info_["log_evidence"] >= plain.fit_info_["log_evidence"] - 1e-3
    theta, logz = fast.kernel_.theta, fast.fit_info_["log_evidence"]
    fast.fit(X, pairs)  # a plain refit from the coarse-to-fine optimum stays there
    np.testing.assert_allclose(fast.kernel_.theta, theta, atol=0.05)
    assert fast.fit_info_["log_evidence"] == pytest.approx(logz, abs=1e-3)


def test_hyperprior_density_gradient_and_map_fit():
    names = ["variance", "lengthscale_0", "lengthscale_1"]
    prior = {"lengthscale": (2.4, 2.7), "variance": (1.5, 0.1)}
    x = np.array([0.3, -0.4, 0.9])
    log_p, grad = preference.hyperprior_log_density(prior, names, np.append(x, 0.2))  # + log noise: no prior
    h = 1e-6
    fd = [
        (
            preference.hyperprior_log_density(prior, names, np.append(x + h * e, 0.2))[0]
            - preference.hyperprior_log_density(prior, names, np.append(x - h * e, 0.2))[0]
        )
        / (2 * h)
        for e in np.eye(3)
    ]
    np.testing.assert_allclose(grad[:3], fd, rtol=1e-7)
    assert grad[3] == 0.0
    # Gamma(alpha, beta) on l = e^x has the log-space density alpha x - beta e^x: its mode is log(alpha / beta)
    want = 1.5 * 0.3 - 0.1 * math.exp(0.3) + 2.4 * (-0.4 + 0.9) - 2.7 * (math.exp(-0.4) + math.exp(0.9))
    assert log_p == pytest.approx(want)

    X, pairs = _oracle_data(np.random.default_rng(3), n=40, m=50)
    plain = _gp().fit(X, pairs)
    strong = _gp(hyperprior={"lengthscale": (400.0, 400.0)}).fit(X, pairs)  # mode ~1, sd ~5%
    np.testing.assert_allclose(np.exp(strong.kernel_.theta[1:]), 1.0, atol=0.15)
    assert np.max(np.abs(plain.kernel_.theta[1:])) > 0.5  # the evidence alone goes elsewhere
    assert strong.fit_info_["log_evidence"] < plain.fit_info_["log_evidence"]
    clone = GPPreference.from_dict(json.loads(json.dumps(strong.to_dict())))
    assert clone.hyperprior == strong.hyperprior
    for bad in [{"noise": (1.0, 1.0)}, {"lengthscale": (1.0, -1.0)}, {"lengthscale": 3.0}, {}]:
        with pytest.raises(ConfigError):
            _gp(hyperprior=bad)


def _linear_preferences(seed=3, n=60, m=80):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 1.0, (n, 2))
    u = 6.0 * X[:, 0] + 3.0 * X[:, 1]
    i = rng.integers(0, n, m)
    j = (i + rng.integers(1, n, m)) % n
    first = u[i] + rng.standard_normal(m) > u[j] + rng.standard_normal(m)
    return X, np.where(first[:, None], np.column_stack([i, j]), np.column_stack([j, i]))


def test_map_ii_objective_gradient_with_the_weak_prior_matches_finite_differences():
    """-log Z - log p(theta) and its gradient, as the optimiser sees them, against central differences."""
    X, pairs = _linear_preferences()
    model = _gp(hyperprior={"lengthscale": preference.WEAK_LENGTHSCALE_PRIOR})
    kernel = kernel_from_spec("se", 2)
    Z = (X - X.mean(0)) / X.std(0)
    x = np.array([1.2, 0.4, 0.9])

    def objective(theta):  # a fresh objective each time: no warm start between the evaluations
        return _Evidence(model, kernel, Z, pairs, None)(np.asarray(theta, float))

    value, grad = objective(x)
    h = 1e-5
    fd = [(objective(x + h * e)[0] - objective(x - h * e)[0]) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6)
    plain_value, _ = _Evidence(_gp(), kernel, Z, pairs, None)(x)
    log_p, _ = preference.hyperprior_log_density({"lengthscale": (2.0, 0.5)}, kernel.hyperparameter_names, x)
    assert value == pytest.approx(plain_value - log_p, rel=1e-10)


def test_weak_prior_shortens_the_lengthscales_of_a_linear_utility_and_is_set_by_config():
    import pydantic

    from prefgrasp_core.components.reward_models import GPPreferenceConfig, GPPreferenceModel

    X, pairs = _linear_preferences()
    plain = _gp().fit(X, pairs)
    weak = _gp(hyperprior={"lengthscale": preference.WEAK_LENGTHSCALE_PRIOR}).fit(X, pairs)
    # the plain evidence drifts towards the linear limit (long lengthscales); the prior pulls them back
    assert np.max(weak.kernel_.theta[1:]) < np.max(plain.kernel_.theta[1:]) - 0.2
    assert weak.fit_info_["log_evidence"] < plain.fit_info_["log_evidence"]  # MAP-II gives up some evidence
    model = GPPreferenceModel(2, GPPreferenceConfig(lengthscale_prior=(2.0, 0.5), n_restarts=0))
    assert model.model.hyperprior == {"lengthscale": (2.0, 0.5)}
    model.fit(X, pairs)
    np.testing.assert_allclose(model.model.kernel_.theta, weak.kernel_.theta, atol=1e-3)
    assert GPPreferenceModel(2, GPPreferenceConfig(lengthscale_prior="none")).model.hyperprior is None  # the thesis's
    with pytest.raises(pydantic.ValidationError, match="greater than 0"):
        GPPreferenceConfig(lengthscale_prior=(2.0, -0.5))


def _six_d_preferences(seed: int, n: int = 100):
    """``n`` uniform points of [0, 1]^6 and ``n`` noisy random comparisons of a utility of all six columns."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(size=(n, 6))
    u = (
        4 * X[:, 0]
        - 3 * X[:, 1] ** 2
        + 2.5 * np.sin(np.pi * X[:, 2])
        - 8 * (X[:, 3] - 0.5) ** 2
        + 3 * X[:, 4] * X[:, 5]
    )
    i = rng.integers(0, n, n)
    j = (i + rng.integers(1, n, n)) % n
    first = u[i] + rng.standard_normal(n) > u[j] + rng.standard_normal(n)
    return X, np.where(first[:, None], np.column_stack([i, j]), np.column_stack([j, i]))


def test_default_dimension_scaled_prior_keeps_relevant_columns_switched_on():
    from prefgrasp_core.components.reward_models import GPPreferenceConfig, GPPreferenceModel

    assert GPPreferenceConfig().lengthscale_prior == "dimension-scaled"
    for d in (1, 2, 6, 10):
        alpha, beta = preference.dimension_scaled_lengthscale_prior(d)
        assert (alpha - 1) / beta == pytest.approx(np.sqrt(2 * d))  # the mode grows like sqrt(d)
        assert GPPreferenceModel(d).model.hyperprior == {"lengthscale": (alpha, beta)}
    # the no-outcome-model variant: the option index is not a distance column
    joint = GPPreferenceModel(4, option_dim=True).model.hyperprior
    assert joint == {"lengthscale": preference.dimension_scaled_lengthscale_prior(3)}
    with pytest.raises(ConfigError, match="d >= 1"):
        preference.dimension_scaled_lengthscale_prior(0)

    X, pairs = _six_d_preferences(seed=5)
    upper = 100.0  # the SE kernel's default lengthscale bound (standardised units)
    plain = GPPreferenceModel(6, GPPreferenceConfig(lengthscale_prior="none")).fit(X, pairs).model
    default = GPPreferenceModel(6).fit(X, pairs).model
    # 100 comparisons: the plain evidence switches column 4 (an (x - 0.5)^2 term) off at the bound ...
    assert plain.kernel_.lengthscale[3] > 0.95 * upper
    # ... the default prior keeps every column on, at lengthscales of a few standard deviations
    assert np.all(default.kernel_.lengthscale < 0.1 * upper)


def test_settings_are_keyword_only_and_required():
    with pytest.raises(TypeError):
        GPPreference(None, noise=1.0, fit_noise=False, n_restarts=0, standardize_x=True, hyperprior=None)
    with pytest.raises(TypeError):
        GPPreference(kernel=None)  # the outcome-model config passes noise, fit_noise, n_restarts, ...
    with pytest.raises(TypeError):  # the likelihood settings too
        GPPreference(kernel=None, noise=0.5, fit_noise=False, n_restarts=0, standardize_x=False, hyperprior=None)
    model = GPPreference(
        kernel=None,
        noise=0.5,
        fit_noise=False,
        n_restarts=0,
        standardize_x=False,
        hyperprior=None,
        likelihood="probit",
        tie_band=0.5,
        fit_tie_band=False,
    )
    assert (model.noise, model.n_restarts, model.standardize_x) == (0.5, 0, False)


def test_laplace_modules_keep_the_old_import_path():
    from prefgrasp_core.gp import evidence, laplace, laplace_state, probit

    assert preference.laplace_posterior is laplace.laplace_posterior
    assert preference.LaplaceState is laplace_state.LaplaceState
    assert preference.laplace_evidence_gradient is evidence.laplace_evidence_gradient
    assert preference.predictive_preference is probit.predictive_preference


def test_capped_evidence_optimises_on_a_subset_and_solves_on_all_pairs():
    rng = np.random.default_rng(8)
    X = rng.uniform(0.0, 3.0, size=(60, 2))
    utility = np.sin(X[:, 0]) + X[:, 1]
    pairs = _random_pairs(rng, 60, 150)
    pairs = np.where((utility[pairs[:, 0]] >= utility[pairs[:, 1]])[:, None], pairs, pairs[:, ::-1])
    capped = _gp()
    capped.max_evidence_pairs = 40
    capped.fit(X, pairs)
    assert capped.fit_info_["evidence_pairs"] == 40
    assert capped.pairs_.shape[0] == pairs.shape[0]
    # the posterior is the MAP on all pairs at the hyperparameters found on the subset
    again = _gp(kernel=capped.kernel_, noise=capped.noise_).fit(X, pairs, optimize=False)
    np.testing.assert_allclose(capped.latent_, again.latent_, atol=1e-6)
    full = _gp().fit(X, pairs)
    assert "evidence_pairs" not in full.fit_info_
    assert not np.allclose(capped.kernel_.theta, full.kernel_.theta)  # the subset's optimum, not all pairs'
