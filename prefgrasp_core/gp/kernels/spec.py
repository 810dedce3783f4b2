"""Kernels by name: configuration entries resolved through the component registry, and the JSON form of
:meth:`Kernel.to_dict` read back."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from prefgrasp_core.errors import ConfigError

from .algebra import Product, Sum
from .base import Kernel
from .option import OptionKernel
from .se import SquaredExponential

__all__ = ["kernel_from_spec", "kernel_from_dict"]

_COMPOSITES = ("sum", "product", "option")


def kernel_from_dict(d: dict) -> Kernel:
    """Rebuild a kernel written by :meth:`Kernel.to_dict` (types ``se``, ``option``, ``sum``, ``product``)."""
    if not isinstance(d, dict) or "type" not in d:
        raise ConfigError(f"a kernel dict needs a 'type' entry, got {d!r}.")
    kind = d["type"]
    if kind == "se":
        return SquaredExponential._from_dict(d)
    if kind == "option":
        return OptionKernel(dim=int(d["dim"]))
    if kind in ("sum", "product"):
        k1, k2 = kernel_from_dict(d["k1"]), kernel_from_dict(d["k2"])
        return Sum(k1, k2) if kind == "sum" else Product(k1, k2)
    raise ConfigError(f"unknown kernel type {kind!r} in kernel dict; valid: 'se', 'option', 'sum', 'product'.")


def kernel_from_spec(spec: str | Mapping[str, Any], input_dim: int, registry=None) -> Kernel:
    """Build a kernel from a configuration entry on ``input_dim`` dimensions.

    ``spec`` is a registered kernel's name (``"se"``, the ARD SE of Eq. 2.2; ``"additive-se"`` from the
    prefgrasp-kernels-additive plugin; ...) or a table ``{"type": name, **its parameters}``, e.g.
    ``{"type": "se", "lengthscale": 0.5, "variance_bounds": [0.1, 10]}``, validated by the kernel's config model
    exactly as a config file's ``kernel = ...`` is. A dict written by :meth:`Kernel.to_dict` of a composite (types
    ``sum``, ``product``, ``option``) is read back as it is.

    Raises:
        PluginNotFound / PluginNotInstalled: no installed plugin registers that kernel (the message names the
            installed ones, or the pip command of a known plugin that provides it).
        ConfigError: a parameter the kernel's config model refuses.
    """
    if isinstance(spec, Mapping) and spec.get("type") in _COMPOSITES:
        return kernel_from_dict(dict(spec))
    from prefgrasp_core.component_spec import resolve_component

    return resolve_component("kernels", spec, registry=registry, path="kernel").build(input_dim)
