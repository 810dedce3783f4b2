"""The option indicator kernel of the no-ORM baseline's joint model (independent latent rewards per option)."""

from __future__ import annotations

import numpy as np

from prefgrasp_core.errors import ConfigError, InvalidData

from .base import Kernel

__all__ = ["OptionKernel"]


class OptionKernel(Kernel):
    """Indicator kernel ``k(x, x') = 1 if round(x[dim]) == round(x'[dim]) else 0``; no hyperparameters.

    Multiplying it with another kernel, ``OptionKernel(dim=0) * SquaredExponential(active_dims=...)``,
    makes the latent functions of different options (column ``dim`` holds the option index)
    independent a priori, as the thesis's separate per-option reward models (§3.1) are.
    """

    def __init__(self, *, dim: int = 0) -> None:
        if int(dim) < 0:
            raise ConfigError(f"OptionKernel dim must be a non-negative column index, got {dim}.")
        self.dim = int(dim)

    @property
    def hyperparameter_names(self) -> list[str]:
        return []

    @property
    def bounds(self) -> np.ndarray:
        return np.zeros((0, 2))

    def _get_theta(self) -> np.ndarray:
        return np.zeros(0)

    def _set_theta(self, theta: np.ndarray) -> None:
        pass

    def _labels(self, X: np.ndarray, name: str) -> np.ndarray:
        if X.shape[1] <= self.dim:
            raise InvalidData(f"OptionKernel reads column {self.dim}, but {name} has only {X.shape[1]} column(s).")
        return np.round(X[:, self.dim])

    def _evaluate(self, X, Y, eval_gradient):
        a = self._labels(X, "X")
        b = a if Y is None else self._labels(Y, "Y")
        K = (a[:, None] == b[None, :]).astype(float)
        if eval_gradient:
            return K, np.zeros(K.shape + (0,))
        return K

    def _gradient_dot(self, X, G):
        return np.zeros(0)

    def _diag(self, X):
        return np.ones(self._labels(X, "X").shape[0])

    def to_dict(self) -> dict:
        return {"type": "option", "dim": self.dim}

    def __repr__(self) -> str:
        return f"OptionKernel(dim={self.dim})"
