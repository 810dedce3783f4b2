"""'Equal' answers as data (ordinal probit tie band) and the logit likelihood in the preference GP."""

import math

import numpy as np
import pydantic
import pytest
import scipy.optimize
from scipy.special import log_expit, log_ndtr, ndtr

from prefgrasp_core.active import expected_information_gain
from prefgrasp_core.components.oracles import SyntheticOracle, SyntheticOracleConfig
from prefgrasp_core.components.reward_models import GPPreferenceConfig, GPPreferenceModel
from prefgrasp_core.errors import ConfigError, InvalidData, InvalidPreference
from prefgrasp_core.gp.kernels import SquaredExponential
from prefgrasp_core.gp.likelihoods import Likelihood
from prefgrasp_core.gp.preference import GPPreference, laplace_add_pairs, laplace_posterior
from prefgrasp_core.interfaces import Query

X4 = np.array([[0.0], [0.7], [1.5], [2.4]])
K4 = SquaredExponential(lengthscale=1.0, variance=1.5, input_dim=1)(X4) + 1e-6 * np.eye(4)
PAIRS4 = np.array([[3, 0], [2, 0], [3, 1]])
TIES4 = np.array([[1, 2], [0, 1]])


def _gp(**settings) -> GPPreference:
    config = GPPreferenceConfig()
    base = dict(
        kernel=None,
        noise=config.noise,
        fit_noise=config.fit_noise,
        n_restarts=0,
        standardize_x=True,
        hyperprior=None,
        likelihood=config.likelihood,
        tie_band=config.tie_band,
        fit_tie_band=config.fit_tie_band,
    )
    return GPPreference(**{**base, **settings})


def _neg_log_posterior(f, K, pairs, ties, noise, kind="probit", band=None):
    """The exact objective, written out without the package's likelihood code."""
    d = f[pairs[:, 0]] - f[pairs[:, 1]]
    if kind == "logit":
        log_lik = np.sum(log_expit(d / (0.5 * math.sqrt(math.pi) * noise)))
    else:
        s = math.sqrt(2.0) * noise
        delta = 0.0 if band is None else band
        log_lik = np.sum(log_ndtr((d - delta) / s))
        if len(ties):
            dt = f[ties[:, 0]] - f[ties[:, 1]]
            log_lik += np.sum(np.log(ndtr((delta - dt) / s) - ndtr((-delta - dt) / s)))
    return -log_lik + 0.5 * f @ np.linalg.solve(K, f)


@pytest.mark.parametrize(
    ("kind", "band", "ties"), [("probit", 0.5, TIES4), ("probit", 1.7, TIES4[:1]), ("logit", None, TIES4[:0])]
)
def test_laplace_mode_is_the_minimum_of_the_exact_negative_log_posterior(kind, band, ties):
    noise = 0.6
    state = laplace_posterior(K4, PAIRS4, noise, tol=1e-12, ties=ties, likelihood=Likelihood(kind, band))
    res = scipy.optimize.minimize(
        _neg_log_posterior, np.zeros(4), args=(K4, PAIRS4, ties, noise, kind, band), method="BFGS", tol=1e-12
    )
    assert state.converged
    np.testing.assert_allclose(state.f, res.x, atol=1e-5)
    assert state.objective == pytest.approx(res.fun, abs=1e-9)
    assert state.n_ties == len(ties) and state.n_pairs == len(PAIRS4) + len(ties)


def test_a_tie_pulls_the_two_latents_together_and_dropping_it_does_not():
    X = np.linspace(0.0, 3.0, 6)[:, None]
    pairs = np.array([[5, 0], [4, 1], [3, 0], [5, 2], [2, 0]])
    ties = np.array([[1, 4], [1, 4]])
    kw = dict(kernel=SquaredExponential(lengthscale=1.0, variance=1.0, input_dim=1), optimize=False)
    without = _gp(**kw).fit(X, pairs)
    with_ties = _gp(**kw).fit(X, pairs, ties=ties)
    gap = [abs(m.latent_[4] - m.latent_[1]) for m in (without, with_ties)]
    assert gap[1] < 0.8 * gap[0]
    # the component: ties = "model" passes them on, ties = "drop" gives the tie-free fit exactly
    modelled = GPPreferenceModel(1, GPPreferenceConfig(ties="model")).fit(X, pairs, optimize=False, ties=ties)
    dropped = GPPreferenceModel(1, GPPreferenceConfig(ties="drop")).fit(X, pairs, optimize=False, ties=ties)
    plain = GPPreferenceModel(1, GPPreferenceConfig(ties="drop")).fit(X, pairs, optimize=False)
    np.testing.assert_array_equal(dropped.model.latent_, plain.model.latent_)
    assert abs(np.diff(modelled.model.latent_[[1, 4]])[0]) < 0.8 * abs(np.diff(dropped.model.latent_[[1, 4]])[0])
    assert modelled.model.fit_info_["n_ties"] == 2 and "n_ties" not in dropped.model.fit_info_


