"""Conformance checks of a GP kernel (:class:`prefgrasp_core.gp.kernels.Kernel`), for kernels a plugin registers
with ``prefgrasp_register_kernels``::

    from prefgrasp_core.testing.kernel_checks import KernelChecks

    class TestMyKernel(KernelChecks):
        def make_kernel(self):
            return my_kernel(input_dim=3, config=MyKernelConfig())

What the interface promises and is checked here: the training covariance is symmetric positive semi-definite,
``diag`` equals its diagonal, ``k(X, X)`` equals ``k(X)``, ``theta`` (log space), ``bounds`` and
``hyperparameter_names`` agree in length and the initial ``theta`` lies within ``bounds``, the analytic gradient
``dK/dtheta`` (and its contraction ``_gradient_dot`` that evidence gradients use) matches central finite
differences, ``clone_with_theta`` leaves the original untouched, and the ``to_dict`` / ``Kernel.from_dict`` JSON
round trip reproduces ``K`` bit for bit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ..gp.kernels import Kernel
from .conformance import ConformanceBase

__all__ = ["KernelChecks"]


class KernelChecks(ConformanceBase):
    """Needs ``make_kernel()`` (or a ``kernel`` fixture). Inputs: ``make_inputs(n, seed)`` (default: standard normal
    with ``input_dim`` columns). Tolerances: ``gradient_rtol``, ``gradient_atol``, ``psd_tol``."""

    input_dim = 3
    gradient_step = 1e-6
    gradient_rtol = 1e-6
    gradient_atol = 1e-8
    psd_tol = 1e-10

    def make_kernel(self) -> Kernel:
        raise NotImplementedError

    def make_inputs(self, n: int, seed: int) -> np.ndarray:
        return np.random.default_rng(seed).normal(size=(n, self.input_dim))

    @pytest.fixture
    def kernel(self) -> Kernel:
        return self.make_kernel()

    def test_is_a_kernel_with_consistent_hyperparameters(self, kernel):
        assert isinstance(kernel, Kernel)
        theta, bounds = kernel.theta, kernel.bounds
        assert theta.shape == (kernel.n_params,) and bounds.shape == (kernel.n_params, 2)
        assert len(kernel.hyperparameter_names) == kernel.n_params
        assert np.all(np.isfinite(theta)) and np.all(bounds[:, 0] <= bounds[:, 1])
        assert np.all(theta >= bounds[:, 0] - 1e-9) and np.all(theta <= bounds[:, 1] + 1e-9)

    def test_gram_is_symmetric_positive_semidefinite(self, kernel):
        K = kernel(self.make_inputs(30, 1))
        assert K.shape == (30, 30) and np.all(np.isfinite(K))
        np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(K).min() >= -self.psd_tol

    def test_diag_equals_the_diagonal_of_the_gram(self, kernel):
        X = self.make_inputs(30, 1)
        np.testing.assert_allclose(kernel.diag(X), np.diag(kernel(X)), rtol=1e-14)

    def test_cross_covariance(self, kernel):
        X, Y = self.make_inputs(9, 2), self.make_inputs(4, 3)
        assert kernel(X, Y).shape == (9, 4)
        np.testing.assert_allclose(kernel(X, X), kernel(X), rtol=1e-14, atol=1e-300)
        np.testing.assert_allclose(kernel(X, Y), kernel(Y, X).T, rtol=1e-14, atol=1e-300)

    def test_gradient_matches_central_finite_differences(self, kernel):
        X = self.make_inputs(9, 0)
        K, dK = kernel(X, eval_gradient=True)
        theta = kernel.theta
        assert dK.shape == (X.shape[0], X.shape[0], theta.size)
        np.testing.assert_array_equal(K, kernel(X))
        h = self.gradient_step
        for p in range(theta.size):
            step = np.zeros_like(theta)
            step[p] = h
            numeric = (kernel.clone_with_theta(theta + step)(X) - kernel.clone_with_theta(theta - step)(X)) / (2 * h)
            np.testing.assert_allclose(
                dK[:, :, p],
                numeric,
                rtol=self.gradient_rtol,
                atol=self.gradient_atol,
                err_msg=kernel.hyperparameter_names[p],
            )

    def test_gradient_contraction_matches_the_gradient_tensor(self, kernel):
        X = self.make_inputs(9, 4)
        _, dK = kernel(X, eval_gradient=True)
        G = np.random.default_rng(5).normal(size=(9, 9))
        expected = np.tensordot(G, dK, axes=([0, 1], [0, 1]))
        np.testing.assert_allclose(kernel._gradient_dot(X, G), expected, rtol=1e-10, atol=1e-12)

    def test_clone_with_theta_leaves_the_original(self, kernel):
        theta = kernel.theta
        clone = kernel.clone_with_theta(theta + 0.1)
        np.testing.assert_array_equal(kernel.theta, theta)
        np.testing.assert_allclose(clone.theta, theta + 0.1)

    def test_json_round_trip_reproduces_K_exactly(self, kernel):
        kernel.theta = kernel.theta + 0.123  # non-trivial values
        X, Y = self.make_inputs(9, 2), self.make_inputs(4, 3)
        rebuilt = Kernel.from_dict(json.loads(json.dumps(kernel.to_dict())))
        assert type(rebuilt) is type(kernel)
        np.testing.assert_array_equal(rebuilt(X, Y), kernel(X, Y))
        np.testing.assert_array_equal(rebuilt.theta, kernel.theta)
        np.testing.assert_allclose(rebuilt.bounds, kernel.bounds, rtol=1e-12)
