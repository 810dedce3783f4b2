"""Tests of the upper-level policy's exploration schedules (Eq. 3.9-3.11; beta = "thesis" and "local")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prefgrasp_core.components.upper import GPUCB, GPUCBConfig, local_counts, local_ucb_beta, ucb_beta
from prefgrasp_core.interfaces import LocalContext
from prefgrasp_core.testing import UpperPolicyChecks


class TestLocalGPUCB(UpperPolicyChecks):
    def make_upper(self):
        return GPUCB(GPUCBConfig(samples=3, beta="local"))


def _flat_predict(k, S, W):
    """Every option and context predicted equally good and equally uncertain: only beta decides."""
    return np.zeros(len(S)), np.ones(len(S))


def _sample(k, S, m, rng):
    return np.zeros((len(S), 2))


def _cands(s: float) -> dict[int, list[LocalContext]]:
    return {0: [LocalContext(s=np.array([s]))], 1: [LocalContext(s=np.array([s]))]}


def test_local_counts_closed_form():
    H = np.array([[0.0], [2.0], [4.0]])  # standard deviation sqrt(8/3)
    ks = np.array([0, 0, 1])
    h = 0.5 * math.sqrt(8.0 / 3.0)
    counts = local_counts(np.array([[1.0]]), H, ks, [0, 1], bandwidth=0.5, prior_count=0.5)
    kern = lambda x: math.exp(-0.5 * (x / h) ** 2)  # noqa: E731
    assert counts[0][0] == pytest.approx(0.5 + kern(1.0) + kern(1.0))
    assert counts[1][0] == pytest.approx(0.5 + kern(3.0))
    beta = local_ucb_beta(counts, 1)[0]
    assert beta == pytest.approx(2.0 * math.log(counts[0][0] + counts[1][0]) / counts[1][0])
    empty = local_counts(np.array([[1.0]]), np.zeros((0, 1)), np.zeros(0, dtype=int), [0, 1], 1.0, 1.0)
    assert empty[0][0] == empty[1][0] == 1.0
    assert local_ucb_beta({0: np.array([0.2])}, 0)[0] == 0.0  # log max(N, 1): never negative


def test_wide_bandwidth_gives_the_global_schedule():
    rng = np.random.default_rng(0)
    H = rng.uniform(0.0, 10.0, (30, 1))
    ks = (H[:, 0] > 5.0).astype(int)
    counts = local_counts(np.array([[1.0], [9.0]]), H, ks, [0, 1], bandwidth=1e6, prior_count=1.0)
    n0, n1 = int(np.sum(ks == 0)), int(np.sum(ks == 1))
    np.testing.assert_allclose(counts[0], n0 + 1.0)
    np.testing.assert_allclose(local_ucb_beta(counts, 1), ucb_beta(n0 + n1 + 2, n1 + 1))


def test_local_beta_explores_the_option_missing_around_the_context():
    """Option 0 was tried around s = 0, option 1 around s = 5, equally often: the thesis's global schedule gives
    both the same bonus everywhere (a tie, the first option wins); the local one sends each option where it is
    missing."""
    history = [(0, 0.0 + 0.1 * i) for i in range(10)] + [(1, 5.0 + 0.1 * i) for i in range(10)]
    local = GPUCB(GPUCBConfig(samples=2, beta="local"))
    for k, s in history:  # the policy's own record of executed exploratory choices
        local._history_k.append(k)
        local._history_s.append(np.array([s]))
    counts = {0: 35, 1: 35}
    rng = np.random.default_rng(0)
    assert local.select(_cands(0.2), _flat_predict, _sample, counts, rng).option == 1
    assert local.select(_cands(5.2), _flat_predict, _sample, counts, rng).option == 0
    thesis = GPUCB(GPUCBConfig(samples=2))
    sel = thesis.select(_cands(0.2), _flat_predict, _sample, counts, rng)
    assert sel.scores[0][0] == sel.scores[1][0] == pytest.approx(math.sqrt(ucb_beta(70, 35)))


def test_history_is_recorded_for_exploratory_choices_only():
    up = GPUCB(GPUCBConfig(samples=2, beta="local"))
    rng = np.random.default_rng(1)
    up.select(_cands(3.0), _flat_predict, _sample, {0: 5, 1: 5}, rng, explore=False)
    assert up._history_k == []
    sel = up.select(_cands(3.0), _flat_predict, _sample, {0: 5, 1: 5}, rng, explore=True)
    assert up._history_k == [sel.option] and up._history_s[0].tolist() == [3.0]
    assert GPUCB(GPUCBConfig(samples=2))._history_k == []  # the thesis's schedule keeps no state


def test_untried_options_score_inf_and_fixed_beta_does_not():
    rng = np.random.default_rng(2)
    for beta in ("thesis", "local"):
        sel = GPUCB(GPUCBConfig(samples=2, beta=beta)).select(_cands(1.0), _flat_predict, _sample, {0: 4, 1: 0}, rng)
        assert sel.option == 1 and np.isinf(sel.scores[1][0])
    sel = GPUCB(GPUCBConfig(samples=2, beta=0.25)).select(_cands(1.0), _flat_predict, _sample, {0: 4, 1: 0}, rng)
    assert sel.scores[1][0] == pytest.approx(0.5)