def _evidence_fd(model, theta, eps=1e-5):
    grad = np.empty_like(theta)
    for i in range(theta.size):
        e = np.zeros_like(theta)
        e[i] = eps
        grad[i] = (model.log_evidence(theta + e) - model.log_evidence(theta - e)) / (2 * eps)
    return grad


@pytest.mark.parametrize(
    ("settings", "use_ties"),
    [
        (dict(fit_tie_band=True), True),
        (dict(fit_tie_band=True, fit_noise=True), True),
        (dict(fit_noise=True, tie_band=0.3), True),
        (dict(likelihood="logit", fit_noise=True), False),
    ],
)
def test_evidence_gradient_with_ties_matches_finite_differences(settings, use_ties):
    rng = np.random.default_rng(4)
    X = rng.uniform(0.0, 3.0, size=(10, 2))
    u = np.sin(X[:, 0]) + X[:, 1]
    idx = rng.integers(0, 10, size=(30, 2))
    idx = idx[idx[:, 0] != idx[:, 1]]
    diff = u[idx[:, 0]] - u[idx[:, 1]] + rng.normal(0, 0.7, len(idx))
    close = np.abs(diff) < 0.4
    pairs = np.where(diff[~close, None] > 0, idx[~close], idx[~close][:, ::-1])
    ties = idx[close] if use_ties else None
    assert not use_ties or len(ties) >= 3
    kernel = SquaredExponential(lengthscale=[0.8, 1.3], variance=1.7)
    model = _gp(kernel=kernel, optimize=False, **settings).fit(X, pairs, ties=ties)
    theta = kernel.theta
    if model.fit_noise:
        theta = np.append(theta, math.log(0.8))
    if use_ties and model.fit_tie_band:
        theta = np.append(theta, math.log(0.45))
    logz, grad = model.log_evidence(theta, eval_gradient=True)
    assert np.isfinite(logz)
    np.testing.assert_allclose(grad, _evidence_fd(model, theta), rtol=1e-4, atol=1e-6)


def test_fitted_tie_band_moves_towards_the_band_that_made_the_ties_and_round_trips():
    rng = np.random.default_rng(7)
    X = rng.uniform(-2.0, 2.0, size=(40, 2))
    u = X[:, 0] - 0.5 * X[:, 1] ** 2
    idx = rng.integers(0, 40, size=(260, 2))
    idx = idx[idx[:, 0] != idx[:, 1]]
    diff = u[idx[:, 0]] + rng.normal(0, 1, len(idx)) - u[idx[:, 1]] - rng.normal(0, 1, len(idx))
    close = np.abs(diff) < 1.0  # the oracle's band: delta = 1 in the units of its noise (sigma_n = 1)
    pairs = np.where(diff[~close, None] > 0, idx[~close], idx[~close][:, ::-1])
    model = _gp(fit_tie_band=True, tie_band=0.1).fit(X, pairs, ties=idx[close])
    band = model.fit_info_["tie_band"]
    assert band == model.tie_band_ and 0.6 < band < 1.6
    again = GPPreference.from_dict(model.to_dict())
    assert again.tie_band_ == band and again.likelihood == "probit" and again.fit_tie_band
    np.testing.assert_allclose(again.latent_, model.latent_, atol=1e-6)
    np.testing.assert_array_equal(again.ties_, idx[close])
    Xa, Xb = X[:5], X[5:10]
    np.testing.assert_allclose(again.prob_prefer(Xa, Xb), model.prob_prefer(Xa, Xb), atol=1e-8)


