"""Validation of the two data shapes every layer exchanges: item matrices and preference pairs.

One rule for each, used by the interfaces, the learner's components and the numerics alike (this
module imports nothing above :mod:`prefgrasp_core.errors`):

* **items** (:func:`as_matrix`): a finite float64 array of shape (n, d), ``d >= 1``, optionally with a
  required width ``dim`` and at least ``min_rows`` rows. A 1-D array is refused rather than guessed to
  be one row or one column (:func:`prefgrasp_core.gp.linalg.as_2d` says "one feature" explicitly).
* **pairs** (:func:`as_pairs`): an array of shape (m, 2) of ``[winner, loser]`` rows indexing ``n``
  items, of an *integer* dtype (returned as int64). Floats are refused even when they hold whole
  numbers, and so are booleans: an index computed in floating point is a bug upstream, and silently
  truncating it would hide it; pass integers (``np.asarray(pairs, dtype=np.int64)``). Any empty input
  is the empty (0, 2) array. Indices outside ``[0, n)`` and self-comparisons are refused, and the
  message names the first offending row. Ties and repeated or contradicting pairs are not this
  module's business.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from prefgrasp_core.errors import InvalidData, InvalidPreference

__all__ = ["as_matrix", "as_pairs", "as_ties"]


def as_matrix(X: Any, name: str, dim: int | None = None, min_rows: int = 0) -> np.ndarray:
    """Validate an item matrix and return it as a float64 array of shape (n, d).

    Raises:
        InvalidData: naming ``name``, if the input is not numeric, is not 2-D, has zero columns or not
            ``dim`` columns (when given), has fewer than ``min_rows`` rows, or contains NaN/inf.
    """
    try:
        arr = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidData(f"{name} must be a numeric array of shape (n, d): {exc}") from exc
    if arr.ndim != 2:
        hint = " (use as_2d for a single feature given as a 1-D array)" if arr.ndim == 1 else ""
        raise InvalidData(f"{name} must be 2-D with shape (n, d), got shape {arr.shape}{hint}.")
    if dim is not None and arr.shape[1] != dim:
        raise InvalidData(f"{name} must have {dim} columns, got {arr.shape[1]}.")
    if arr.shape[0] < min_rows:
        raise InvalidData(f"{name} needs at least {min_rows} row(s), got {arr.shape[0]}.")
    if arr.shape[1] == 0:
        raise InvalidData(f"{name} has zero columns; each row needs at least one feature.")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InvalidData(f"{name} contains {bad} NaN/inf entries; remove or repair those rows.")
    return arr


def as_pairs(pairs: Any, n: int) -> np.ndarray:
    """Validate preferences and return them as an int64 array (m, 2) of ``[winner, loser]`` rows into ``n`` items.

    ``m == 0`` is allowed (any empty input becomes shape (0, 2)).

    Raises:
        InvalidPreference: not an integer array of shape (m, 2), an index outside ``[0, n)``, or a row
            comparing an item with itself (the message names the offending row).
    """
    return _index_rows(pairs, n, "pairs", "[winner, loser]", "drop self-comparisons (and ties) before fitting.")


def as_ties(ties: Any, n: int) -> np.ndarray:
    """Validate "equal" answers and return them as an int64 array (t, 2) of ``[i, j]`` rows into ``n`` items.

    ``None`` or empty gives shape (0, 2). Raises InvalidPreference like :func:`as_pairs`, naming ``ties``.
    """
    if ties is None:
        return np.zeros((0, 2), dtype=np.int64)
    return _index_rows(ties, n, "ties", "[i, j]", "an item is always equal to itself: drop such rows.")


def _index_rows(rows: Any, n: int, name: str, layout: str, self_hint: str) -> np.ndarray:
    arr = np.asarray(rows)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidPreference(f"{name} must have shape (m, 2) with rows {layout}, got shape {arr.shape}.")
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
        raise InvalidPreference(
            f"{name} must hold integer item indices, got dtype {arr.dtype}; pass integers, e.g. "
            f"np.asarray({name}, dtype=np.int64), after checking that the values are whole numbers."
        )
    arr = arr.astype(np.int64)
    bad = np.flatnonzero((arr < 0).any(axis=1) | (arr >= n).any(axis=1))
    if bad.size:
        k = int(bad[0])
        raise InvalidPreference(
            f"{name} row {k} = {arr[k].tolist()} refers to an item outside [0, {n}); "
            f"{bad.size} row(s) are out of range. Indices must address rows of the item matrix."
        )
    same = np.flatnonzero(arr[:, 0] == arr[:, 1])
    if same.size:
        k = int(same[0])
        raise InvalidPreference(
            f"{name} row {k} = {arr[k].tolist()} compares item {arr[k, 0]} with itself; {self_hint}"
        )
    return arr
