"""GP regression (Eq. 2.4, 2.6, 3.1, 3.2): closed forms, evidence gradients, fitting, persistence."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.optimize
from scipy.stats import multivariate_normal

from prefgrasp_core.components.reward_models import GPRegressionConfig
from prefgrasp_core.errors import InvalidData, ModelFittingError
from prefgrasp_core.gp.kernels import OptionKernel, SquaredExponential
from prefgrasp_core.gp.regression import GPRegression
from prefgrasp_kernels_additive import additive_se


def _gp(kernel=None, **settings) -> GPRegression:
    """A GPRegression with the parameter-model config's settings (the numerics layer has no defaults for them)."""
    config = GPRegressionConfig()
    base = dict(
        noise_variance=config.noise_variance, n_restarts=config.n_restarts, center_y=config.prior_mean == "data"
    )
    return GPRegression(kernel=kernel, **{**base, **settings})


def test_settings_are_keyword_only_and_required():
    with pytest.raises(TypeError):
        GPRegression(SquaredExponential(1.0, 1.0, input_dim=1), noise_variance=0.1, n_restarts=0)  # kernel by position
    with pytest.raises(TypeError):
        GPRegression(kernel=None)  # noise_variance, n_restarts and center_y come from the config model
    with pytest.raises(TypeError):
        GPRegression(kernel=None, noise_variance=0.1, n_restarts=0)


def _sine_data(n=40, noise_std=0.1, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 10.0, size=(n, 1))
    y = np.sin(X[:, 0]) + noise_std * rng.normal(size=n)
    return X, y


def _se_matrix(A, B, lengthscale, variance):
    d2 = ((A[:, None, :] - B[None, :, :]) / lengthscale) ** 2
    return variance * np.exp(-0.5 * d2.sum(axis=2))


def test_prediction_equals_closed_form_raw_units():
    X = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, -1.0], [0.5, 2.0]])
    y = np.array([0.3, -0.2, 1.1, 0.7])
    Xs = np.array([[0.2, 0.1], [3.0, 3.0]])
    ls, var, noise = np.array([0.8, 1.5]), 1.3, 0.05
    gp = _gp(
        SquaredExponential(lengthscale=ls, variance=var),
        noise_variance=noise,
        optimize=False,
        normalize_y=False,
        standardize_x=False,
    ).fit(X, y)
    Ky = _se_matrix(X, X, ls, var) + noise * np.eye(4)
    kappa = _se_matrix(X, Xs, ls, var)
    mean_expected = kappa.T @ np.linalg.solve(Ky, y)  # Eq. 3.2a
    cov_expected = _se_matrix(Xs, Xs, ls, var) - kappa.T @ np.linalg.solve(Ky, kappa)  # Eq. 3.2b
    mean, v = gp.predict(Xs)
    np.testing.assert_allclose(mean, mean_expected, rtol=1e-10)
    np.testing.assert_allclose(v, np.diag(cov_expected), rtol=1e-10)
    _, cov = gp.predict(Xs, return_cov=True)
    np.testing.assert_allclose(cov, cov_expected, rtol=1e-10, atol=1e-14)


def test_prediction_equals_closed_form_with_normalisation():
    rng = np.random.default_rng(1)
    X = rng.normal(loc=5.0, scale=[2.0, 0.3], size=(6, 2))
    y = 10.0 + 3.0 * rng.normal(size=6)
    Xs = rng.normal(loc=5.0, size=(3, 2))
    ls, var, noise = np.array([0.9, 1.2]), 0.8, 0.1
    gp = _gp(SquaredExponential(lengthscale=ls, variance=var), noise_variance=noise, optimize=False).fit(X, y)
    mu, sd = X.mean(axis=0), X.std(axis=0)
    Z, Zs = (X - mu) / sd, (Xs - mu) / sd
    t = (y - y.mean()) / y.std()
    Ky = _se_matrix(Z, Z, ls, var) + noise * np.eye(6)
    kappa = _se_matrix(Z, Zs, ls, var)
    mean, v = gp.predict(Xs)
    np.testing.assert_allclose(mean, kappa.T @ np.linalg.solve(Ky, t) * y.std() + y.mean(), rtol=1e-10)
    np.testing.assert_allclose(v, (var - np.einsum("ij,ij->j", kappa, np.linalg.solve(Ky, kappa))) * y.var(), rtol=1e-9)