def test_three_outcome_information_gain():
    lik = Likelihood("probit", 0.5)
    state = laplace_posterior(K4, PAIRS4, 1.0, tol=1e-12, ties=TIES4[:1], likelihood=lik)
    info = expected_information_gain(K4, PAIRS4, 1.0, (0, 2), state=state, ties=TIES4[:1])
    assert info.p_first + (1 - info.p_first - info.p_tie) + info.p_tie == pytest.approx(1.0)
    assert 0.0 < info.p_tie < 1.0 and info.kl_tie > 0.0
    p_second = 1.0 - info.p_first - info.p_tie
    expected = info.p_first * info.kl_first + p_second * info.kl_second + info.p_tie * info.kl_tie
    assert info.value == pytest.approx(expected, rel=1e-12)
    # the tie appended to the solved state is the posterior with that tie from scratch
    after = laplace_add_pairs(K4, state, [], tol=1e-12, new_ties=[[0, 2]])
    direct = laplace_posterior(K4, PAIRS4, 1.0, tol=1e-12, ties=[[1, 2], [0, 2]], likelihood=lik)
    np.testing.assert_allclose(after.f, direct.f, atol=1e-9)
    with pytest.raises(InvalidData, match="comparisons"):
        expected_information_gain(K4, PAIRS4, 1.0, (0, 2), state=state)  # the state has a tie more


def test_gate_criteria_use_the_three_outcomes_once_ties_are_data():
    X = np.linspace(0.0, 3.0, 6)[:, None]
    pairs = np.array([[5, 0], [4, 1], [3, 0]])
    ties = np.array([[1, 2]])
    model = GPPreferenceModel(1, GPPreferenceConfig(criterion="bald"))
    model.fit(X, pairs, ties=ties)
    bald = model.information_gain(X, pairs, (0, 5), ties=ties)
    two = GPPreferenceModel(1, GPPreferenceConfig(criterion="bald", ties="drop"))
    two.fit(X, pairs)
    assert 0.0 <= bald <= math.log(3.0)
    kl = model.information_gain(X, pairs, (2, 3), criterion="laplace-kl", ties=ties)
    assert kl > 0.0 and kl != model.information_gain(X, pairs, (2, 3), criterion="laplace-kl")


def test_bad_tie_input_is_refused():
    X = np.linspace(0.0, 1.0, 4)[:, None]
    with pytest.raises(InvalidPreference, match="ties row 0 .* outside"):
        _gp().fit(X, [[0, 1]], ties=[[0, 4]])
    with pytest.raises(InvalidPreference, match="ties must hold integer"):
        _gp().fit(X, [[0, 1]], ties=[[0.0, float("nan")]])
    with pytest.raises(InvalidPreference, match="ties row 0 .* itself"):
        _gp().fit(X, [[0, 1]], ties=[[2, 2]])
    with pytest.raises(ConfigError, match="tie_band"):
        _gp(tie_band=0.0)
    with pytest.raises(ConfigError, match="tie_band"):
        _gp(tie_band=float("nan"))
    with pytest.raises(ConfigError, match="logit"):
        _gp(likelihood="logit").fit(X, [[0, 1]], ties=[[2, 3]])
    with pytest.raises(ConfigError, match="likelihood"):
        _gp(likelihood="cauchit")
    with pytest.raises(pydantic.ValidationError, match="tie_band"):
        GPPreferenceConfig(tie_band=-0.5)
    with pytest.raises(pydantic.ValidationError, match="tie_band"):
        GPPreferenceConfig(tie_band=0)
    with pytest.raises(pydantic.ValidationError, match="ties"):
        GPPreferenceConfig(likelihood="logit")  # ties = "model" by default: the band needs the probit
    assert GPPreferenceConfig(likelihood="logit", ties="drop").likelihood == "logit"
    with pytest.raises(pydantic.ValidationError, match="tie_band"):
        SyntheticOracleConfig(tie_band=-1.0)


class _Task:
    def true_reward(self, rollout):
        return float(rollout)


def test_synthetic_oracle_answers_equal_inside_its_band_on_the_same_noise():
    strict = SyntheticOracle(_Task(), SyntheticOracleConfig(noise=1.0), seed=5)
    banded = SyntheticOracle(_Task(), SyntheticOracleConfig(noise=1.0, tie_band=0.8), seed=5)
    answers = {"strict": [], "banded": []}
    for q in range(300):
        query = Query(id=q, first=0.3, second=0.0, info_gain=None)
        np.testing.assert_array_equal(strict.noise_for(q), banded.noise_for(q))
        eps = strict.noise_for(q)
        diff = 0.3 + eps[0] - eps[1]
        answers["strict"].append(strict.ask(query))
        answers["banded"].append(banded.ask(query))
        assert answers["banded"][-1] == ("equal" if abs(diff) < 0.8 else answers["strict"][-1])
    assert "equal" not in answers["strict"]
    assert 0.2 < answers["banded"].count("equal") / 300 < 0.6
