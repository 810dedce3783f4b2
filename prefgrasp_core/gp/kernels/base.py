"""The kernel interface: log-space hyperparameters ``theta``, evaluation with gradients, composition, JSON form.

See the package docstring for the conventions every kernel follows.
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from prefgrasp_core.errors import ConfigError, InvalidData

__all__ = ["Kernel"]

_BOUND_TOL = 1e-9  # log-space slack when checking initial values against bounds (float round-off)


def _as_input(X: Any, name: str) -> np.ndarray:
    try:
        arr = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidData(f"kernel input {name} must be a numeric (n, d) array: {exc}") from exc
    if arr.ndim != 2:
        raise InvalidData(f"kernel input {name} must be 2-D with shape (n, d), got shape {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise InvalidData(f"kernel input {name} contains NaN/inf entries.")
    return arr


def _natural_bounds(bounds: Any, n: int, what: str) -> np.ndarray:
    """Bounds (2,) or (n, 2) in natural units -> array (n, 2); both ends must be positive, lo <= hi."""
    b = np.asarray(bounds, dtype=float)
    if b.shape == (2,):
        b = np.tile(b, (n, 1))
    if b.shape != (n, 2):
        raise ConfigError(f"{what} bounds must be a pair (lo, hi) or an array of shape ({n}, 2), got {b.shape}.")
    if not np.all(np.isfinite(b)) or np.any(b <= 0) or np.any(b[:, 0] > b[:, 1]):
        raise ConfigError(f"{what} bounds must be finite, positive and ordered lo <= hi, got {b.tolist()}.")
    return b


def _check_within(values: np.ndarray, bounds: np.ndarray, what: str) -> None:
    logv, logb = np.log(values), np.log(bounds)
    if np.any(logv < logb[:, 0] - _BOUND_TOL) or np.any(logv > logb[:, 1] + _BOUND_TOL):
        raise ConfigError(
            f"initial {what} {values.tolist()} lies outside its bounds {bounds.tolist()}; "
            "widen the bounds or change the initial value."
        )


class Kernel(ABC):
    """Abstract covariance function ``k(x, x')`` with log-space hyperparameters ``theta``."""

    # ---- hyperparameters -------------------------------------------------------------------
    @property
    def theta(self) -> np.ndarray:
        """Log-space hyperparameters, shape (P,). Getting returns a copy."""
        return np.array(self._get_theta(), dtype=float)

    @theta.setter
    def theta(self, value: Any) -> None:
        value = np.asarray(value, dtype=float).ravel()
        if value.shape != (self.n_params,):
            raise InvalidData(f"theta must have {self.n_params} entries, got {value.shape[0]}.")
        if not np.all(np.isfinite(value)):
            raise InvalidData(f"theta contains NaN/inf entries: {value.tolist()}.")
        self._set_theta(value)

    @property
    def n_params(self) -> int:
        return len(self.hyperparameter_names)

    @property
    @abstractmethod
    def bounds(self) -> np.ndarray:
        """Log-space box constraints of ``theta``, shape (P, 2)."""

    @property
    @abstractmethod
    def hyperparameter_names(self) -> list[str]:
        """Names of the entries of ``theta``, in order."""

    @abstractmethod
    def _get_theta(self) -> np.ndarray: ...

    @abstractmethod
    def _set_theta(self, theta: np.ndarray) -> None: ...

    # ---- evaluation ------------------------------------------------------------------------
    def __call__(self, X: Any, Y: Any = None, eval_gradient: bool = False):
        """Covariance ``K[i, j] = k(X[i], Y[j])`` of shape (n, m); ``Y=None`` means ``Y = X``.

        With ``eval_gradient=True`` (only allowed for ``Y=None``) returns ``(K, dK)`` where
        ``dK`` (n, n, P) is the derivative with respect to the log-space ``theta``.
        """
        X = _as_input(X, "X")
        if Y is None:
            return self._evaluate(X, None, eval_gradient)
        if eval_gradient:
            raise InvalidData("eval_gradient=True is only supported for Y=None (the training covariance).")
        Y = _as_input(Y, "Y")
        if Y.shape[1] != X.shape[1]:
            raise InvalidData(f"X has {X.shape[1]} columns but Y has {Y.shape[1]}.")
        return self._evaluate(X, Y, False)

    @abstractmethod
    def _evaluate(self, X: np.ndarray, Y: np.ndarray | None, eval_gradient: bool): ...

    def diag(self, X: Any) -> np.ndarray:
        """``k(X[i], X[i])`` for every row, shape (n,); cheaper than ``np.diag(k(X))``."""
        return self._diag(_as_input(X, "X"))

    @abstractmethod
    def _diag(self, X: np.ndarray) -> np.ndarray: ...

    def _gradient_dot(self, X: np.ndarray, G: np.ndarray) -> np.ndarray:
        """``out[p] = sum_ik dK[i, k, p] G[i, k]`` (P,) for the training covariance of ``X`` (n, d).

        Evidence gradients only need these contractions of ``dK`` with one weight matrix
        ``G`` (n, n). The built-in kernels compute them without forming the (n, n, P) tensor;
        this default contracts the tensor of :meth:`_evaluate`.
        """
        _, dK = self._evaluate(X, None, True)
        return np.tensordot(G, dK, axes=([0, 1], [0, 1]))

    # ---- composition and copies ------------------------------------------------------------
    def clone_with_theta(self, theta: Any) -> Kernel:
        """Deep copy of this kernel with ``theta`` (log space) replaced."""
        clone = copy.deepcopy(self)
        clone.theta = theta
        return clone

    def __add__(self, other: Kernel) -> Kernel:
        from .algebra import Sum

        if not isinstance(other, Kernel):
            return NotImplemented
        return Sum(self, other)

    def __mul__(self, other: Kernel) -> Kernel:
        from .algebra import Product

        if not isinstance(other, Kernel):
            return NotImplemented
        return Product(self, other)

    # ---- serialisation ---------------------------------------------------------------------
    @abstractmethod
    def to_dict(self) -> dict:
        """JSON-safe description (natural units) from which :meth:`from_dict` rebuilds the kernel."""

    @staticmethod
    def from_dict(d: dict) -> Kernel:
        """Rebuild a kernel written by :meth:`to_dict` (types ``se``, ``option``, ``sum``, ``product``)."""
        from .spec import kernel_from_dict

        return kernel_from_dict(d)