def test_zero_prior_mean_scales_by_the_rms_and_reverts_to_zero_far_away():
    rng = np.random.default_rng(1)
    X = rng.normal(loc=5.0, scale=[2.0, 0.3], size=(6, 2))
    y = 10.0 + 3.0 * rng.normal(size=6)
    Xs = np.vstack([rng.normal(loc=5.0, size=(3, 2)), [[1e3, 1e3]]])
    ls, var, noise = np.array([0.9, 1.2]), 0.8, 0.1
    kernel = SquaredExponential(lengthscale=ls, variance=var)
    gp = _gp(kernel, noise_variance=noise, optimize=False, center_y=False).fit(X, y)
    mu, sd = X.mean(axis=0), X.std(axis=0)
    Z, Zs = (X - mu) / sd, (Xs - mu) / sd
    rms = np.sqrt(np.mean(y**2))
    Ky = _se_matrix(Z, Z, ls, var) + noise * np.eye(6)
    kappa = _se_matrix(Z, Zs, ls, var)
    mean, v = gp.predict(Xs)
    np.testing.assert_allclose(mean, kappa.T @ np.linalg.solve(Ky, y / rms) * rms, rtol=1e-10)  # Eq. 3.2a, no offset
    np.testing.assert_allclose(v, (var - np.einsum("ij,ij->j", kappa, np.linalg.solve(Ky, kappa))) * rms**2, rtol=1e-9)
    assert mean[-1] == 0.0  # far from the data: the prior mean of Eq. 3.1
    centred = _gp(kernel, noise_variance=noise, optimize=False).fit(X, y)
    assert centred.predict(Xs[-1:])[0][0] == pytest.approx(y.mean())  # the default falls back to the mean target
    restored = GPRegression.from_dict(json.loads(json.dumps(gp.to_dict())))
    np.testing.assert_array_equal(restored.predict(Xs)[0], mean)


def test_log_marginal_likelihood_equals_gaussian_log_density():
    X, y = _sine_data(n=12)
    gp = _gp(SquaredExponential(lengthscale=0.7, variance=1.1, ard=False), noise_variance=0.2, optimize=False).fit(X, y)
    Z = (X - X.mean()) / X.std()
    t = (y - y.mean()) / y.std()
    cov = _se_matrix(Z, Z, 0.7, 1.1) + 0.2 * np.eye(12)
    assert gp.log_marginal_likelihood() == pytest.approx(multivariate_normal(np.zeros(12), cov).logpdf(t), rel=1e-10)
    assert gp.fit_info_["lml"] == pytest.approx(gp.log_marginal_likelihood(), rel=1e-12)


@pytest.mark.parametrize(
    "kernel",
    [
        SquaredExponential(lengthscale=[0.7, 1.9], variance=1.2),
        additive_se(input_dim=2),
        OptionKernel(dim=0) * SquaredExponential(lengthscale=0.8, ard=False, active_dims=[1]),
    ],
    ids=["se_ard", "additive", "option_se"],
)
def test_lml_gradient_matches_finite_differences(kernel):
    rng = np.random.default_rng(2)
    X = rng.normal(size=(15, 2))
    X[:, 0] = rng.integers(0, 2, size=15)
    y = np.sin(2 * X[:, 1]) + X[:, 0] + 0.1 * rng.normal(size=15)
    gp = _gp(kernel, noise_variance=0.3, optimize=False, standardize_x=False).fit(X, y)
    theta = gp.theta_ + 0.1
    _, grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
    h = 1e-6
    numeric = np.array(
        [
            (gp.log_marginal_likelihood(theta + h * e) - gp.log_marginal_likelihood(theta - h * e)) / (2 * h)
            for e in np.eye(theta.size)
        ]
    )
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-7)


