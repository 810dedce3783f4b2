"""Growing Cholesky factors: block and one-row extensions against a full refactorisation."""

from __future__ import annotations

import numpy as np
import pytest

from prefgrasp_core.errors import InvalidData
from prefgrasp_core.gp.growing_cholesky import GrowingCholesky, extend_cholesky, solve_with_factor
from prefgrasp_core.gp.kernels import SquaredExponential


def _spd(n: int, seed: int = 0, noise: float = 0.1) -> np.ndarray:
    X = np.random.default_rng(seed).uniform(0.0, 3.0, size=(n, 3))
    return SquaredExponential(lengthscale=[1.0, 0.7, 2.0], variance=1.5)(X) + noise * np.eye(n)


@pytest.mark.parametrize("k", [1, 3, 17])
def test_block_extension_matches_a_full_factorisation(k):
    A = _spd(40 + k)
    n = 40
    L11 = np.linalg.cholesky(A[:n, :n])
    L, used = extend_cholesky(L11, A[:n, n:], A[n:, n:])
    assert used == 0.0
    np.testing.assert_allclose(L, np.linalg.cholesky(A), atol=1e-10, rtol=0)
    assert np.all(np.triu(L, 1) == 0.0)


def test_extension_from_nothing_is_a_factorisation():
    A = _spd(6)
    L, _ = extend_cholesky(np.zeros((0, 0)), np.zeros((0, 6)), A)
    np.testing.assert_allclose(L, np.linalg.cholesky(A), atol=1e-12, rtol=0)


def test_growing_factor_row_by_row_matches_and_outgrows_its_buffer():
    A = _spd(30, seed=3)
    g = GrowingCholesky(capacity=4)
    for i in range(30):
        g.extend(A[:i, i : i + 1], A[i : i + 1, i : i + 1])
    np.testing.assert_allclose(g.L, np.linalg.cholesky(A), atol=1e-10, rtol=0)
    b = np.random.default_rng(1).standard_normal(30)
    np.testing.assert_allclose(g.solve(b), np.linalg.solve(A, b), atol=1e-10, rtol=0)
    assert g.jitter == 0.0


def test_new_targets_are_solved_with_the_kept_factor():
    A = _spd(25, seed=2)
    L = np.linalg.cholesky(A)
    B = np.random.default_rng(4).standard_normal((25, 3))
    np.testing.assert_allclose(solve_with_factor(L, B), np.linalg.solve(A, B), atol=1e-10, rtol=0)


def test_a_schur_complement_that_is_not_positive_gets_jitter():
    A = _spd(10, noise=1e-3)
    n = 8
    L11 = np.linalg.cholesky(A[:n, :n])
    # a new point that duplicates point 0, its diagonal a hair short: the Schur complement is -1e-12
    A12 = A[:n, [0]]
    A22 = A[[0]][:, [0]] - 1e-12
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(A22 - A12.T @ np.linalg.solve(A[:n, :n], A12))
    L, used = extend_cholesky(L11, A12, A22)
    assert used > 0.0 and np.all(np.isfinite(L))
    full = np.block([[A[:n, :n], A12], [A12.T, A22 + used]])
    np.testing.assert_allclose(L @ L.T, full, atol=1e-10, rtol=0)


def test_inconsistent_blocks_are_refused():
    with pytest.raises(InvalidData, match="A12"):
        extend_cholesky(np.eye(3), np.zeros((2, 1)), np.eye(1))
    with pytest.raises(InvalidData, match="A12"):
        GrowingCholesky(np.eye(2)).extend(np.zeros((2, 2)), np.eye(1))
