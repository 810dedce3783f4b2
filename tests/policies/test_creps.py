"""Tests of the RBF context features and the contextual REPS lower-level policy (Eq. 2.22-3.16)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.stats

from prefgrasp_core.components.lower import CREPSConfig
from prefgrasp_core.errors import ConfigError, InvalidData
from prefgrasp_core.policies.creps import (
    ContextualREPS,
    cecer_lambda,
    gaussian_entropy,
    reps_dual,
    solve_reps_dual,
    weighted_linear_gaussian_fit,
)
from prefgrasp_core.policies.features import RBFContextFeatures

_CONFIG = CREPSConfig()


def _reps(mean, cov, features, **settings) -> ContextualREPS:
    """A ContextualREPS with the lower-policy config's settings (the numerics layer has no defaults for them)."""
    base = dict(
        epsilon=_CONFIG.epsilon,
        cecer_alpha=_CONFIG.cecer_alpha,
        ridge=_CONFIG.ridge,
        mean_prior=_CONFIG.mean_prior,
        free_bias=_CONFIG.free_bias,
    )
    return ContextualREPS(mean, cov, features, **{**base, **settings})


def _rbf(centres, **settings) -> RBFContextFeatures:
    """RBF features with the lower-policy config's variance and a bias, as the policy builds them."""
    return RBFContextFeatures(centres, **{"variance": _CONFIG.variance, "bias": True, **settings})


def _features(M: int = 5, bandwidth: float = 1.0) -> RBFContextFeatures:
    return _rbf(np.linspace(-1.0, 1.0, M)[:, None], bandwidth=bandwidth, scale=[1.0])


def _optimum(S: np.ndarray) -> np.ndarray:
    return np.hstack([S, -S])


def _bandit_reward(S: np.ndarray, W: np.ndarray) -> np.ndarray:
    return -np.sum((W - _optimum(S)) ** 2, axis=1)


def _batch(seed: int = 0, n: int = 40):
    rng = np.random.default_rng(seed)
    S = rng.uniform(-1.0, 1.0, (n, 1))
    W = rng.normal(0.0, 1.0, (n, 2))
    return S, W, _bandit_reward(S, W)


# ---------------------------------------------------------------------------- features
def test_rbf_features_closed_form_and_bias():
    centres = np.array([[0.0, 0.0], [1.0, 2.0]])
    f = _rbf(centres, bandwidth=0.5, variance=2.0, scale=[1.0, 2.0])
    S = np.array([[0.0, 0.0], [1.0, 0.0]])
    Phi = f(S)
    assert Phi.shape == (2, 3) and f.n_features == 3
    np.testing.assert_allclose(Phi[:, 0], 1.0)
    # ||(s - c)/scale||^2 for s=(1,0): c0 -> 1, c1 -> 0 + 1 = 1
    expected = np.array(
        [[2.0, 2.0 * math.exp(-0.5 * (1 + 1) / 0.25)], [2.0 * math.exp(-0.5 / 0.25), 2.0 * math.exp(-0.5 / 0.25)]]
    )
    np.testing.assert_allclose(Phi[:, 1:], expected, rtol=1e-12)
    no_bias = _rbf(centres, bandwidth=0.5, variance=2.0, bias=False, scale=[1.0, 2.0])
    np.testing.assert_allclose(no_bias(S), Phi[:, 1:])
    # scaling the inputs together with `scale` leaves the features unchanged
    f10 = _rbf(centres * [1.0, 10.0], bandwidth=0.5, variance=2.0, scale=[1.0, 20.0])
    np.testing.assert_allclose(f10(S * [1.0, 10.0]), Phi, rtol=1e-12)


