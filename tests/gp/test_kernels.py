"""Kernels (Eq. 2.2 and compositions), kernels by registered name, and the shared GP numerics in ``linalg``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from prefgrasp_core.errors import ConfigError, InvalidData, ModelFittingError, PluginNotFound, PluginNotInstalled
from prefgrasp_core.gp.kernels import (
    Kernel,
    OptionKernel,
    Product,
    SquaredExponential,
    Sum,
    kernel_from_spec,
)
from prefgrasp_core.gp.linalg import (
    Standardizer,
    as_2d,
    check_finite_1d,
    check_finite_2d,
    cho_solve,
    cholesky_jitter,
    logdet_from_cholesky,
)
from prefgrasp_core.testing.kernel_checks import KernelChecks


def _kernels() -> dict[str, Kernel]:
    """Kernels on 3-D inputs whose column 0 holds an option index in {0, 1, 2}."""
    return {
        "se_ard": SquaredExponential(lengthscale=[0.7, 1.3, 2.0], variance=1.7),
        "se_iso": SquaredExponential(lengthscale=0.9, variance=0.6, ard=False),
        "se_active": SquaredExponential(lengthscale=[0.5, 1.5], variance=2.0, active_dims=[2, 1]),
        "sum": SquaredExponential(lengthscale=[0.7, 1.3, 2.0])
        + SquaredExponential(lengthscale=1.1, variance=0.4, ard=False),
        "product": SquaredExponential(lengthscale=[0.7, 1.3, 2.0], variance=1.5)
        * SquaredExponential(lengthscale=2.0, variance=0.8, active_dims=[1]),
        "option_se": OptionKernel(dim=0) * SquaredExponential(lengthscale=[0.6, 1.4], variance=1.2, active_dims=[1, 2]),
    }


def _inputs(n: int = 9, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    X[:, 0] = rng.integers(0, 3, size=n)
    return X


class TestBuiltinKernels(KernelChecks):
    """The interface's promises (:mod:`prefgrasp_core.testing.kernel_checks`) for every core kernel and composite."""

    @pytest.fixture(params=list(_kernels()))
    def kernel(self, request):
        return _kernels()[request.param]

    def make_inputs(self, n, seed):
        return _inputs(n, seed)


class TestRegisteredSE(KernelChecks):
    def make_kernel(self):
        return kernel_from_spec({"type": "se", "lengthscale": [0.7, 1.3, 2.0], "variance": 1.7}, 3)


class _BrokenGradient(SquaredExponential):
    def _evaluate(self, X, Y, eval_gradient):
        out = super()._evaluate(X, Y, eval_gradient)
        if eval_gradient:
            out[1][:, :, 1] *= 1.01
        return out


def test_kernel_checks_catch_a_wrong_gradient():
    checks = KernelChecks()
    with pytest.raises(AssertionError, match="lengthscale_0"):
        checks.test_gradient_matches_central_finite_differences(_BrokenGradient(lengthscale=[1.0, 2.0, 0.5]))


def test_se_matches_closed_form():
    X = np.array([[0.0, 1.0], [1.0, -1.0]])
    Y = np.array([[0.5, 0.0]])
    k = SquaredExponential(lengthscale=[2.0, 0.5], variance=3.0)
    expected = [
        3.0 * np.exp(-0.5 * ((0.5 / 2.0) ** 2 + (1.0 / 0.5) ** 2)),
        3.0 * np.exp(-0.5 * ((0.5 / 2.0) ** 2 + (1.0 / 0.5) ** 2)),
    ]
    np.testing.assert_allclose(k(X, Y)[:, 0], expected, rtol=1e-14)
    np.testing.assert_allclose(k.theta, np.log([3.0, 2.0, 0.5]))
    assert k.hyperparameter_names == ["variance", "lengthscale_0", "lengthscale_1"]


def test_active_dims_equals_kernel_on_sliced_columns():
    X, Y = _inputs(seed=4), _inputs(n=5, seed=5)
    restricted = SquaredExponential(lengthscale=[0.5, 1.5], active_dims=[2, 1])
    plain = SquaredExponential(lengthscale=[0.5, 1.5])
    np.testing.assert_array_equal(restricted(X, Y), plain(X[:, [2, 1]], Y[:, [2, 1]]))
    with pytest.raises(InvalidData, match="active_dims"):
        restricted(X[:, :2])


