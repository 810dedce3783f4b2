"""Active-learning criterion (Eq. 3.7): M-space Laplace KL, expected information gain, BALD."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate
from scipy.special import log_ndtr

import prefgrasp_core.active as active
from prefgrasp_core.active import InfoGain, ask, bald_information_gain, expected_information_gain, laplace_kl
from prefgrasp_core.errors import ConfigError, InvalidPreference
from prefgrasp_core.gp.kernels import SquaredExponential
from prefgrasp_core.gp.preference import laplace_add_pairs, laplace_posterior, laplace_predictive, predictive_preference

LN2 = math.log(2.0)


def _problem(n=10, seed=0):
    X = np.random.default_rng(seed).uniform(0, 3, (n, 2))
    return SquaredExponential(lengthscale=[1.0, 1.0], variance=1.5)(X) + 1e-3 * np.eye(n)


PAIRS = np.array([[0, 1], [2, 3], [1, 4], [5, 6], [0, 6]])


def _dense_precision(K, st):
    A = np.zeros((st.n_pairs, K.shape[0]))
    A[np.arange(st.n_pairs), st.pairs[:, 0]] = 1.0
    A[np.arange(st.n_pairs), st.pairs[:, 1]] = -1.0
    return np.linalg.inv(K) + A.T @ np.diag(st.w) @ A


def _dense_kl(K, after, before):
    P0, P1 = _dense_precision(K, before), _dense_precision(K, after)
    S1 = np.linalg.inv(P1)
    d = before.f - after.f
    n = K.shape[0]
    return 0.5 * (np.trace(P0 @ S1) + d @ P0 @ d - n - np.linalg.slogdet(P0)[1] + np.linalg.slogdet(P1)[1])


@pytest.mark.parametrize("before_pairs", [PAIRS, np.zeros((0, 2), dtype=int)])
def test_mspace_kl_equals_dense_kl(before_pairs):
    K = _problem()
    before = laplace_posterior(K, before_pairs, 1.0, tol=1e-12)
    after = laplace_posterior(K, np.vstack([before_pairs, [[7, 2], [8, 0]]]).astype(int), 1.0, tol=1e-12)
    want = _dense_kl(K, after, before)
    assert want > 0.05
    assert laplace_kl(K, after, before) == pytest.approx(want, rel=1e-9)
    # and for pair sets that are not nested
    other = laplace_posterior(K, np.array([[9, 3], [4, 5]]), 1.0, tol=1e-12)
    assert laplace_kl(K, other, before) == pytest.approx(_dense_kl(K, other, before), rel=1e-9)
    assert laplace_kl(K, before, before) == pytest.approx(0.0, abs=1e-12)


def test_eig_is_the_predictive_weighted_dense_kl():
    K = _problem()
    before = laplace_posterior(K, PAIRS, 1.0, tol=1e-12)
    info = expected_information_gain(K, PAIRS, 1.0, (7, 2), state=before, tol=1e-12)
    kls = [
        _dense_kl(K, laplace_posterior(K, np.vstack([PAIRS, [new]]), 1.0, tol=1e-12), before)
        for new in ([7, 2], [2, 7])
    ]
    idx = np.array([7, 2])
    mean2, cov2 = laplace_predictive(before, K[:, idx], K[np.ix_(idx, idx)], full_cov=True)
    p = float(predictive_preference(mean2[0] - mean2[1], cov2[0, 0] + cov2[1, 1] - 2 * cov2[0, 1], 1.0))
    assert info.p_first == pytest.approx(p, rel=1e-12)
    assert info.kl_first == pytest.approx(kls[0], rel=1e-7)
    assert info.kl_second == pytest.approx(kls[1], rel=1e-7)
    assert info.value == pytest.approx(p * kls[0] + (1 - p) * kls[1], rel=1e-7)
    # reusing the state or letting the function solve it gives the same answer
    assert expected_information_gain(K, PAIRS, 1.0, (7, 2), tol=1e-12).value == pytest.approx(info.value, rel=1e-9)


def test_eig_small_for_settled_pairs_and_large_for_new_points():
    X = np.random.default_rng(0).uniform(0, 3, (12, 2))
    X[10:] = [[20.0, 20.0], [26.0, 20.0]]  # far from everything compared, and from each other
    K = SquaredExponential(lengthscale=[1.0, 1.0], variance=1.5)(X) + 1e-3 * np.eye(12)
    settled = np.array([[0, 1]] * 60 + [[i, i + 1] for i in range(2, 8) for _ in range(15)])
    st = laplace_posterior(K, settled, 1.0)
    repeated = expected_information_gain(K, settled, 1.0, (0, 1), state=st)
    chain_ends = expected_information_gain(K, settled, 1.0, (2, 8), state=st)  # hugely separated
    new_point = expected_information_gain(K, settled, 1.0, (10, 11), state=st)  # never compared
    assert repeated.p_first > 0.9
    assert repeated.value < 0.02
    assert chain_ends.value < 0.02
    assert new_point.value > 0.1
    assert new_point.value > 10 * max(repeated.value, chain_ends.value)


def test_eig_is_non_negative_and_deterministic():
    K = _problem(n=9, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(10):
        a, b = rng.choice(9, size=2, replace=False)
        info = expected_information_gain(K, PAIRS[:3], 1.0, (int(a), int(b)))
        assert isinstance(info, InfoGain)
        assert info.value >= 0.0 and info.kl_first >= 0.0 and info.kl_second >= 0.0
        assert 0.0 < info.p_first < 1.0
        assert expected_information_gain(K, PAIRS[:3], 1.0, (int(a), int(b))) == info


def test_eig_with_no_previous_preferences():
    K = _problem(n=4)
    info = expected_information_gain(K, np.zeros((0, 2), dtype=int), 1.0, (0, 1))
    assert info.p_first == pytest.approx(0.5)
    assert info.kl_first == pytest.approx(info.kl_second, rel=1e-9)  # symmetric prior
    assert info.value > 0.0


def test_invalid_candidates_and_thresholds():
    K = _problem(n=4)
    for bad in [(1, 1), (0, 9), (-1, 2), "ab"]:
        with pytest.raises(InvalidPreference):
            expected_information_gain(K, [], 1.0, bad)
    info = InfoGain(value=0.4, p_first=0.5, kl_first=0.4, kl_second=0.4)
    assert ask(info, 0.3) and not ask(info, 0.5) and not ask(info, 0.4)
    with pytest.raises(ConfigError):
        ask(info, -0.1)


def _exact_mutual_information(mu, v, noise):
    s = math.sqrt(2.0) * noise
    sd = math.sqrt(v)

    def binary_entropy(x):
        lp, lq = log_ndtr(x), log_ndtr(-x)
        return -(np.exp(lp) * lp + np.exp(lq) * lq)

    def integrand(d):
        return binary_entropy(d / s) * math.exp(-0.5 * ((d - mu) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))

    expected, _ = integrate.quad(integrand, mu - 12 * sd, mu + 12 * sd, points=[0.0], limit=200)
    return binary_entropy(mu / math.sqrt(s * s + v)) - expected


@pytest.mark.parametrize("mu", [0.0, 0.7, 3.0])
@pytest.mark.parametrize("v", [0.05, 1.0, 30.0])
@pytest.mark.parametrize("noise", [0.3, 1.0])
def test_bald_matches_exact_mutual_information(mu, v, noise):
    cov = np.array([[0.6 * v + 0.2, 0.2], [0.2, 0.4 * v + 0.2]])  # Var(f_a - f_b) = v
    value = bald_information_gain(np.array([mu + 1.0, 1.0]), cov, noise)
    assert 0.0 <= value <= LN2
    assert value == pytest.approx(_exact_mutual_information(mu, v, noise), abs=5e-3)


def test_bald_limits():
    assert bald_information_gain([0.0, 0.0], np.zeros((2, 2)), 1.0) == pytest.approx(0.0, abs=1e-12)
    assert bald_information_gain([0.0, 0.0], np.eye(2) * 1e8, 1.0) == pytest.approx(LN2, abs=1e-3)
    assert bald_information_gain([50.0, 0.0], np.eye(2), 1.0) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("guard", [0.0, 1e300])  # every trace term by the quotient / directly
def test_nested_kl_shortcut_equals_dense_kl(monkeypatch, guard):
    monkeypatch.setattr(active, "_QUOTIENT_GUARD", guard)
    K = _problem(n=12, seed=2)
    pairs = np.array([[0, 1], [2, 3], [1, 4], [5, 6], [0, 6], [7, 8], [9, 10], [11, 2]])
    pairs = np.vstack([pairs, pairs[:4]])  # repeated pairs: confident, small weights
    before = laplace_posterior(K, pairs, 0.4, tol=1e-12)
    after = laplace_add_pairs(K, before, np.array([[6, 0], [3, 9]]), tol=1e-12)
    assert laplace_kl(K, after, before) == pytest.approx(_dense_kl(K, after, before), rel=1e-9)


def test_nested_and_general_kl_formulas_agree():
    K = _problem(n=10, seed=4)
    before = laplace_posterior(K, PAIRS, 1.0, tol=1e-12)
    after = laplace_add_pairs(K, before, np.array([[8, 3]]), tol=1e-12)
    # the same posterior with its pairs listed in another order is not recognised as nested
    order = np.arange(before.n_pairs)[::-1]
    shuffled = laplace_posterior(K, PAIRS[order], 1.0, tol=1e-12, a_init=before.a)
    np.testing.assert_allclose(shuffled.f, before.f, atol=1e-9)
    assert laplace_kl(K, after, shuffled) == pytest.approx(laplace_kl(K, after, before), rel=1e-8)
