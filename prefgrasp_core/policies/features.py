"""Radial-basis context features phi(s) for the contextual lower-level policies (Eq. 3.12).

The m-th feature is the squared-exponential kernel of Eq. 2.2 with one scalar bandwidth,
evaluated between the context and the m-th context centre s_m,

    phi_m(s) = variance * exp(-0.5 * ||(s - s_m) / scale||^2 / bandwidth^2),

where ``variance`` is sigma_f^2 of Eq. 2.2 and ``scale`` (ds,) is a fixed per-dimension input
scaling (e.g. the spread of the observed contexts). The scaling is an addition to the thesis:
it lets one scalar bandwidth serve contexts whose dimensions have different units. With
``bias=True`` a constant feature 1 is prepended (first column), so that a policy mean
phi(s)^T w can represent a context-independent offset exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from prefgrasp_core.errors import ConfigError, InvalidData
from prefgrasp_core.gp.linalg import check_finite_2d

__all__ = ["RBFContextFeatures"]


class RBFContextFeatures:
    """Squared-exponential features of M context centres, optionally with a leading bias.

    Settings are keyword-only and, except ``scale``, have no default: the lower-policy config
    (``components.lower.CREPSConfig``) owns them.

    Args:
        centres: (M, ds) context centres s_m.
        bandwidth: scalar bandwidth ell > 0, in units of ``scale``.
        variance: sigma_f^2 > 0, the value of every RBF feature at its own centre.
        bias: prepend a constant feature 1.
        scale: (ds,) positive per-dimension input scaling; ``None`` means 1 for every dimension.
    """

    def __init__(
        self,
        centres: Any,
        *,
        bandwidth: float,
        variance: float,
        bias: bool,
        scale: Any = None,
    ) -> None:
        centres = check_finite_2d(centres, "centres")
        bandwidth = float(bandwidth)
        variance = float(variance)
        if not (np.isfinite(bandwidth) and bandwidth > 0.0):
            raise ConfigError(f"bandwidth must be a positive finite number, got {bandwidth}.")
        if not (np.isfinite(variance) and variance > 0.0):
            raise ConfigError(f"variance must be a positive finite number, got {variance}.")
        ds = centres.shape[1]
        if scale is None:
            scale_arr = np.ones(ds)
        else:
            scale_arr = np.asarray(scale, dtype=float).reshape(-1)
            if scale_arr.shape != (ds,):
                raise InvalidData(
                    f"scale must have one entry per context dimension ({ds}), got shape {np.shape(scale)}."
                )
            if not np.all(np.isfinite(scale_arr)) or np.any(scale_arr <= 0.0):
                raise InvalidData(f"scale entries must be positive and finite, got {scale_arr.tolist()}.")
        self.centres = centres
        self.bandwidth = bandwidth
        self.variance = variance
        self.bias = bool(bias)
        self.scale = scale_arr

    @property
    def n_centres(self) -> int:
        return int(self.centres.shape[0])

    @property
    def context_dim(self) -> int:
        return int(self.centres.shape[1])

    @property
    def n_features(self) -> int:
        """M + 1 with a bias feature, M without."""
        return self.n_centres + int(self.bias)

    def __call__(self, S: Any) -> np.ndarray:
        """Feature matrix Phi (n, M + bias) of contexts S (n, ds); row i is phi(s_i)^T."""
        S = check_finite_2d(S, "S")
        if S.shape[1] != self.context_dim:
            raise InvalidData(
                f"S has {S.shape[1]} context dimensions but the features were built for {self.context_dim}."
            )
        Z = S / self.scale
        C = self.centres / self.scale
        sq = np.sum(Z**2, axis=1)[:, None] + np.sum(C**2, axis=1)[None, :] - 2.0 * Z @ C.T
        sq = np.maximum(sq, 0.0)  # the expanded square can dip below 0 by rounding
        rbf = self.variance * np.exp(-0.5 * sq / self.bandwidth**2)
        if self.bias:
            return np.hstack([np.ones((S.shape[0], 1)), rbf])
        return rbf

    @classmethod
    def from_contexts(
        cls,
        S: Any,
        *,
        n_centres: int,
        bandwidth: float,
        rng: np.random.Generator,
        variance: float,
        bias: bool,
    ) -> RBFContextFeatures:
        """Features centred on a random subset of observed contexts S (n, ds).

        Centres are drawn without replacement, or with replacement only when ``n < n_centres``
        (duplicate centres then give identical feature columns; the ridge of the policy fit
        copes with that). ``scale`` is the per-dimension standard deviation of S, with 1 for
        dimensions that do not vary.
        """
        S = check_finite_2d(S, "S")
        n_centres = int(n_centres)
        if n_centres < 1:
            raise ConfigError(f"n_centres must be at least 1, got {n_centres}.")
        n = S.shape[0]
        idx = rng.choice(n, size=n_centres, replace=n < n_centres)
        std = S.std(axis=0)
        scale = np.where(std > 1e-12 * np.maximum(1.0, np.abs(S.mean(axis=0))), std, 1.0)
        return cls(S[idx], bandwidth=bandwidth, variance=variance, bias=bias, scale=scale)

    def to_dict(self) -> dict:
        return {
            "type": "RBFContextFeatures",
            "centres": self.centres.tolist(),
            "bandwidth": self.bandwidth,
            "variance": self.variance,
            "bias": self.bias,
            "scale": self.scale.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> RBFContextFeatures:
        try:
            return cls(
                centres=d["centres"],
                bandwidth=d["bandwidth"],
                # files written before these settings existed: the values those versions used
                variance=d.get("variance", 1.0),
                bias=d.get("bias", True),
                scale=d.get("scale"),
            )
        except KeyError as exc:
            raise InvalidData(f"RBFContextFeatures dict is missing the key {exc}.") from exc

    def __repr__(self) -> str:
        return (
            f"RBFContextFeatures(n_centres={self.n_centres}, context_dim={self.context_dim}, "
            f"bandwidth={self.bandwidth:g}, variance={self.variance:g}, bias={self.bias})"
        )