def test_sum_and_product_combine_elementwise_and_concatenate_theta():
    k1 = SquaredExponential(lengthscale=[0.7, 1.3, 2.0])
    k2 = SquaredExponential(lengthscale=1.1, variance=0.4, ard=False)
    X = _inputs(seed=6)
    s, p = k1 + k2, k1 * k2
    assert isinstance(s, Sum) and isinstance(p, Product)
    np.testing.assert_allclose(s(X), k1(X) + k2(X), rtol=1e-14)
    np.testing.assert_allclose(p(X), k1(X) * k2(X), rtol=1e-14)
    np.testing.assert_array_equal(s.theta, np.concatenate([k1.theta, k2.theta]))
    assert s.n_params == 6 and s.bounds.shape == (6, 2)
    s.theta = np.zeros(6)
    np.testing.assert_array_equal(s.k2.theta, [0.0, 0.0])


def test_option_kernel_is_indicator_of_rounded_option():
    X = np.array([[0.0, 5.0], [1.0, 5.0], [0.9999, -2.0], [2.0, 0.0]])
    K = OptionKernel(dim=0)(X)
    expected = np.array([[1, 0, 0, 0], [0, 1, 1, 0], [0, 1, 1, 0], [0, 0, 0, 1]], dtype=float)
    np.testing.assert_array_equal(K, expected)
    assert OptionKernel().n_params == 0 and OptionKernel().bounds.shape == (0, 2)
    # independent options: the product kernel is zero across options
    k = OptionKernel(dim=0) * SquaredExponential(lengthscale=1.0, ard=False, active_dims=[1])
    assert k(X)[0, 1] == 0.0 and k(X)[1, 2] > 0.0


def test_theta_is_a_copy_and_clone_leaves_original_untouched():
    k = SquaredExponential(lengthscale=[1.0, 2.0], variance=0.5)
    theta = k.theta
    theta[:] = 9.0
    np.testing.assert_allclose(k.theta, np.log([0.5, 1.0, 2.0]))
    clone = k.clone_with_theta(np.log([2.0, 3.0, 4.0]))
    np.testing.assert_allclose(clone.lengthscale, [3.0, 4.0])
    assert clone.variance == pytest.approx(2.0)
    np.testing.assert_allclose(k.lengthscale, [1.0, 2.0])
    with pytest.raises(InvalidData):
        k.theta = [0.0, 0.0]
    with pytest.raises(InvalidData):
        k.theta = [0.0, np.nan, 0.0]


def test_bounds_are_log_of_natural_bounds():
    k = SquaredExponential(lengthscale=[1.0, 2.0], lengthscale_bounds=(0.1, 10.0), variance_bounds=(0.5, 5.0))
    np.testing.assert_allclose(k.bounds, np.log([[0.5, 5.0], [0.1, 10.0], [0.1, 10.0]]))
    per_dim = SquaredExponential(lengthscale=[1.0, 2.0], lengthscale_bounds=[[0.1, 10.0], [1.0, 3.0]])
    np.testing.assert_allclose(per_dim.bounds[2], np.log([1.0, 3.0]))


def test_invalid_kernel_configurations_are_refused():
    with pytest.raises(ConfigError, match="input_dim"):
        SquaredExponential(lengthscale=1.0)  # ARD with scalar lengthscale and unknown dimension
    with pytest.raises(ConfigError, match="outside its bounds"):
        SquaredExponential(lengthscale=[1e3, 1.0])
    with pytest.raises(ConfigError):
        SquaredExponential(lengthscale=[1.0, -1.0])
    with pytest.raises(ConfigError, match="inconsistent"):
        SquaredExponential(lengthscale=[1.0, 1.0], input_dim=3)
    k = SquaredExponential(lengthscale=1.0, input_dim=2)
    assert k.n_params == 3
    with pytest.raises(InvalidData, match="2 input dimension"):
        k(np.zeros((3, 3)))
    with pytest.raises(InvalidData, match="eval_gradient"):
        k(np.zeros((3, 2)), np.zeros((2, 2)), eval_gradient=True)
    with pytest.raises(InvalidData, match="NaN"):
        k(np.array([[0.0, np.nan]]))


def test_kernel_from_spec():
    assert kernel_from_spec("se", 4).n_params == 5
    iso = kernel_from_spec({"type": "se", "ard": False}, 4)
    assert iso.n_params == 2 and iso.input_dim == 4  # dimension recorded, so a wrong width is refused
    with pytest.raises(InvalidData):
        iso(np.zeros((2, 3)))
    k = kernel_from_spec({"type": "se", "lengthscale": 0.5, "variance_bounds": [0.1, 10]}, 2)
    np.testing.assert_allclose(k.lengthscale, [0.5, 0.5])
    np.testing.assert_allclose(k.bounds[0], np.log([0.1, 10]))
    restored = kernel_from_spec(_kernels()["option_se"].to_dict(), 3)
    assert isinstance(restored, Product)
    with pytest.raises(PluginNotFound, match=r"kernel\.type: no kernel named 'matern'.*Installed kernels: .*se"):
        kernel_from_spec("matern", 2)
    with pytest.raises(ConfigError, match=r"kernel\.lenghtscale: Extra inputs"):
        kernel_from_spec({"type": "se", "lenghtscale": 1.0}, 2)
    with pytest.raises(ConfigError, match=r"kernel\.variance: Input should be greater than 0"):
        kernel_from_spec({"type": "se", "variance": -1.0}, 2)


