"""The reward model's ranking check (Harrell's concordance; the AUC for a binary truth)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from prefgrasp_core.evaluation import ranking_concordance


def _brute_force(pred, true):
    good = total = 0.0
    for i, j in itertools.permutations(range(len(true)), 2):
        if true[i] > true[j]:
            total += 1
            good += 1.0 if pred[i] > pred[j] else 0.5 if pred[i] == pred[j] else 0.0
    return good / total


def test_concordance_matches_the_pairwise_definition_with_ties_in_both():
    rng = np.random.default_rng(3)
    true = rng.integers(0, 4, 40).astype(float)
    pred = np.round(true + rng.normal(0, 1.5, 40))
    assert ranking_concordance(pred, true) == pytest.approx(_brute_force(pred, true), abs=1e-12)


def test_binary_truth_gives_the_area_under_the_roc_curve():
    rng = np.random.default_rng(4)
    success = rng.random(2500) < 0.4  # more rows than one chunk
    score = success + rng.normal(0, 1.0, success.size)
    u = mannwhitneyu(score[success], score[~success]).statistic
    assert ranking_concordance(score, success) == pytest.approx(u / (success.sum() * (~success).sum()), abs=1e-12)


def test_reversed_and_perfect_rankings_and_undefined_cases():
    true = np.arange(6.0)
    assert ranking_concordance(true, true) == 1.0
    assert ranking_concordance(-true, true) == 0.0
    assert ranking_concordance(np.zeros(6), true) == 0.5
    assert ranking_concordance(true, np.ones(6)) is None
    with pytest.raises(ValueError, match="finite"):
        ranking_concordance([0.0, np.nan], [0.0, 1.0])
