"""Cholesky factors that grow with the data: block extension instead of refactorisation.

A symmetric positive definite matrix that gains rows and columns,

    A' = [[A11, A12], [A12^T, A22]],   A11 = L11 L11^T  (n, n),  A12 (n, k),  A22 (k, k),

has the lower factor ``L' = [[L11, 0], [L21, L22]]`` with ``L21 = (L11^-1 A12)^T`` and
``L22 = chol(A22 - L21 L21^T)`` (the Schur complement): ``O(n^2 k + k^3)`` instead of ``O((n + k)^3)``.
When the Schur complement is not numerically positive definite (new points that duplicate old ones with
little noise), jitter ``jitter * mean(diag(A22)) * 10**i`` (``i = 0, 1, ...``; relative to the new block, since the
Schur complement itself is then near 0) is added to its diagonal until it factorises, which amounts to that jitter
on the new diagonal entries only. With the factor kept, new right-hand sides
(targets that changed after a reward-model update) cost ``O(n^2)``: :func:`solve_with_factor`.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from prefgrasp_core.errors import InvalidData
from prefgrasp_core.gp.linalg import cho_solve, cholesky_jitter

__all__ = ["extend_cholesky", "solve_with_factor", "GrowingCholesky", "GrowingMatrix"]


def extend_cholesky(
    L11: np.ndarray, A12: np.ndarray, A22: np.ndarray, jitter: float = 1e-10
) -> tuple[np.ndarray, float]:
    """Lower factor (n + k, n + k) of ``[[L11 L11^T, A12], [A12^T, A22]]`` from ``L11`` (n, n).

    Args:
        L11: lower Cholesky factor (n, n) of the old matrix (n may be 0).
        A12: cross block (n, k) between the old and the new rows.
        A22: new diagonal block (k, k), symmetric.
        jitter: relative jitter of the fallback factorisation of the Schur complement.

    Returns:
        ``(L, jitter_used)``: the factor in Fortran order with a zero upper triangle, and the absolute jitter
        added to the Schur complement's diagonal (0.0 when none was needed).

    Raises:
        InvalidData: blocks of inconsistent shapes.
        ModelFittingError: the Schur complement is far from positive definite even with jitter.
    """
    L11, A12, A22 = (np.asarray(a, dtype=float) for a in (L11, A12, A22))
    n = L11.shape[0]
    if L11.shape != (n, n) or A12.ndim != 2 or A12.shape[0] != n or A22.shape != (A12.shape[1],) * 2:
        raise InvalidData(
            f"extend_cholesky needs L11 (n, n), A12 (n, k) and A22 (k, k); got {L11.shape}, {A12.shape}, {A22.shape}."
        )
    k = A12.shape[1]
    out = np.zeros((n + k, n + k), order="F")
    out[:n, :n] = L11
    S = A22
    if n:
        L21t = scipy.linalg.solve_triangular(L11, A12, lower=True, check_finite=False)
        out[n:, :n] = L21t.T
        S = A22 - L21t.T @ L21t
    L22, used = _schur_factor(S, A22, jitter)
    out[n:, n:] = L22
    return out, used


def _schur_factor(S: np.ndarray, A22: np.ndarray, jitter: float, max_tries: int = 8) -> tuple[np.ndarray, float]:
    """Lower factor of the Schur complement ``S`` (k, k) and the jitter added (see the module docstring)."""
    S = 0.5 * (S + S.T)
    try:
        return np.linalg.cholesky(S), 0.0
    except np.linalg.LinAlgError:
        pass
    scale = float(np.mean(np.diag(A22))) if A22.size else 1.0
    scale = scale if scale > 0.0 else 1.0
    for i in range(max_tries):
        used = jitter * scale * 10.0**i
        try:
            return np.linalg.cholesky(S + used * np.eye(S.shape[0])), used
        except np.linalg.LinAlgError:
            continue
    L, extra = cholesky_jitter(S, jitter=jitter)  # raises ModelFittingError, naming the size, if hopeless
    return L, extra


def solve_with_factor(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A^-1 b`` for ``A = L L^T`` given its lower factor ``L`` (n, n); ``b`` (n,) or (n, q). ``O(n^2 q)``."""
    return cho_solve(L, b)