def test_fit_recovers_noise_and_function_of_noisy_sine():
    noise_std = 0.1
    X, y = _sine_data(n=40, noise_std=noise_std)
    gp = _gp().fit(X, y, rng=np.random.default_rng(0))
    noise_y_units = gp.noise_variance_ * gp.y_std_**2
    assert noise_std**2 / 3 < noise_y_units < noise_std**2 * 3
    lengthscale_x_units = gp.kernel_.lengthscale[0] * gp.x_scaler_.scale_[0]
    assert 0.5 < lengthscale_x_units < 3.0  # sin varies on a scale of ~1-2 input units
    grid = np.linspace(0.5, 9.5, 50)[:, None]
    mean, var = gp.predict(grid)
    assert np.sqrt(np.mean((mean - np.sin(grid[:, 0])) ** 2)) < 0.1
    assert np.all(var >= 0) and np.all(var < 0.05)
    assert gp.fit_info_["lml"] > _gp(optimize=False).fit(X, y).fit_info_["lml"]


def test_seeded_restarts_give_identical_fits():
    X, y = _sine_data(n=25, seed=3)
    a = _gp(n_restarts=3).fit(X, y, rng=np.random.default_rng(11))
    b = _gp(n_restarts=3).fit(X, y, rng=np.random.default_rng(11))
    np.testing.assert_array_equal(a.theta_, b.theta_)
    grid = np.linspace(0, 10, 7)[:, None]
    np.testing.assert_array_equal(a.predict(grid)[0], b.predict(grid)[0])
    assert a.fit_info_["restarts"] == 3
    no_restarts = _gp().fit(X, y)
    assert no_restarts.fit_info_["restarts"] == 0
    assert a.fit_info_["lml"] >= no_restarts.fit_info_["lml"] - 1e-9


def test_refit_warm_starts_from_previous_hyperparameters():
    X, y = _sine_data(n=25, seed=4)
    gp = _gp().fit(X, y)
    fitted = gp.theta_
    start = SquaredExponential(lengthscale=1.0, variance=1.0, input_dim=1).theta
    assert not np.allclose(fitted, np.append(start, np.log(0.1)))
    gp.optimize = False
    gp.fit(X[:20], y[:20])
    np.testing.assert_array_equal(gp.theta_, fitted)
    assert gp.n_train == 20


def test_invalid_data_is_refused():
    gp = _gp()
    X, y = _sine_data(n=5)
    with pytest.raises(InvalidData, match="X"):
        gp.fit(np.vstack([X[:4], [[np.nan]]]), y)
    with pytest.raises(InvalidData, match="y"):
        gp.fit(X, np.append(y[:4], np.inf))
    with pytest.raises(InvalidData, match="at least 1 row"):
        gp.fit(np.zeros((0, 1)), np.zeros(0))
    with pytest.raises(InvalidData, match="expected"):
        gp.fit(X, y[:3])
    with pytest.raises(InvalidData, match="2-D"):
        gp.fit(X[:, 0], y)
    gp.fit(X, y)
    with pytest.raises(InvalidData, match="columns"):
        gp.predict(np.zeros((2, 2)))
    with pytest.raises(InvalidData):
        gp.predict(np.array([[np.nan]]))


def test_single_point_is_allowed_without_optimisation():
    gp = _gp().fit(np.array([[1.0, 2.0]]), np.array([0.7]))
    assert gp.n_train == 1 and gp.fit_info_["n_iter"] == 0
    mean, var = gp.predict(np.array([[1.0, 2.0], [50.0, 50.0]]))
    assert np.all(np.isfinite(mean)) and np.all(var >= 0)
    assert mean[0] == pytest.approx(0.7)


