"""Two ARD SE processes on the same dimensions, ``f = f_1 + f_2`` (thesis outlook on reward modelling, §4.3).

One process starts with a short lengthscale (sharp changes such as lifted/not lifted), the other with a long one
(smooth variation). They start at different lengthscales because two identical components receive identical
gradients and would stay identical for ever. With standardised inputs the defaults 0.3 and 3.0 are a decade apart.
``theta`` is ``[short SE theta, long SE theta]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pydantic import Field, NonNegativeInt, PositiveFloat, PositiveInt

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import ConfigError
from prefgrasp_core.gp.kernels import SquaredExponential, Sum

__all__ = ["AdditiveSEConfig", "additive_se", "additive_se_kernel"]

Bounds = tuple[PositiveFloat, PositiveFloat]


class AdditiveSEConfig(StrictModel):
    """Parameters of kernel ``additive-se`` (natural units)."""

    active_dims: list[NonNegativeInt] | None = Field(
        None, description="input columns both processes read (default: all)"
    )
    short_lengthscale: PositiveFloat = Field(0.3, description="initial lengthscale of the sharp process")
    long_lengthscale: PositiveFloat = Field(3.0, description="initial lengthscale of the smooth process")
    short_variance: PositiveFloat = 0.5
    long_variance: PositiveFloat = 0.5
    short_lengthscale_bounds: Bounds | list[Bounds] = (1e-2, 1e2)
    long_lengthscale_bounds: Bounds | list[Bounds] = (1e-2, 1e2)
    variance_bounds: Bounds = (1e-2, 1e2)
    input_dim: PositiveInt | None = Field(
        None, description="default: the model's input dimension (unless active_dims is set)"
    )


_DEFAULTS = AdditiveSEConfig()


def additive_se(
    *,
    input_dim: int | None = None,
    active_dims: Sequence[int] | None = None,
    short_lengthscale: float = _DEFAULTS.short_lengthscale,
    long_lengthscale: float = _DEFAULTS.long_lengthscale,
    short_variance: float = _DEFAULTS.short_variance,
    long_variance: float = _DEFAULTS.long_variance,
    short_lengthscale_bounds: Any = _DEFAULTS.short_lengthscale_bounds,
    long_lengthscale_bounds: Any = _DEFAULTS.long_lengthscale_bounds,
    variance_bounds: Any = _DEFAULTS.variance_bounds,
) -> Sum:
    """``SE(short) + SE(long)`` on ``input_dim`` dimensions or on ``active_dims`` (see the module docstring)."""
    if input_dim is None and active_dims is None:
        raise ConfigError("additive_se needs input_dim or active_dims.")
    short = SquaredExponential(
        lengthscale=short_lengthscale,
        variance=short_variance,
        active_dims=active_dims,
        lengthscale_bounds=short_lengthscale_bounds,
        variance_bounds=variance_bounds,
        ard=True,
        input_dim=input_dim,
    )
    long = SquaredExponential(
        lengthscale=long_lengthscale,
        variance=long_variance,
        active_dims=active_dims,
        lengthscale_bounds=long_lengthscale_bounds,
        variance_bounds=variance_bounds,
        ard=True,
        input_dim=input_dim,
    )
    return Sum(short, long)


def additive_se_kernel(input_dim: int, config: AdditiveSEConfig | None = None) -> Sum:
    """Registry factory of kernel ``additive-se`` on ``input_dim`` dimensions (or on ``active_dims``)."""
    c = config or _DEFAULTS
    dim = c.input_dim if c.input_dim is not None or c.active_dims is not None else input_dim
    return additive_se(
        input_dim=dim,
        active_dims=c.active_dims,
        short_lengthscale=c.short_lengthscale,
        long_lengthscale=c.long_lengthscale,
        short_variance=c.short_variance,
        long_variance=c.long_variance,
        short_lengthscale_bounds=c.short_lengthscale_bounds,
        long_lengthscale_bounds=c.long_lengthscale_bounds,
        variance_bounds=c.variance_bounds,
    )
