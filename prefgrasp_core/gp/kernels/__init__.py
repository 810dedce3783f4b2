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

Modules: :mod:`.base` (the interface), :mod:`.algebra` (sum, product), :mod:`.se` (Eq. 2.2, kernel ``se``),
:mod:`.option` (the option indicator), :mod:`.spec` (kernels by registered name). Kernels are a plugin kind
(``prefgrasp_register_kernels``): the additive SE kernel comes from the prefgrasp-kernels-additive plugin.
"""

from .algebra import Product, Sum
from .base import Kernel
from .option import OptionKernel
from .se import SEKernelConfig, SquaredExponential, se_kernel
from .spec import kernel_from_dict, kernel_from_spec

__all__ = [
    "Kernel",
    "SquaredExponential",
    "SEKernelConfig",
    "se_kernel",
    "Sum",
    "Product",
    "OptionKernel",
    "kernel_from_spec",
    "kernel_from_dict",
]