def test_failed_optimisation_falls_back_to_start(monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("simulated optimiser failure")

    monkeypatch.setattr(scipy.optimize, "minimize", broken)
    X, y = _sine_data(n=10)
    gp = _gp(SquaredExponential(lengthscale=1.0, variance=1.0, input_dim=1), noise_variance=0.2)
    gp.fit(X, y, rng=np.random.default_rng(0))
    assert "failed" in gp.fit_info_["warning"] and gp.fit_info_["converged"] is False
    np.testing.assert_allclose(gp.theta_, [0.0, 0.0, np.log(0.2)])
    mean, var = gp.predict(X)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(var))


def test_json_round_trip_gives_identical_predictions():
    X, y = _sine_data(n=20, seed=5)
    gp = _gp(additive_se(input_dim=1)).fit(X, y, rng=np.random.default_rng(1))
    restored = GPRegression.from_dict(json.loads(json.dumps(gp.to_dict())))
    grid = np.linspace(-1, 11, 9)[:, None]
    for a, b in zip(gp.predict(grid, return_cov=True), restored.predict(grid, return_cov=True)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(gp.theta_, restored.theta_)
    unfitted = GPRegression.from_dict(json.loads(json.dumps(_gp().to_dict())))
    assert not unfitted.is_fitted


def test_predict_before_fit_returns_prior():
    mean, var = _gp(SquaredExponential(lengthscale=1.0, variance=2.5, input_dim=2)).predict(np.zeros((3, 2)))
    np.testing.assert_array_equal(mean, 0.0)
    np.testing.assert_allclose(var, 2.5)
    mean, cov = _gp().predict(np.array([[0.0], [1.0]]), return_cov=True)
    np.testing.assert_allclose(cov, [[1.0, np.exp(-0.5)], [np.exp(-0.5), 1.0]])
    with pytest.raises(ModelFittingError, match="fit"):
        _gp().log_marginal_likelihood()


def test_variance_is_latent_and_reverts_to_prior_far_away():
    X, y = _sine_data(n=20)
    kernel = SquaredExponential(lengthscale=1.0, variance=1.0, input_dim=1)
    gp = _gp(kernel, noise_variance=0.5, optimize=False).fit(X, y)
    _, var = gp.predict(np.array([[1e3]]))
    assert var[0] == pytest.approx(1.0 * gp.y_std_**2, rel=1e-9)  # prior variance, no noise term


def test_option_kernel_keeps_options_independent():
    X = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]])
    y = np.array([5.0, 6.0, 7.0])
    kernel = OptionKernel(dim=0) * SquaredExponential(lengthscale=1.0, ard=False, active_dims=[1])
    gp = _gp(kernel, optimize=False, normalize_y=False, standardize_x=False).fit(X, y)
    mean, var = gp.predict(np.array([[0.0, 1.0], [1.0, 1.0]]))
    assert mean[0] > 4.0
    assert mean[1] == 0.0 and var[1] == pytest.approx(1.0)  # untouched option stays at its prior


def test_parameter_model_config_chooses_the_prior_mean():
    from pydantic import ValidationError

    from prefgrasp_core.components.reward_models import GPRegressionModel

    X, y = _sine_data(n=10)
    far = np.array([[1e3]])
    for prior_mean, expected in (("data", y.mean() + 5.0), ("zero", 0.0)):
        model = GPRegressionModel(1, GPRegressionConfig(prior_mean=prior_mean))
        model.fit(X, y + 5.0, rng=np.random.default_rng(0))
        assert model.predict(far)[0][0] == pytest.approx(expected)
    with pytest.raises(ValidationError, match="prior_mean"):
        GPRegressionConfig(prior_mean="mean")


