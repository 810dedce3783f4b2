"""The additive SE kernel: the kernel conformance, its two processes, and its registration as ``additive-se``."""

import numpy as np
import pytest

import prefgrasp_kernels_additive.plugin as additive_plugin
from prefgrasp_core.errors import ConfigError
from prefgrasp_core.gp.kernels import SquaredExponential, Sum, kernel_from_spec
from prefgrasp_core.testing import isolated_registry
from prefgrasp_core.testing.kernel_checks import KernelChecks
from prefgrasp_kernels_additive import AdditiveSEConfig, additive_se, additive_se_kernel


class TestAdditiveSE(KernelChecks):
    def make_kernel(self):
        return additive_se_kernel(3, AdditiveSEConfig())


class TestAdditiveSEOnActiveDims(KernelChecks):
    def make_kernel(self):
        return kernel_from_spec(
            {"type": "additive-se", "active_dims": [2, 0], "short_variance": 0.8},
            3,
            registry=isolated_registry([additive_plugin]),
        )


def test_starts_with_distinct_lengthscales():
    k = additive_se(input_dim=2)
    assert isinstance(k, Sum) and k.n_params == 6
    assert np.all(k.k1.lengthscale * 5 < k.k2.lengthscale)


def test_is_the_sum_of_two_se_kernels():
    X = np.random.default_rng(0).normal(size=(7, 2))
    k = additive_se(input_dim=2, short_lengthscale=0.4, long_variance=0.7)
    short = SquaredExponential(lengthscale=0.4, variance=0.5, input_dim=2)
    long = SquaredExponential(lengthscale=3.0, variance=0.7, input_dim=2)
    np.testing.assert_array_equal(k(X), short(X) + long(X))


def test_needs_a_dimension():
    with pytest.raises(ConfigError, match="input_dim or active_dims"):
        additive_se()


def test_registered_as_additive_se_with_its_config():
    reg = isolated_registry([additive_plugin])
    entry = reg["kernels"].get("additive-se")
    assert entry.load() is additive_se_kernel and entry.config_model() is AdditiveSEConfig
    assert kernel_from_spec("additive-se", 4, registry=reg).n_params == 10
    with pytest.raises(ConfigError, match=r"kernel\.short_lengthscale: Input should be greater than 0"):
        kernel_from_spec({"type": "additive-se", "short_lengthscale": 0}, 2, registry=reg)
