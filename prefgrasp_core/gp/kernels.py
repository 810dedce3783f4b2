"""Composable covariance functions (kernels) for the Gaussian-process models.

The objects follow the scikit-learn kernel conventions:

* ``k(X, Y)`` returns the cross-covariance matrix (n, m); ``k(X, eval_gradient=True)`` returns
  ``(K, dK)`` with ``dK[:, :, p] = dK / dtheta_p`` of shape (n, n, P).
* ``theta`` holds the hyperparameters in **log space**, shape (P,); ``bounds`` holds their
  log-space box constraints, shape (P, 2). Hyperparameters are given and reported in natural
  units everywhere else (constructor arguments, ``to_dict``).
* ``k1 + k2`` and ``k1 * k2`` build :class:`Sum` and :class:`Product` kernels whose ``theta`` is
  the concatenation ``[k1.theta, k2.theta]``.

``to_dict``/``Kernel.from_dict`` give a JSON-safe round trip that reproduces ``K`` bit for bit.
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.spatial.distance import cdist

from prefgrasp_core.errors import ConfigError, InvalidData

__all__ = [
    "Kernel",
    "SquaredExponential",
    "Sum",
    "Product",
    "OptionKernel",
    "additive_se",
    "kernel_from_spec",
    "KERNEL_SPEC_NAMES",
]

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
    def clone_with_theta(self, theta: Any) -> "Kernel":
        """Deep copy of this kernel with ``theta`` (log space) replaced."""
        clone = copy.deepcopy(self)
        clone.theta = theta
        return clone

    def __add__(self, other: "Kernel") -> "Sum":
        if not isinstance(other, Kernel):
            return NotImplemented
        return Sum(self, other)

    def __mul__(self, other: "Kernel") -> "Product":
        if not isinstance(other, Kernel):
            return NotImplemented
        return Product(self, other)

    # ---- serialisation ---------------------------------------------------------------------
    @abstractmethod
    def to_dict(self) -> dict:
        """JSON-safe description (natural units) from which :meth:`from_dict` rebuilds the kernel."""

    @staticmethod
    def from_dict(d: dict) -> "Kernel":
        """Rebuild a kernel written by :meth:`to_dict`."""
        if not isinstance(d, dict) or "type" not in d:
            raise ConfigError(f"a kernel dict needs a 'type' entry, got {d!r}.")
        kind = d["type"]
        if kind == "se":
            return SquaredExponential._from_dict(d)
        if kind == "option":
            return OptionKernel(dim=int(d["dim"]))
        if kind in ("sum", "product"):
            k1, k2 = Kernel.from_dict(d["k1"]), Kernel.from_dict(d["k2"])
            return Sum(k1, k2) if kind == "sum" else Product(k1, k2)
        raise ConfigError(f"unknown kernel type {kind!r} in kernel dict; valid: 'se', 'option', 'sum', 'product'.")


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
        lengthscale: float | Sequence[float] | np.ndarray = 1.0,
        variance: float = 1.0,
        active_dims: Sequence[int] | None = None,
        lengthscale_bounds: Any = (1e-2, 1e2),
        variance_bounds: Any = (1e-2, 1e2),
        ard: bool = True,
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
            ls = np.full(self.input_dim, ls[0]) if ls.size == 1 else ls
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
    def _from_dict(cls, d: dict) -> "SquaredExponential":
        ls = d["lengthscale"]
        if not d.get("ard", True):
            ls = ls[0] if isinstance(ls, list) else ls
        return cls(
            lengthscale=ls,
            variance=d["variance"],
            active_dims=d.get("active_dims"),
            lengthscale_bounds=d.get("lengthscale_bounds", (1e-2, 1e2)),
            variance_bounds=d.get("variance_bounds", (1e-2, 1e2)),
            ard=d.get("ard", True),
            input_dim=d.get("input_dim"),
        )

    def __repr__(self) -> str:
        ls = np.array2string(self._lengthscale, precision=3)
        dims = "" if self.active_dims is None else f", active_dims={self.active_dims}"
        return f"SquaredExponential(variance={self._variance:.3g}, lengthscale={ls}{dims})"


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


class OptionKernel(Kernel):
    """Indicator kernel ``k(x, x') = 1 if round(x[dim]) == round(x'[dim]) else 0``; no hyperparameters.

    Multiplying it with another kernel, ``OptionKernel(dim=0) * SquaredExponential(active_dims=...)``,
    makes the latent functions of different options (column ``dim`` holds the option index)
    independent a priori, as the thesis's separate per-option reward models (§3.1) are.
    """

    def __init__(self, dim: int = 0) -> None:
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


def additive_se(
    input_dim: int | None = None,
    active_dims: Sequence[int] | None = None,
    short_lengthscale: float = 0.3,
    long_lengthscale: float = 3.0,
    short_variance: float = 0.5,
    long_variance: float = 0.5,
    short_lengthscale_bounds: Any = (1e-2, 1e2),
    long_lengthscale_bounds: Any = (1e-2, 1e2),
    variance_bounds: Any = (1e-2, 1e2),
) -> Sum:
    """Two ARD SE processes on the same dimensions, ``f = f_1 + f_2`` (thesis outlook on reward modelling).

    One process starts with a short lengthscale (sharp changes such as lifted/not lifted), the
    other with a long one (smooth variation). They start at different lengthscales because two
    identical components receive identical gradients and would stay identical for ever. With
    standardised inputs the defaults 0.3 and 3.0 are a decade apart. ``theta`` is
    ``[short SE theta, long SE theta]``.
    """
    if input_dim is None and active_dims is None:
        raise ConfigError("additive_se needs input_dim or active_dims.")
    short = SquaredExponential(
        short_lengthscale, short_variance, active_dims, short_lengthscale_bounds, variance_bounds, True, input_dim
    )
    long = SquaredExponential(
        long_lengthscale, long_variance, active_dims, long_lengthscale_bounds, variance_bounds, True, input_dim
    )
    return Sum(short, long)


KERNEL_SPEC_NAMES = ("se", "se-iso", "additive-se")

_SE_KEYS = {"lengthscale", "variance", "active_dims", "lengthscale_bounds", "variance_bounds", "ard", "input_dim"}
_ADDITIVE_KEYS = {
    "active_dims",
    "short_lengthscale",
    "long_lengthscale",
    "short_variance",
    "long_variance",
    "short_lengthscale_bounds",
    "long_lengthscale_bounds",
    "variance_bounds",
    "input_dim",
}


def kernel_from_spec(spec: str | dict, input_dim: int) -> Kernel:
    """Build a kernel from a configuration entry.

    * ``"se"``: ARD :class:`SquaredExponential` on ``input_dim`` dimensions (Eq. 2.2);
    * ``"se-iso"``: SE with one shared lengthscale;
    * ``"additive-se"``: :func:`additive_se` on ``input_dim`` dimensions;
    * a dict ``{"type": <one of the above>, **keyword arguments}``, e.g.
      ``{"type": "se", "lengthscale": 0.5, "variance_bounds": [0.1, 10]}``; a dict produced by
      :meth:`Kernel.to_dict` (types ``sum``, ``product``, ``option``) is also accepted.

    Raises:
        ConfigError: unknown name or keyword, listing the valid ones.
    """
    if isinstance(spec, str):
        spec = {"type": spec}
    if not isinstance(spec, dict):
        raise ConfigError(f"a kernel spec must be a name or a dict, got {type(spec).__name__}.")
    kind = spec.get("type")
    kwargs = {k: v for k, v in spec.items() if k != "type"}
    if kind in ("se", "se-iso"):
        unknown = set(kwargs) - _SE_KEYS
        if unknown:
            raise ConfigError(f"unknown keys {sorted(unknown)} for kernel 'se'; valid: {sorted(_SE_KEYS)}.")
        kwargs.setdefault("ard", kind == "se")
        if kwargs.get("active_dims") is None:
            kwargs.setdefault("input_dim", input_dim)
        return SquaredExponential(**kwargs)
    if kind == "additive-se":
        unknown = set(kwargs) - _ADDITIVE_KEYS
        if unknown:
            raise ConfigError(
                f"unknown keys {sorted(unknown)} for kernel 'additive-se'; valid: {sorted(_ADDITIVE_KEYS)}."
            )
        if kwargs.get("active_dims") is None:
            kwargs.setdefault("input_dim", input_dim)
        return additive_se(**kwargs)
    if kind in ("sum", "product", "option"):
        return Kernel.from_dict(spec)
    raise ConfigError(f"unknown kernel {kind!r}; valid names: {', '.join(KERNEL_SPEC_NAMES)}.")
