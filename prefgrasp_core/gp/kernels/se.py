"""The squared-exponential (ARD) kernel of Eq. 2.2, its config model and its registry factory (kernel ``se``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from pydantic import Field, NonNegativeInt, PositiveFloat, PositiveInt
from scipy.spatial.distance import cdist

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import ConfigError, InvalidData

from .base import Kernel, _check_within, _natural_bounds

__all__ = ["SEKernelConfig", "SquaredExponential", "se_kernel"]

Bounds = tuple[PositiveFloat, PositiveFloat]


class SEKernelConfig(StrictModel):
    """Parameters of kernel ``se`` (natural units; bounds are stored in log space by the kernel)."""

    lengthscale: PositiveFloat | list[PositiveFloat] = Field(
        1.0, description="input units; one per dimension or one for all"
    )
    variance: PositiveFloat = Field(1.0, description="signal variance sigma_f^2")
    active_dims: list[NonNegativeInt] | None = Field(None, description="input columns the kernel reads (default: all)")
    lengthscale_bounds: Bounds | list[Bounds] = Field((1e-2, 1e2), description="(lo, hi), or one pair per dimension")
    variance_bounds: Bounds = (1e-2, 1e2)
    ard: bool = Field(True, description="one lengthscale per dimension (False: one shared lengthscale)")
    input_dim: PositiveInt | None = Field(
        None, description="default: the model's input dimension (unless active_dims is set)"
    )


_DEFAULTS = SEKernelConfig()


def _squared_differences(x: np.ndarray) -> np.ndarray:
    """``(x_i - x_k)^2`` (n, n) for one input column ``x`` (n,)."""
    D = np.subtract.outer(x, x)
    D *= D
    return D


class SquaredExponential(Kernel):
    r"""Squared-exponential covariance with automatic relevance determination (Eq. 2.2).

    .. math:: k(x, x') = \sigma_f^2 \exp\Big(-\tfrac12 \sum_j (x_j - x'_j)^2 / \ell_j^2\Big)

    ``theta = [log sigma_f^2, log l_1, ..., log l_d]`` (variance first, then one log-lengthscale
    per active dimension; a single log-lengthscale when ``ard=False``).

    Deviation from the thesis: the printed Eq. 2.2, ``sigma_f^2 exp((x-x')^T M (x-x'))`` with
    ``M = diag(l)``, omits the minus sign (it would grow without bound) and the factor 1/2, and
    calls the entries of ``M`` "bandwidths". We implement the standard form above, i.e.
    ``M = -1/2 diag(l)^-2`` with lengthscales ``l`` in input units.

    Settings are keyword-only; their defaults are those of :class:`SEKernelConfig`.

    Args:
        lengthscale: scalar or (d,) array, positive, in input units.
        variance: signal variance ``sigma_f^2`` (> 0).
        active_dims: columns of ``X`` the kernel looks at (default: all columns).
        lengthscale_bounds: ``(lo, hi)`` or (d, 2), natural units; stored in log space.
        variance_bounds: ``(lo, hi)``, natural units; stored in log space.
        ard: one lengthscale per dimension (True) or a single shared one (False).
        input_dim: number of active dimensions; with ``ard=True`` and a scalar lengthscale it
            (or ``active_dims``) is required so that the number of hyperparameters is fixed at
            construction, never inferred later from data.

    Raises:
        ConfigError: non-positive values, inconsistent dimensions or initial values outside bounds.
    """

    def __init__(
        self,
        *,
        lengthscale: float | Sequence[float] | np.ndarray = _DEFAULTS.lengthscale,
        variance: float = _DEFAULTS.variance,
        active_dims: Sequence[int] | None = None,
        lengthscale_bounds: Any = _DEFAULTS.lengthscale_bounds,
        variance_bounds: Any = _DEFAULTS.variance_bounds,
        ard: bool = _DEFAULTS.ard,
        input_dim: int | None = None,
    ) -> None:
        self.ard = bool(ard)
        self.active_dims = None if active_dims is None else [int(i) for i in active_dims]
        if self.active_dims is not None:
            if len(self.active_dims) == 0 or min(self.active_dims) < 0:
                raise ConfigError(f"active_dims must be non-empty non-negative column indices, got {self.active_dims}.")
            if len(set(self.active_dims)) != len(self.active_dims):
                raise ConfigError(f"active_dims contains duplicates: {self.active_dims}.")
        ls = np.atleast_1d(np.asarray(lengthscale, dtype=float))
        if ls.ndim != 1:
            raise ConfigError(f"lengthscale must be a scalar or a 1-D array, got shape {ls.shape}.")
        self.input_dim = self._resolve_dim(ls, input_dim)
        if self.ard:
            # an ARD kernel of unknown dimension was refused by _resolve_dim: input_dim is known here
            ls = np.full(cast(int, self.input_dim), ls[0]) if ls.size == 1 else ls
        elif ls.size != 1:
            raise ConfigError("ard=False takes a single scalar lengthscale; pass ard=True for one per dimension.")
        if not np.all(np.isfinite(ls)) or np.any(ls <= 0):
            raise ConfigError(f"lengthscales must be finite and positive, got {ls.tolist()}.")
        variance = float(variance)
        if not np.isfinite(variance) or variance <= 0:
            raise ConfigError(f"variance must be finite and positive, got {variance}.")
        self._lengthscale = ls.copy()
        self._variance = variance
        self._ls_bounds = _natural_bounds(lengthscale_bounds, ls.size, "lengthscale")
        self._var_bounds = _natural_bounds(variance_bounds, 1, "variance")
        _check_within(ls, self._ls_bounds, "lengthscale")
        _check_within(np.array([variance]), self._var_bounds, "variance")

    def _resolve_dim(self, ls: np.ndarray, input_dim: int | None) -> int | None:
        candidates = {}
        if input_dim is not None:
            if int(input_dim) < 1:
                raise ConfigError(f"input_dim must be >= 1, got {input_dim}.")
            candidates["input_dim"] = int(input_dim)
        if self.active_dims is not None:
            candidates["len(active_dims)"] = len(self.active_dims)
        if self.ard and ls.size > 1:
            candidates["len(lengthscale)"] = ls.size
        if len(set(candidates.values())) > 1:
            raise ConfigError(f"inconsistent kernel dimensions: {candidates}.")
        if candidates:
            return next(iter(candidates.values()))
        if self.ard:
            raise ConfigError(
                "an ARD SquaredExponential with a scalar lengthscale needs input_dim (or active_dims, "
                "or a lengthscale vector) so the number of hyperparameters is known; "
                "pass ard=False for a single shared lengthscale."
            )
        return None

    # ---- natural-unit views ----------------------------------------------------------------
    @property
    def lengthscale(self) -> np.ndarray:
        """Lengthscales in input units, shape (d,) (ARD) or (1,)."""
        return self._lengthscale.copy()

    @property
    def variance(self) -> float:
        return self._variance

    # ---- Kernel interface ------------------------------------------------------------------
    @property
    def hyperparameter_names(self) -> list[str]:
        if self.ard:
            return ["variance"] + [f"lengthscale_{j}" for j in range(self._lengthscale.size)]
        return ["variance", "lengthscale"]

    @property
    def bounds(self) -> np.ndarray:
        return np.log(np.vstack([self._var_bounds, self._ls_bounds]))

    def _get_theta(self) -> np.ndarray:
        return np.concatenate([[np.log(self._variance)], np.log(self._lengthscale)])

    def _set_theta(self, theta: np.ndarray) -> None:
        self._variance = float(np.exp(theta[0]))
        self._lengthscale = np.exp(theta[1:])

    def _select(self, X: np.ndarray, name: str) -> np.ndarray:
        if self.active_dims is not None:
            if X.shape[1] <= max(self.active_dims):
                raise InvalidData(
                    f"kernel active_dims {self.active_dims} need at least {max(self.active_dims) + 1} "
                    f"columns, but {name} has {X.shape[1]}."
                )
            X = X[:, self.active_dims]
        if self.input_dim is not None and X.shape[1] != self.input_dim:
            raise InvalidData(f"kernel expects {self.input_dim} input dimension(s), {name} has {X.shape[1]}.")
        return X

    def _evaluate(self, X, Y, eval_gradient):
        Xs = self._select(X, "X") / self._lengthscale
        Ys = Xs if Y is None else self._select(Y, "Y") / self._lengthscale
        r2 = cdist(Xs, Ys, "sqeuclidean")
        K = self._variance * np.exp(-0.5 * r2)
        if not eval_gradient:
            return K
        n = K.shape[0]
        dK = np.empty((n, n, 1 + self._lengthscale.size))
        dK[:, :, 0] = K
        if self.ard:
            # d/dlog l_j of -1/2 (x_j - x'_j)^2 / l_j^2 is (x_j - x'_j)^2 / l_j^2
            for j in range(Xs.shape[1]):
                dK[:, :, 1 + j] = K * _squared_differences(Xs[:, j])
        else:
            dK[:, :, 1] = K * r2
        return K, dK

    def _gradient_dot(self, X, G):
        Xs = self._select(X, "X") / self._lengthscale
        r2 = cdist(Xs, Xs, "sqeuclidean")
        KG = self._variance * np.exp(-0.5 * r2)
        KG *= G
        out = [np.sum(KG)]  # dK / dlog sigma_f^2 = K
        if self.ard:
            out += [np.vdot(KG, _squared_differences(Xs[:, j])) for j in range(Xs.shape[1])]
        else:
            out.append(np.vdot(KG, r2))
        return np.array(out, dtype=float)

    def _diag(self, X):
        return np.full(self._select(X, "X").shape[0], self._variance)

    def to_dict(self) -> dict:
        return {
            "type": "se",
            "lengthscale": self._lengthscale.tolist(),
            "variance": self._variance,
            "active_dims": self.active_dims,
            "lengthscale_bounds": self._ls_bounds.tolist(),
            "variance_bounds": self._var_bounds[0].tolist(),
            "ard": self.ard,
            "input_dim": self.input_dim,
        }

    @classmethod
    def _from_dict(cls, d: dict) -> SquaredExponential:
        ls = d["lengthscale"]
        if not d.get("ard", True):
            ls = ls[0] if isinstance(ls, list) else ls
        return cls(
            lengthscale=ls,
            variance=d["variance"],
            active_dims=d.get("active_dims"),
            lengthscale_bounds=d.get("lengthscale_bounds", _DEFAULTS.lengthscale_bounds),
            variance_bounds=d.get("variance_bounds", _DEFAULTS.variance_bounds),
            ard=d.get("ard", _DEFAULTS.ard),
            input_dim=d.get("input_dim"),
        )

    def __repr__(self) -> str:
        ls = np.array2string(self._lengthscale, precision=3)
        dims = "" if self.active_dims is None else f", active_dims={self.active_dims}"
        return f"SquaredExponential(variance={self._variance:.3g}, lengthscale={ls}{dims})"


def se_kernel(input_dim: int, config: SEKernelConfig | None = None) -> SquaredExponential:
    """Registry factory of kernel ``se``: the configured SE on ``input_dim`` dimensions (or on ``active_dims``)."""
    c = config or _DEFAULTS
    dim = c.input_dim if c.input_dim is not None or c.active_dims is not None else input_dim
    return SquaredExponential(
        lengthscale=c.lengthscale,
        variance=c.variance,
        active_dims=c.active_dims,
        lengthscale_bounds=c.lengthscale_bounds,
        variance_bounds=c.variance_bounds,
        ard=c.ard,
        input_dim=dim,
    )