def test_rbf_from_contexts_subset_scale_and_round_trip():
    rng = np.random.default_rng(3)
    S = np.column_stack([rng.uniform(0, 10, 30), np.full(30, 4.0)])
    f = RBFContextFeatures.from_contexts(
        S, n_centres=8, bandwidth=0.7, rng=np.random.default_rng(1), variance=1.0, bias=True
    )
    rows = {tuple(r) for r in S}
    assert all(tuple(c) in rows for c in f.centres)
    assert len({tuple(c) for c in f.centres}) == 8  # without replacement
    np.testing.assert_allclose(f.scale, [S[:, 0].std(), 1.0])
    f_again = RBFContextFeatures.from_contexts(
        S, n_centres=8, bandwidth=0.7, rng=np.random.default_rng(1), variance=1.0, bias=True
    )
    np.testing.assert_array_equal(f.centres, f_again.centres)
    small = RBFContextFeatures.from_contexts(S[:3], n_centres=5, bandwidth=0.7, rng=rng, variance=1.0, bias=True)
    assert small.n_centres == 5  # with replacement only because 3 < 5
    g = RBFContextFeatures.from_dict(json.loads(json.dumps(f.to_dict())))
    np.testing.assert_array_equal(g(S), f(S))


def test_rbf_refuses_bad_input():
    f = _features()
    with pytest.raises(InvalidData, match="S"):
        f(np.array([[np.nan]]))
    with pytest.raises(InvalidData, match="context dimensions"):
        f(np.zeros((2, 3)))


# ---------------------------------------------------------------------------- (a) convergence
def test_reps_converges_on_quadratic_contextual_bandit():
    rng = np.random.default_rng(0)
    policy = _reps(np.zeros(2), 4.0 * np.eye(2), _features(), epsilon=0.5, cecer_alpha=0.02)
    S_test = np.linspace(-1.0, 1.0, 21)[:, None]

    def error() -> float:
        diff = policy.mean_action(S_test) - _optimum(S_test)
        return float(np.sqrt(np.mean(np.sum(diff**2, axis=1))))

    err0 = error()
    rewards = []
    for _ in range(30):
        S = rng.uniform(-1.0, 1.0, (40, 1))
        W = policy.sample(S, rng)
        R = _bandit_reward(S, W)
        rewards.append(R.mean())
        info = policy.update(S, W, R)
        assert info.kl <= 0.5 + 1e-6
    assert error() < err0 / 10.0
    assert np.mean(rewards[-3:]) > 0.05 * np.mean(rewards[:3])  # rewards are negative
    assert np.mean(rewards[-10:]) > np.mean(rewards[10:20]) > np.mean(rewards[:10])


# ---------------------------------------------------------------------------- (b) KL bound
def test_kl_of_weights_is_bounded_and_grows_with_epsilon():
    S, W, R = _batch(1)
    kls, etas = [], []
    for eps in (0.1, 0.3, 1.0, 2.0):
        policy = _reps(np.zeros(2), np.eye(2), _features(), epsilon=eps)
        info = policy.update(S, W, R)
        assert info.kl <= eps + 1e-6
        assert info.kl == pytest.approx(eps, abs=1e-4)  # the bound is active at the optimum
        assert info.converged
        kls.append(info.kl)
        etas.append(info.eta)
    assert np.all(np.diff(kls) > 0) and np.all(np.diff(etas) < 0)


def test_dual_optimum_matches_features_and_is_scale_invariant():
    S, W, R = _batch(2)
    Phi_V = _features()(S)
    sol = solve_reps_dual(R, Phi_V, 0.5)
    # stationarity in v: the weighted feature mean equals the observed one (Eq. 2.19)
    np.testing.assert_allclose(Phi_V.T @ sol.weights, Phi_V.mean(axis=0), atol=1e-6)
    shifted = solve_reps_dual(3.0 * R - 7.0, Phi_V, 0.5)
    # equal up to the dual's L-BFGS-B tolerance (the last digits depend on the CPU's BLAS kernels)
    np.testing.assert_allclose(shifted.weights, sol.weights, atol=1e-6)
    assert shifted.eta == pytest.approx(3.0 * sol.eta, rel=1e-5)


