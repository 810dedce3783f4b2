"""The one validation rule for item matrices and preference pairs, shared by every layer."""

from __future__ import annotations

import numpy as np
import pytest

import prefgrasp_core.interfaces as interfaces
from prefgrasp_core.active import expected_information_gain
from prefgrasp_core.errors import InvalidData, InvalidPreference
from prefgrasp_core.gp.preference import check_pairs
from prefgrasp_core.validation import as_matrix, as_pairs


def test_every_layer_uses_the_same_validators():
    assert interfaces.as_pairs is as_pairs and check_pairs is as_pairs
    assert interfaces.as_matrix is as_matrix


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.uint8])
def test_integer_pairs_are_returned_as_int64(dtype):
    out = as_pairs(np.array([[2, 0], [1, 2]], dtype=dtype), 3)
    assert out.dtype == np.int64
    np.testing.assert_array_equal(out, [[2, 0], [1, 2]])
    assert as_pairs([[0, 1]], 2).dtype == np.int64  # Python ints


@pytest.mark.parametrize("empty", [[], np.zeros((0, 2)), np.zeros(0, dtype=int)])
def test_empty_pairs_are_the_empty_array(empty):
    out = as_pairs(empty, 4)
    assert out.shape == (0, 2) and out.dtype == np.int64


@pytest.mark.parametrize(
    "pairs, fragment",
    [
        (np.array([[0.0, 1.0]]), "pass integers"),  # whole-number floats are refused too
        (np.array([[0.5, 1.0]]), "integer"),
        (np.array([[True, False]]), "integer"),
        ([[0, 1, 2]], "shape"),
        ([0, 1], "shape"),
        ([[0, 1], [0, 3]], "row 1"),
        ([[-1, 0]], "row 0"),
        ([[0, 1], [2, 2]], "row 1 .* with itself"),
    ],
)
def test_invalid_pairs_are_refused_naming_the_problem(pairs, fragment):
    with pytest.raises(InvalidPreference, match=fragment):
        as_pairs(pairs, 3)


def test_a_query_candidate_follows_the_pair_rule():
    K = np.eye(3) + 0.5
    assert expected_information_gain(K, [], 1.0, (np.int64(0), 2)).value > 0.0
    with pytest.raises(InvalidPreference, match="integer"):
        expected_information_gain(K, [], 1.0, (0.0, 2.0))


def test_item_matrices():
    np.testing.assert_array_equal(as_matrix([[1, 2]], "X", dim=2, min_rows=1), [[1.0, 2.0]])
    for bad, fragment in [
        ([1.0, 2.0], "as_2d"),
        ([[1.0, np.nan]], "NaN"),
        (np.zeros((1, 0)), "zero columns"),
        ([["a", "b"]], "numeric"),
    ]:
        with pytest.raises(InvalidData, match=fragment):
            as_matrix(bad, "X")
    with pytest.raises(InvalidData, match="3 columns"):
        as_matrix(np.zeros((2, 2)), "X", dim=3)
    with pytest.raises(InvalidData, match="at least 3 row"):
        as_matrix(np.zeros((2, 2)), "X", min_rows=3)
