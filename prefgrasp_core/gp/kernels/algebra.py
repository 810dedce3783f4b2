"""Kernel algebra: ``k1 + k2`` (:class:`Sum`) and ``k1 * k2`` (:class:`Product`), ``theta = [k1.theta, k2.theta]``."""

from __future__ import annotations

import numpy as np

from prefgrasp_core.errors import ConfigError

from .base import Kernel

__all__ = ["Sum", "Product"]


class _Binary(Kernel):
    """Shared plumbing of :class:`Sum` and :class:`Product`: ``theta = [k1.theta, k2.theta]``."""

    _tag = ""

    def __init__(self, k1: Kernel, k2: Kernel) -> None:
        if not isinstance(k1, Kernel) or not isinstance(k2, Kernel):
            raise ConfigError(f"{type(self).__name__} combines two Kernel objects, got {type(k1)} and {type(k2)}.")
        self.k1 = k1
        self.k2 = k2

    @property
    def hyperparameter_names(self) -> list[str]:
        return [f"k1__{n}" for n in self.k1.hyperparameter_names] + [f"k2__{n}" for n in self.k2.hyperparameter_names]

    @property
    def bounds(self) -> np.ndarray:
        return np.vstack([self.k1.bounds.reshape(-1, 2), self.k2.bounds.reshape(-1, 2)])

    def _get_theta(self) -> np.ndarray:
        return np.concatenate([self.k1.theta, self.k2.theta])

    def _set_theta(self, theta: np.ndarray) -> None:
        p1 = self.k1.n_params
        self.k1.theta = theta[:p1]
        self.k2.theta = theta[p1:]

    def to_dict(self) -> dict:
        return {"type": self._tag, "k1": self.k1.to_dict(), "k2": self.k2.to_dict()}

    def __repr__(self) -> str:
        op = " + " if self._tag == "sum" else " * "
        return f"({self.k1!r}{op}{self.k2!r})"


class Sum(_Binary):
    """``k(x, x') = k1(x, x') + k2(x, x')``; gradients concatenate (sum rule)."""

    _tag = "sum"

    def _evaluate(self, X, Y, eval_gradient):
        if not eval_gradient:
            return self.k1._evaluate(X, Y, False) + self.k2._evaluate(X, Y, False)
        K1, dK1 = self.k1._evaluate(X, None, True)
        K2, dK2 = self.k2._evaluate(X, None, True)
        return K1 + K2, np.concatenate([dK1, dK2], axis=2)

    def _gradient_dot(self, X, G):
        return np.concatenate([self.k1._gradient_dot(X, G), self.k2._gradient_dot(X, G)])

    def _diag(self, X):
        return self.k1._diag(X) + self.k2._diag(X)


class Product(_Binary):
    """``k(x, x') = k1(x, x') k2(x, x')``; gradients by the product rule."""

    _tag = "product"

    def _evaluate(self, X, Y, eval_gradient):
        if not eval_gradient:
            return self.k1._evaluate(X, Y, False) * self.k2._evaluate(X, Y, False)
        K1, dK1 = self.k1._evaluate(X, None, True)
        K2, dK2 = self.k2._evaluate(X, None, True)
        return K1 * K2, np.concatenate([dK1 * K2[:, :, None], K1[:, :, None] * dK2], axis=2)

    def _gradient_dot(self, X, G):
        # product rule: dK1 o K2 against G is dK1 against G o K2 (and symmetrically)
        parts = []
        for k, other in ((self.k1, self.k2), (self.k2, self.k1)):
            if k.n_params == 0:
                parts.append(np.zeros(0))
            else:
                parts.append(k._gradient_dot(X, G * other._evaluate(X, None, False)))
        return np.concatenate(parts)

    def _diag(self, X):
        return self.k1._diag(X) * self.k2._diag(X)