class GrowingCholesky:
    """The lower Cholesky factor of a matrix that gains rows, kept in a buffer that doubles when full.

    :attr:`L` is a view (n, n) into the buffer, valid until the next :meth:`extend`; extending copies only the new
    rows (``O(n k)`` memory traffic, no ``O(n^2)`` copy) except when the buffer grows. :attr:`jitter` sums the
    jitter the Schur complements needed.
    """

    def __init__(self, L: np.ndarray | None = None, capacity: int = 64):
        n = 0 if L is None else int(np.asarray(L).shape[0])
        self._buf = np.zeros((max(capacity, 2 * n, 1),) * 2, order="F")
        self.n = n
        if n:
            self._buf[:n, :n] = np.tril(np.asarray(L, dtype=float))
        self.jitter = 0.0

    @property
    def L(self) -> np.ndarray:
        """The factor (n, n), lower triangular."""
        return self._buf[: self.n, : self.n]

    def extend(self, A12: np.ndarray, A22: np.ndarray, jitter: float = 1e-10) -> None:
        """Append k rows: ``A12`` (n, k) against the old rows and ``A22`` (k, k) among the new ones
        (see :func:`extend_cholesky`)."""
        A12, A22 = np.asarray(A12, dtype=float), np.asarray(A22, dtype=float)
        n = self.n
        if A12.ndim != 2 or A12.shape[0] != n or A22.shape != (A12.shape[1],) * 2:
            raise InvalidData(f"extend needs A12 ({n}, k) and A22 (k, k); got {A12.shape} and {A22.shape}.")
        k = A12.shape[1]
        if n + k > self._buf.shape[0]:
            bigger = np.zeros((max(2 * self._buf.shape[0], n + k),) * 2, order="F")
            bigger[:n, :n] = self.L
            self._buf = bigger
        S = A22
        if n:
            L21t = scipy.linalg.solve_triangular(self.L, A12, lower=True, check_finite=False)
            self._buf[n : n + k, :n] = L21t.T
            S = A22 - L21t.T @ L21t
        L22, used = _schur_factor(S, A22, jitter)
        self._buf[n : n + k, n : n + k] = L22
        self.n = n + k
        self.jitter += used

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A^-1 b`` with the current factor (:func:`solve_with_factor`)."""
        return solve_with_factor(self.L, b)


class GrowingMatrix:
    """A symmetric matrix (n, n) that gains rows and columns in place, in a buffer that doubles when full.

    :meth:`extended` writes the new blocks next to the leading ``n x n`` block and returns a view (n + k, n + k)
    of the buffer: no copy of the old block (``O(n k)`` writes) except when the buffer grows. Views handed out
    earlier stay valid as long as they are not larger than the leading block that is extended (the new rows lie
    outside them). The views are not contiguous: fine for NumPy, not for routines that need contiguous input.
    """

    def __init__(self, A: np.ndarray, capacity: int | None = None):
        A = np.asarray(A, dtype=float)
        n = A.shape[0]
        self._buf = np.empty((max(capacity or 0, 2 * n, 16),) * 2)
        self._buf[:n, :n] = A
        self.n = n

    def view(self, n: int | None = None) -> np.ndarray:
        """The leading block (n, n) (default: all rows written so far)."""
        n = self.n if n is None else n
        return self._buf[:n, :n]

    def holds(self, A: np.ndarray) -> bool:
        """Whether ``A`` is a leading block of this buffer (so that :meth:`extended` may grow it in place)."""
        return A.base is self._buf and A.shape[0] <= self.n and A.ctypes.data == self._buf.ctypes.data

    def extended(self, n: int, A12: np.ndarray, A22: np.ndarray) -> np.ndarray:
        """The leading ``n x n`` block extended by ``A12`` (n, k) and ``A22`` (k, k): a view (n + k, n + k)."""
        k = A22.shape[0]
        if A12.shape != (n, k) or n > self.n:
            raise InvalidData(
                f"extended needs A12 ({n}, k) for a leading block of at most {self.n} rows, got {A12.shape}."
            )
        if n + k > self._buf.shape[0]:
            bigger = np.empty((max(2 * self._buf.shape[0], n + k),) * 2)
            bigger[:n, :n] = self._buf[:n, :n]
            self._buf = bigger
        self._buf[:n, n : n + k] = A12
        self._buf[n : n + k, :n] = A12.T
        self._buf[n : n + k, n : n + k] = A22
        self.n = n + k
        return self._buf[: n + k, : n + k]
