"""The per-comparison likelihoods: derivatives against finite differences, safe tails, the predictive."""

import math

import numpy as np
import pytest
from scipy.special import expit, log_ndtr, ndtr

from prefgrasp_core.active import bald_information_gain
from prefgrasp_core.errors import ConfigError
from prefgrasp_core.gp.likelihoods import PROBIT, Likelihood, log_ndtr_diff
from prefgrasp_core.gp.probit import _probit_terms

Z = np.linspace(-7.0, 7.0, 57)
BANDED = Likelihood("probit", 0.6)
LOGIT = Likelihood("logit")


def _rows(lik, tie_value, m, noise=1.0):
    return lik.bind(np.full(m, tie_value) if lik.tie_band is not None else None, noise)


def _fd(fun, x, eps=1e-5):
    return (fun(x + eps) - fun(x - eps)) / (2.0 * eps)


@pytest.mark.parametrize(
    ("lik", "tie"), [(LOGIT, False), (BANDED, False), (BANDED, True), (Likelihood("probit", 3.0), True)]
)
def test_derivatives_in_z_match_finite_differences(lik, tie):
    rows = _rows(lik, tie, Z.size)
    log_p, r, h, dh = rows.terms(Z)
    np.testing.assert_allclose(r, _fd(lambda z: rows.terms(z)[0], Z), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(h, -_fd(lambda z: rows.terms(z)[1], Z), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(dh, _fd(lambda z: rows.terms(z)[2], Z), rtol=1e-5, atol=1e-8)
    assert np.all(h > 0.0) and np.all(h <= (0.25 if lik.kind == "logit" else 1.0))  # log-concave: W is PSD
    np.testing.assert_array_equal(rows.log_lik(Z), log_p)


@pytest.mark.parametrize("tie", [False, True])
def test_band_derivatives_match_finite_differences(tie):
    def at(delta):
        return _rows(Likelihood("probit", delta), tie, Z.size, noise=0.8)

    rows = at(0.6)
    s = rows.s
    l_b, r_b, h_b = rows.band_terms(Z)
    # b = delta / s: differentiate in delta and rescale
    for got, k in ((l_b, 0), (r_b, 1), (h_b, 2)):
        fd = _fd(lambda d, k=k: at(d).terms(Z)[k], 0.6) * s
        np.testing.assert_allclose(got, fd, rtol=1e-5, atol=1e-8)


def test_plain_probit_is_todays_arithmetic_bit_for_bit():
    rows = PROBIT.bind(None, 1.3)
    for got, old in zip(rows.terms(Z), _probit_terms(Z), strict=True):
        np.testing.assert_array_equal(got, old)
    np.testing.assert_array_equal(rows.log_lik(Z), log_ndtr(Z))
    assert rows.s == math.sqrt(2.0) * 1.3
    assert rows.cold_objective(7) == 7 * math.log(2.0)


def test_tie_likelihood_is_safe_in_both_tails():
    rows = _rows(BANDED, True, 5)
    z = np.array([-60.0, -30.0, 0.0, 30.0, 60.0])
    log_p, r, h, _ = rows.terms(z)
    assert np.all(np.isfinite(log_p)) and np.all(np.isfinite(r)) and np.all((h >= 0.0) & (h <= 1.0))
    np.testing.assert_allclose(log_p, log_p[::-1])  # symmetric in z
    b = rows.b
    assert log_p[2] == pytest.approx(math.log(ndtr(b) - ndtr(-b)), rel=1e-12)
    # far out, Phi(b - z) - Phi(-b - z) ~ Phi(b - z): the difference of two tiny tails, not 0 - 0
    assert log_p[4] == pytest.approx(float(log_ndtr(b - 60.0)), rel=1e-2)
    assert log_p[4] < log_p[3] < log_p[2]
    np.testing.assert_allclose(
        log_ndtr_diff([1.0, -3.0, 9.0], [0.5, -4.0, 8.0]),
        np.log([ndtr(1.0) - ndtr(0.5), ndtr(-3.0) - ndtr(-4.0), ndtr(-8.0) - ndtr(-9.0)]),
        rtol=1e-10,
    )


def test_logit_scale_matches_the_probit_slope_and_curvature_at_zero():
    noise = 0.7
    eps = 1e-6
    slope = [
        (lik.answer_probs(eps, noise)[0] - lik.answer_probs(-eps, noise)[0]) / (2 * eps) for lik in (PROBIT, LOGIT)
    ]
    assert slope[0] == pytest.approx(slope[1], rel=1e-8)
    w = [lik.bind(None, noise).terms(np.zeros(1))[2][0] / lik.scale(noise) ** 2 for lik in (PROBIT, LOGIT)]
    assert w[0] == pytest.approx(w[1], rel=1e-12) and w[0] == pytest.approx(1.0 / (math.pi * noise**2))


def _brute_force(lik, mu, v, noise, entropy):
    d = np.linspace(mu - 12 * math.sqrt(v), mu + 12 * math.sqrt(v), 400001)
    dens = np.exp(-0.5 * (d - mu) ** 2 / v) / math.sqrt(2 * math.pi * v)
    p = lik.answer_probs(d, noise)
    if entropy:
        g = -np.sum(np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0), axis=-1)
        return np.trapezoid(dens * g, d)
    return np.trapezoid(dens[:, None] * p, d, axis=0)


@pytest.mark.parametrize("lik", [LOGIT, BANDED])
@pytest.mark.parametrize(("mu", "v"), [(0.3, 0.5), (-2.0, 4.0), (5.0, 0.01), (0.0, 60.0)])
def test_predictive_and_expected_entropy_match_brute_force_integration(lik, mu, v):
    probs = lik.predictive(mu, v, 0.9)[0]
    assert probs.sum() == pytest.approx(1.0, abs=1e-10)
    np.testing.assert_allclose(probs, _brute_force(lik, mu, v, 0.9, False), atol=2e-7)
    assert lik.expected_entropy(mu, v, 0.9)[0] == pytest.approx(_brute_force(lik, mu, v, 0.9, True), abs=2e-7)


def test_banded_predictive_is_the_closed_form():
    mu, v, noise, delta = 0.4, 0.7, 1.1, 0.6
    c = math.sqrt(2 * noise**2 + v)
    probs = Likelihood("probit", delta).predictive(mu, v, noise)[0]
    np.testing.assert_allclose(probs[:2], [ndtr((mu - delta) / c), ndtr((-mu - delta) / c)], rtol=1e-12)
    np.testing.assert_allclose(Likelihood("logit").predictive([0.0], [0.0], 1.0)[0], [0.5, 0.5])
    assert expit(0.0) == 0.5


def test_three_outcome_mutual_information_is_bounded_by_ln3_and_exceeds_the_forced_choice():
    cov = np.eye(2) * 1e4
    three = bald_information_gain([0.0, 0.0], cov, 1.0, BANDED)
    two = bald_information_gain([0.0, 0.0], cov, 1.0)
    assert two < three <= math.log(3.0)
    assert bald_information_gain([0.0, 0.0], np.zeros((2, 2)), 1.0, BANDED) == pytest.approx(0.0, abs=1e-12)
    assert 0.0 < bald_information_gain([0.2, 0.0], np.eye(2), 1.0, LOGIT) <= math.log(2.0)


def test_bad_likelihood_settings_are_refused():
    for band in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="tie_band"):
            Likelihood("probit", band)
    with pytest.raises(ConfigError, match="logit"):
        Likelihood("logit", 0.5)
    with pytest.raises(ConfigError, match="likelihood"):
        Likelihood("cauchit")
    with pytest.raises(ConfigError, match="tie band"):
        PROBIT.bind(np.array([False, True]), 1.0)
