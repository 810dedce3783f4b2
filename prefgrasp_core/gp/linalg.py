"""Small shared numerics for the Gaussian-process models.

Cholesky factorisation with adaptive jitter, triangular solves, log-determinants, input
validation and a per-column input standardiser. Everything works on float64 arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg

from prefgrasp_core.errors import InvalidData, ModelFittingError
from prefgrasp_core.validation import as_matrix

__all__ = [
    "evenly_spread",
    "cholesky_jitter",
    "cho_solve",
    "logdet_from_cholesky",
    "as_2d",
    "check_finite_2d",
    "check_finite_1d",
    "Standardizer",
]


def cholesky_jitter(A: np.ndarray, jitter: float = 1e-10, max_tries: int = 8) -> tuple[np.ndarray, float]:
    """Lower Cholesky factor ``L`` of a symmetric PSD matrix ``A`` (n, n), ``A = L L^T``.

    The factorisation is tried on ``A`` itself first. If it fails, ``jitter * mean(diag(A)) * 10**i``
    is added to the diagonal for ``i = 0, 1, ..., max_tries - 1`` until it succeeds.

    Returns:
        ``(L, jitter_used)`` where ``jitter_used`` is the absolute value added to the diagonal
        (0.0 if none was needed).

    Raises:
        InvalidData: ``A`` is not square or not finite.
        ModelFittingError: no jitter in the schedule made ``A`` positive definite.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise InvalidData(f"cholesky_jitter needs a square matrix, got shape {A.shape}.")
    if not np.all(np.isfinite(A)):
        raise InvalidData(
            f"cholesky_jitter got a {A.shape[0]}x{A.shape[0]} matrix with NaN or inf entries; "
            "check the kernel hyperparameters and the input data."
        )
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0)), 0.0
    try:
        return np.linalg.cholesky(A), 0.0
    except np.linalg.LinAlgError:
        pass
    scale = float(np.mean(np.diag(A)))
    if not scale > 0.0:
        scale = 1.0
    tried = 0.0
    for i in range(max_tries):
        tried = jitter * scale * 10.0**i
        try:
            L = np.linalg.cholesky(A + tried * np.eye(n))
        except np.linalg.LinAlgError:
            continue
        return L, tried
    raise ModelFittingError(
        f"Cholesky factorisation of a {n}x{n} covariance matrix failed even with jitter {tried:.3g} "
        "added to the diagonal. The matrix is far from positive definite: check for duplicated "
        "inputs with zero noise, or extreme kernel hyperparameters."
    )


def evenly_spread(n: int, size: int) -> np.ndarray:
    """Sorted indices (at most ``size``, int64) spread evenly over ``range(n)``, first and last included."""
    return np.unique(np.linspace(0, n - 1, size).round().astype(np.int64))


def cho_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve ``(L L^T) X = B`` for ``X`` given the lower Cholesky factor ``L`` (n, n); ``B`` is (n,) or (n, k)."""
    return scipy.linalg.cho_solve((L, True), B, check_finite=False)


def logdet_from_cholesky(L: np.ndarray) -> float:
    """``log|L L^T| = 2 sum_i log L_ii`` for a lower Cholesky factor ``L`` (n, n)."""
    return float(2.0 * np.sum(np.log(np.diag(L))))


def as_2d(x: Any, name: str = "X") -> np.ndarray:
    """Explicitly treat a 1-D array (n,) as n rows of one feature, (n, 1); 2-D input passes through.

    :func:`check_finite_2d` never reshapes on its own, so that a single *point* given as a 1-D
    vector is not mistaken for many one-dimensional points. Call this helper when 1-D input
    really means one feature. The result is validated with :func:`check_finite_2d`.
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    return check_finite_2d(arr, name)


def check_finite_2d(X: Any, name: str, min_rows: int = 1) -> np.ndarray:
    """Validate a data matrix and return it as a float64 array of shape (n, d): the item-matrix rule
    of :func:`prefgrasp_core.validation.as_matrix`, with at least one row by default.

    Raises:
        InvalidData: naming ``name``, if the input is not numeric, is not 2-D, has fewer than
            ``min_rows`` rows, has zero columns, or contains NaN/inf.
    """
    return as_matrix(X, name, min_rows=min_rows)


def check_finite_1d(y: Any, name: str, length: int | None = None) -> np.ndarray:
    """Validate a vector and return it as a float64 array of shape (n,).

    Raises:
        InvalidData: naming ``name``, if the input is not 1-D, does not have ``length`` entries
            (when given), or contains NaN/inf.
    """
    try:
        arr = np.asarray(y, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidData(f"{name} must be a numeric 1-D array: {exc}") from exc
    if arr.ndim != 1:
        raise InvalidData(f"{name} must be 1-D with shape (n,), got shape {arr.shape}.")
    if length is not None and arr.shape[0] != length:
        raise InvalidData(f"{name} has {arr.shape[0]} entries but {length} were expected.")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InvalidData(f"{name} contains {bad} NaN/inf entries; remove or repair them.")
    return arr


class Standardizer:
    """Per-column affine scaling ``z = (x - mean) / scale`` of inputs X (n, d).

    ``scale`` is the column standard deviation; columns with zero spread (or fitted on one row)
    get scale 1 so that they are only centred, never divided by zero.
    """

    def __init__(self) -> None:
        self.mean_: np.ndarray | None = None
        self.scale_: np.ndarray | None = None

    @property
    def is_fitted(self) -> bool:
        return self.mean_ is not None

    def fit(self, X: Any) -> Standardizer:
        X = check_finite_2d(X, "X")
        self.mean_ = X.mean(axis=0)
        std = X.std(axis=0)
        self.scale_ = np.where(std > 1e-12 * np.maximum(1.0, np.abs(self.mean_)), std, 1.0)
        return self

    def _require_fitted(self) -> tuple[np.ndarray, np.ndarray]:
        if self.mean_ is None or self.scale_ is None:
            raise InvalidData("Standardizer is not fitted; call fit(X) first.")
        return self.mean_, self.scale_

    def _check_width(self, X: np.ndarray, mean: np.ndarray) -> None:
        if X.shape[1] != mean.shape[0]:
            raise InvalidData(f"X has {X.shape[1]} columns but the Standardizer was fitted on {mean.shape[0]}.")

    def transform(self, X: Any) -> np.ndarray:
        mean, scale = self._require_fitted()
        X = check_finite_2d(X, "X")
        self._check_width(X, mean)
        return (X - mean) / scale

    def inverse_transform(self, Z: Any) -> np.ndarray:
        mean, scale = self._require_fitted()
        Z = check_finite_2d(Z, "Z")
        self._check_width(Z, mean)
        return Z * scale + mean

    def to_dict(self) -> dict:
        return {
            "mean": None if self.mean_ is None else self.mean_.tolist(),
            "scale": None if self.scale_ is None else self.scale_.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Standardizer:
        s = cls()
        if d.get("mean") is not None:
            s.mean_ = np.asarray(d["mean"], dtype=float)
            s.scale_ = np.asarray(d["scale"], dtype=float)
        return s