def test_lean_evidence_gradient_equals_the_tensor_gradient():
    """The incremental path's evidence gradient (kernel contractions, potri inverse) is the same as the
    (n, n, P)-tensor gradient, and both match finite differences."""
    rng = np.random.default_rng(5)
    X = rng.uniform(0, 3, size=(40, 3))
    y = np.sin(X[:, 0]) + 0.1 * rng.standard_normal(40)
    gp = GPRegression(kernel=SquaredExponential(input_dim=3), noise_variance=0.1, n_restarts=0, center_y=True)
    gp.fit(X, y)
    theta = gp.theta_ + 0.1
    value, grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
    gp.lean_evidence = True
    lean_value, lean_grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
    assert lean_value == value
    np.testing.assert_allclose(lean_grad, grad, rtol=1e-9, atol=1e-9)
    eps = 1e-6
    fd = [
        (gp.log_marginal_likelihood(theta + eps * e) - gp.log_marginal_likelihood(theta - eps * e)) / (2 * eps)
        for e in np.eye(theta.size)
    ]
    np.testing.assert_allclose(lean_grad, fd, rtol=1e-5, atol=1e-6)


def test_a_fit_without_optimising_keeps_hyperparameters_and_input_scaling():
    X, y = _sine_data(n=30)
    gp = _gp().fit(X, y)
    theta, scaler = gp.theta_.copy(), gp.x_scaler_
    X2 = np.vstack([X, X[:5] + 20.0])  # new points far away: refitting the scaling would move it
    gp.fit(X2, np.append(y, np.zeros(5)), optimize=False)
    assert np.array_equal(gp.theta_, theta)
    assert gp.x_scaler_ is scaler
    assert gp.fit_info_["skipped"] == "kept"
    assert gp.fit_info_["lml"] == pytest.approx(gp.log_marginal_likelihood(), rel=1e-10)


def test_a_grown_factor_predicts_as_a_refactorised_one():
    X, y = _sine_data(n=60, seed=4)
    grown, fresh = _gp(), _gp()
    grown.grow_factor = True
    grown.fit(X[:40], y[:40])
    fresh.fit(X[:40], y[:40])
    for n in (45, 60):  # two extensions in a row: the second grows the first's buffer
        targets = y[:n] + 0.1  # the targets change between fits, as a reward model's predictions do
        grown.fit(X[:n], targets, optimize=False)
        fresh.fit(X[:n], targets, optimize=False)
        assert grown._growing is not None and fresh._growing is None
        np.testing.assert_allclose(grown._L, fresh._L, atol=1e-10)
        Xq = np.linspace(0, 10, 7)[:, None]
        for a, b in zip(grown.predict(Xq), fresh.predict(Xq)):
            np.testing.assert_allclose(a, b, atol=1e-9)
    grown.fit(X, y)  # optimising refactorises
    assert grown._growing is None


def test_hyperparameters_from_an_evenly_spread_subset_then_a_factor_on_all_points():
    X, y = _sine_data(n=80, seed=5)
    gp = _gp()
    gp.max_evidence_points = 20
    gp.fit(X, y)
    assert gp.fit_info_["evidence_points"] == 20
    assert gp.n_train == 80 and gp._L.shape == (80, 80)
    assert gp.fit_info_["lml"] == pytest.approx(gp.log_marginal_likelihood(), rel=1e-10)  # of all points
    rows = np.unique(np.linspace(0, 79, 20).round().astype(int))
    on_subset = _gp().fit(X, y)
    on_subset._Z, on_subset._t = on_subset._Z[rows], on_subset._t[rows]  # the subset's evidence, all-point scaling
    assert gp.fit_info_["theta"] == pytest.approx(_optimum_of(on_subset), abs=1e-4)
    full = _gp().fit(X, y)
    assert abs(gp.theta_ - full.theta_).max() < 1.5  # close to the hyperparameters of all points, not equal


def _optimum_of(gp: GPRegression) -> list[float]:
    """The optimum that ``gp``'s own evidence (its current ``_Z``, ``_t``) has from its current hyperparameters."""
    start = _gp().fit(gp.X_train_, gp.y_train_, optimize=False).theta_  # the capped fit's start: the defaults
    theta, _ = gp._optimize_on_all(start, gp._theta_bounds(), None)
    return list(theta)