def test_registered_se_is_the_default_se(prefgrasp_registry):
    """The core registers ``se``; built from its config defaults it is the thesis's ARD SE with unit settings."""
    assert prefgrasp_registry["kernels"].get("se").distribution == "prefgrasp-core"
    built = kernel_from_spec("se", 3, registry=prefgrasp_registry)
    assert built.to_dict() == SquaredExponential(lengthscale=1.0, variance=1.0, input_dim=3).to_dict()


def test_additive_kernel_needs_its_plugin(monkeypatch):
    """``additive-se`` is supplied by the prefgrasp-kernels-additive plugin: without it the error names its install."""
    from prefgrasp_core import plugins

    monkeypatch.setenv("PREFGRASP_DISABLE_PLUGINS", "additive")
    plugins.reset()
    try:
        with pytest.raises(
            PluginNotInstalled,
            match=r"kernel\.type: kernel 'additive-se' is provided by "
            r"prefgrasp-kernels-additive.*pip install",
        ):
            kernel_from_spec("additive-se", 2)
    finally:
        monkeypatch.delenv("PREFGRASP_DISABLE_PLUGINS")
        plugins.reset()
    assert kernel_from_spec("additive-se", 2).n_params == 6  # installed (requirements-dev): the plugin's kernel


# ---- shared numerics (linalg) ---------------------------------------------------------------


def test_cholesky_jitter_solve_and_logdet():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(6, 6))
    A = A @ A.T + 0.1 * np.eye(6)
    L, used = cholesky_jitter(A)
    assert used == 0.0
    B = rng.normal(size=(6, 2))
    np.testing.assert_allclose(A @ cho_solve(L, B), B, atol=1e-10)
    assert logdet_from_cholesky(L) == pytest.approx(np.linalg.slogdet(A)[1], rel=1e-12)


def test_cholesky_jitter_rescues_singular_and_reports_failure():
    singular = np.ones((4, 4))  # rank one, PSD
    L, used = cholesky_jitter(singular, jitter=1e-10)
    assert used > 0.0
    np.testing.assert_allclose(L @ L.T, singular + used * np.eye(4), atol=1e-12)
    indefinite = np.diag([1.0, -1.0])
    with pytest.raises(ModelFittingError, match="2x2"):
        cholesky_jitter(indefinite, max_tries=3)


def test_input_checks_name_the_argument():
    with pytest.raises(InvalidData, match="Xtrain"):
        check_finite_2d(np.array([[1.0, np.inf]]), "Xtrain")
    with pytest.raises(InvalidData, match="as_2d"):
        check_finite_2d(np.arange(3.0), "X")
    with pytest.raises(InvalidData, match="at least 1 row"):
        check_finite_2d(np.zeros((0, 2)), "X")
    assert as_2d(np.arange(3.0)).shape == (3, 1)
    with pytest.raises(InvalidData, match="yvals"):
        check_finite_1d([1.0, np.nan], "yvals")
    with pytest.raises(InvalidData, match="expected"):
        check_finite_1d([1.0, 2.0], "y", length=3)
    assert check_finite_1d([1, 2], "y").dtype == np.float64


def test_standardizer_round_trip_and_constant_columns():
    X = np.array([[1.0, 5.0], [3.0, 5.0], [5.0, 5.0]])
    s = Standardizer().fit(X)
    Z = s.transform(X)
    np.testing.assert_allclose(Z[:, 0].mean(), 0.0, atol=1e-15)
    np.testing.assert_allclose(Z[:, 0].std(), 1.0)
    np.testing.assert_array_equal(Z[:, 1], 0.0)  # constant column: centred, scale 1
    np.testing.assert_allclose(s.inverse_transform(Z), X)
    s2 = Standardizer.from_dict(json.loads(json.dumps(s.to_dict())))
    np.testing.assert_array_equal(s2.transform(X), Z)
    with pytest.raises(InvalidData, match="not fitted"):
        Standardizer().transform(X)