# ---------------------------------------------------------------------------- (c) gradient
def test_dual_gradient_matches_finite_differences():
    S, W, R = _batch(3)
    Phi_V = _features()(S)
    phi_hat = Phi_V.mean(axis=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        x = np.concatenate([[rng.normal(0.0, 1.0)], rng.normal(0.0, 0.5, Phi_V.shape[1])])
        _, grad = reps_dual(x, R, Phi_V, phi_hat, 0.4)
        h = 1e-6
        fd = np.array(
            [
                (reps_dual(x + h * e, R, Phi_V, phi_hat, 0.4)[0] - reps_dual(x - h * e, R, Phi_V, phi_hat, 0.4)[0])
                / (2 * h)
                for e in np.eye(x.size)
            ]
        )
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------------------- (d) uniform weights
def test_equal_rewards_give_ols_mean_and_unbiased_residual_covariance():
    S, W, _ = _batch(4)
    feats = _features()
    policy = _reps(np.zeros(2), np.eye(2), feats, cecer_alpha=None, ridge=0.0)
    info = policy.update(S, W, np.full(S.shape[0], 3.0))
    Phi = feats(S)
    w_ols = np.linalg.lstsq(Phi, W, rcond=None)[0]
    np.testing.assert_allclose(policy.w, w_ols, atol=1e-10)
    resid = W - Phi @ w_ols
    np.testing.assert_allclose(policy.cov, resid.T @ resid / (S.shape[0] - 1), atol=1e-12)
    assert info.kl == pytest.approx(0.0, abs=1e-12)
    assert info.n_eff == pytest.approx(S.shape[0])
    assert info.eta == math.inf and info.to_dict()["eta"] is None
    json.dumps(info.to_dict())


def test_weighted_fit_matches_explicit_sums():
    S, W, R = _batch(5)
    Phi = _features()(S)
    d = np.random.default_rng(0).dirichlet(np.ones(S.shape[0]))
    w, Sigma = weighted_linear_gaussian_fit(Phi, W, d, ridge=0.0)
    sd = np.sqrt(d)[:, None]
    w_ref = np.linalg.lstsq(sd * Phi, sd * W, rcond=None)[0]
    np.testing.assert_allclose(w, w_ref, atol=1e-9)
    Sigma_ref = sum(di * np.outer(r, r) for di, r in zip(d, W - Phi @ w_ref)) / (1 - np.sum(d**2))
    np.testing.assert_allclose(Sigma, Sigma_ref, atol=1e-10)


# ---------------------------------------------------------------------------- (e) CECER
def test_cecer_reduces_entropy_by_alpha_times_n_eff():
    S, W, R = _batch(6)
    policy = _reps(np.zeros(2), 25.0 * np.eye(2), _features(), epsilon=1.0, cecer_alpha=0.01)
    info = policy.update(S, W, R)
    assert 0.0 < info.cecer_lambda < 1.0
    assert info.entropy_before - info.entropy_after == pytest.approx(0.01 * info.n_eff, abs=1e-9)
    assert info.entropy_after == pytest.approx(policy.entropy(), abs=1e-12)


def test_cecer_lambda_known_answers():
    Sq = np.array([[2.0, 0.3], [0.3, 1.0]])
    target = 0.4
    lam = cecer_lambda(Sq, 0.5 * Sq, target)
    # f(lam) = -(2/2) log(lam + 0.5 (1 - lam)) = target
    assert lam == pytest.approx((math.exp(-target) - 0.5) / 0.5, abs=1e-10)
    combined = lam * Sq + (1 - lam) * 0.5 * Sq
    assert gaussian_entropy(Sq) - gaussian_entropy(combined) == pytest.approx(target, abs=1e-10)
    assert cecer_lambda(Sq, 0.5 * Sq, 0.0) == 1.0  # no reduction wanted: keep Sigma_q
    assert cecer_lambda(Sq, 2.0 * Sq, 0.3) == 1.0  # never increase the entropy
    assert cecer_lambda(Sq, 0.5 * Sq, 5.0) == 0.0  # unreachable: largest available reduction


def test_cecer_alpha_zero_keeps_covariance_and_none_gives_weighted_ml():
    S, W, R = _batch(7)
    cov0 = np.array([[1.5, 0.2], [0.2, 0.8]])
    keep = _reps(np.zeros(2), cov0, _features(), cecer_alpha=0.0)
    info = keep.update(S, W, R)
    assert info.cecer_lambda == 1.0
    np.testing.assert_allclose(keep.cov, cov0, atol=1e-14)

    ml = _reps(np.zeros(2), cov0, _features(), cecer_alpha=None)
    info = ml.update(S, W, R)
    assert info.cecer_lambda is None
    feats = _features()
    d = solve_reps_dual(R, feats(S), ml.epsilon).weights
    w_ref, Sigma_ref = weighted_linear_gaussian_fit(feats(S), W, d, ridge=ml.ridge)
    np.testing.assert_allclose(ml.cov, Sigma_ref, atol=1e-12)
    np.testing.assert_allclose(ml.w, w_ref, atol=1e-12)


# ---------------------------------------------------------------------------- (f) sampling, IO, validation
def test_sampling_is_seeded_and_matches_the_gaussian():
    cov = np.array([[1.0, 0.4], [0.4, 0.5]])
    policy = _reps(np.array([1.0, -2.0]), cov, _features())
    S = np.zeros((20000, 1))
    a = policy.sample(S, np.random.default_rng(11))
    np.testing.assert_array_equal(a, policy.sample(S, np.random.default_rng(11)))
    assert not np.array_equal(a, policy.sample(S, np.random.default_rng(12)))
    np.testing.assert_allclose(a.mean(axis=0), [1.0, -2.0], atol=0.03)
    np.testing.assert_allclose(np.cov(a.T), cov, atol=0.03)
    assert policy.sample(np.array([0.3]), np.random.default_rng(0)).shape == (2,)
    np.testing.assert_allclose(policy.mean_action(np.array([[0.7], [-0.2]])), [[1.0, -2.0]] * 2)
    lp = policy.log_prob(S[:5], a[:5])
    np.testing.assert_allclose(lp, scipy.stats.multivariate_normal([1.0, -2.0], cov).logpdf(a[:5]))


def test_to_dict_round_trip():
    S, W, R = _batch(8)
    policy = _reps(np.zeros(2), np.eye(2), _features(), bounds=[[-3, 3], [-3, 3]])
    policy.update(S, W, R)
    clone = ContextualREPS.from_dict(json.loads(json.dumps(policy.to_dict())))
    np.testing.assert_array_equal(clone.w, policy.w)
    np.testing.assert_array_equal(clone.cov, policy.cov)
    np.testing.assert_array_equal(clone.param_bounds, policy.param_bounds)
    assert clone.value_features is clone.features
    np.testing.assert_array_equal(clone.sample(S, np.random.default_rng(0)), policy.sample(S, np.random.default_rng(0)))


@pytest.mark.parametrize("which", ["S", "W", "R"])
def test_update_refuses_nan(which):
    data = dict(zip("SWR", _batch(9)))
    data[which] = data[which].copy()
    data[which].flat[3] = np.nan
    policy = _reps(np.zeros(2), np.eye(2), _features())
    with pytest.raises(InvalidData, match=which):
        policy.update(data["S"], data["W"], data["R"])


def test_update_refuses_mismatched_or_too_few_samples():
    S, W, R = _batch(10)
    policy = _reps(np.zeros(2), np.eye(2), _features())
    with pytest.raises(InvalidData, match="same number"):
        policy.update(S, W[:-1], R)
    with pytest.raises(InvalidData, match="at least 2"):
        policy.update(S[:1], W[:1], R[:1])


def test_extreme_rewards_keep_covariance_positive_definite():
    S, W, _ = _batch(11)
    R = np.zeros(S.shape[0])
    R[0] = 1e9
    policy = _reps(np.zeros(2), np.eye(2), _features(), epsilon=5.0, cecer_alpha=None)
    info = policy.update(S, W, R)
    assert np.all(np.isfinite(policy.cov)) and np.all(np.isfinite(policy.w))
    assert np.linalg.eigvalsh(policy.cov).min() >= policy.min_eigenvalue * (1 - 1e-9)
    assert info.kl <= 5.0 + 1e-6 and info.n_eff >= 1.0


def test_initial_mean_is_constant_with_bias_and_fitted_at_centres_without():
    S = np.linspace(-1.5, 1.5, 7)[:, None]
    policy = _reps(np.array([0.5, -1.0]), np.eye(2), _features())
    np.testing.assert_allclose(policy.mean_action(S), [[0.5, -1.0]] * 7, atol=1e-15)
    feats = _rbf(np.linspace(-1.0, 1.0, 5)[:, None], bandwidth=0.3, bias=False)
    no_bias = _reps(np.array([0.5, -1.0]), np.eye(2), feats)
    np.testing.assert_allclose(no_bias.mean_action(feats.centres), [[0.5, -1.0]] * 5, atol=1e-4)


def test_free_bias_keeps_a_constant_mean_far_from_the_centres():
    """A context-independent mean is fitted by the intercept alone when the bias is not penalised; with the ridge on
    every weight it is shared with the RBF features of the centres and shrinks towards 0 away from them."""
    rng = np.random.default_rng(0)
    # demonstrations on two objects: two tight clusters of contexts, two RBF centres in each
    S = np.vstack([np.zeros((6, 3)), np.full((6, 3), 10.0)]) + 1e-4 * rng.normal(size=(12, 3))
    W = np.tile([0.2, -0.1], (12, 1))
    feats = _rbf(S[[0, 1, 6, 7]], bandwidth=1.0, bias=True)
    far = np.full((1, 3), 5.0)  # a third object, between the two
    w_pen, _ = weighted_linear_gaussian_fit(feats(S), W, np.ones(12), ridge=1e-6)
    w_free, _ = weighted_linear_gaussian_fit(feats(S), W, np.ones(12), ridge=1e-6, free_columns=1)
    assert np.allclose(feats(S) @ w_free, W, atol=1e-6) and np.allclose(feats(far) @ w_free, W[:1], atol=1e-6)
    assert np.allclose(feats(S) @ w_pen, W, atol=1e-4)  # both fit the demonstrations...
    assert np.allclose(feats(far) @ w_pen, 0.5 * W[:1], atol=0.01)  # ...but the penalised one halves the mean
    policy = _reps(np.zeros(2), 0.1 * np.eye(2), feats, free_bias=True)
    policy.update(S, W + 0.01 * rng.normal(size=W.shape), rng.normal(size=12))
    assert np.allclose(policy.mean_action(far), [[0.2, -0.1]], atol=0.02)
    assert ContextualREPS.from_dict(policy.to_dict()).free_bias


# ---------------------------------------------------------------------------- prior on the mean (mean_prior)
def test_regularised_fit_matches_the_normal_equations():
    rng = np.random.default_rng(4)
    Phi = np.hstack([np.ones((30, 1)), rng.uniform(0.0, 1.0, (30, 3))])
    W = rng.normal(size=(30, 2))
    d = rng.uniform(0.1, 1.0, 30)
    w_prior = rng.normal(size=(4, 2))
    ridge, tau = 0.03, 0.2
    w, Sigma = weighted_linear_gaussian_fit(Phi, W, d, ridge, w_prior, prior_weight=tau, free_columns=1)
    D = np.diag(d / d.sum())
    P = np.diag([0.0, 1.0, 1.0, 1.0])  # the intercept is not shrunk towards 0
    want = np.linalg.solve(Phi.T @ D @ Phi + ridge * P + tau * np.eye(4), Phi.T @ D @ W + tau * w_prior)
    np.testing.assert_allclose(w, want, rtol=1e-10, atol=1e-12)
    resid = W - Phi @ want
    dn = d / d.sum()
    np.testing.assert_allclose(Sigma, (resid * dn[:, None]).T @ resid / (1 - np.sum(dn**2)), rtol=1e-10)
    # no prior weight: the prior weights are ignored; a huge one returns them
    np.testing.assert_array_equal(
        weighted_linear_gaussian_fit(Phi, W, d, ridge, w_prior)[0], weighted_linear_gaussian_fit(Phi, W, d, ridge)[0]
    )
    np.testing.assert_allclose(
        weighted_linear_gaussian_fit(Phi, W, d, 0.0, w_prior, prior_weight=1e12)[0], w_prior, atol=1e-9
    )
    with pytest.raises(InvalidData):
        weighted_linear_gaussian_fit(Phi, W, d, 0.0, None, prior_weight=1.0)
    with pytest.raises(InvalidData):
        weighted_linear_gaussian_fit(Phi, W, d, 0.0, w_prior[:3], prior_weight=1.0)


def test_mean_prior_keeps_the_policy_where_the_samples_say_nothing():
    """Samples only in s in [-1, -0.5]: without the prior the fitted mean at s = 1 (RBF centres at -1, 0, 1) is an
    extrapolation of those samples; with it the mean there stays near the current policy, while in the sampled
    region both fits follow the samples."""
    rng = np.random.default_rng(5)
    feats = _rbf(np.array([[-1.0], [0.0], [1.0]]), bandwidth=0.5, scale=[1.0])
    S = rng.uniform(-1.0, -0.5, (40, 1))
    target = np.hstack([3.0 + 4.0 * S, -S])  # the good motions change steeply with the context
    W = target + 0.1 * rng.normal(size=(40, 2))
    R = -np.sum((W - target) ** 2, axis=1)
    plain = _reps(np.zeros(2), np.eye(2), feats, epsilon=1.0, cecer_alpha=None)
    prior = _reps(np.zeros(2), np.eye(2), feats, epsilon=1.0, cecer_alpha=None, mean_prior=1.0)
    info = plain.update(S, W, R)
    prior.update(S, W, R)
    inside, outside = np.array([[-0.75]]), np.array([[1.0]])
    for policy in (plain, prior):
        np.testing.assert_allclose(policy.mean_action(inside), np.hstack([3.0 + 4.0 * inside, -inside]), atol=0.3)
    assert np.linalg.norm(plain.mean_action(outside)) > 3.0  # moved by the samples far away
    assert np.linalg.norm(prior.mean_action(outside)) < 0.5  # stays at the initial mean 0
    assert info.n_eff > 1.0
    clone = ContextualREPS.from_dict(json.loads(json.dumps(prior.to_dict())))
    assert clone.mean_prior == 1.0
    np.testing.assert_array_equal(clone.mean_action(outside), prior.mean_action(outside))
    with pytest.raises(ConfigError):
        _reps(np.zeros(2), np.eye(2), feats, mean_prior=-1.0)


def test_mean_prior_zero_is_the_thesis_update():
    S, W, R = _batch(seed=6)
    a = _reps(np.zeros(2), np.eye(2), _features(), epsilon=0.5)
    b = _reps(np.zeros(2), np.eye(2), _features(), epsilon=0.5, mean_prior=0.0)
    a.update(S, W, R)
    b.update(S, W, R)
    np.testing.assert_array_equal(a.w, b.w)
    np.testing.assert_array_equal(a.cov, b.cov)


def test_settings_are_keyword_only_and_required():
    feats = _features()
    with pytest.raises(TypeError):
        ContextualREPS(np.zeros(2), np.eye(2), feats, 1.0, 0.02, 1e-6, 0.0, False)  # settings by position
    with pytest.raises(TypeError):
        ContextualREPS(np.zeros(2), np.eye(2), feats)  # epsilon, cecer_alpha, ... come from the config model
    with pytest.raises(TypeError):
        RBFContextFeatures(np.zeros((2, 1)), bandwidth=1.0)  # variance and bias too
