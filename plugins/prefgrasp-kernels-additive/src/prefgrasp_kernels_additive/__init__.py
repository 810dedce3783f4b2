"""The additive SE kernel ``additive-se`` (thesis §4.3: a short- and a long-lengthscale process summed)."""

from .kernel import AdditiveSEConfig, additive_se, additive_se_kernel

__all__ = ["AdditiveSEConfig", "additive_se", "additive_se_kernel"]
