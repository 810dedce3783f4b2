"""The weighted maximum-likelihood fit of a linear-Gaussian policy (Eq. 3.14, 3.12b), optionally regularised.

Deviations from the thesis, all deliberate: a ridge (on the normalised weights) keeps the solve defined
when the features are rank deficient (fewer effective samples than features, duplicate centres), and
an optional Gaussian prior on the weights centred on the current ones (``prior_weight``, the policy's
``mean_prior`` in pseudo-samples) keeps the mean where the weighted samples say little. Eq. 3.12b
corrects only for the estimated mean of the sample weights, not for the M' fitted regression
parameters; it is kept as in the thesis.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from prefgrasp_core.errors import ConfigError, InvalidData
from prefgrasp_core.gp.linalg import check_finite_1d, check_finite_2d

__all__ = ["weighted_linear_gaussian_fit"]


def weighted_linear_gaussian_fit(
    Phi: Any,
    Omega: Any,
    d: Any,
    ridge: float = 0.0,
    w_prior: Any = None,
    *,
    prior_weight: float = 0.0,
    free_columns: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted ML fit of the linear-Gaussian policy (Eq. 3.14 and Eq. 3.12b), optionally regularised.

    The mean weights minimise

        sum_i d_i ||omega_i - w^T phi_i||^2 + ridge sum_{j >= free_columns} ||w_j||^2
                                            + prior_weight ||w - w_prior||_F^2,

    i.e. w = (Phi^T D Phi + ridge P + prior_weight I)^-1 (Phi^T D Omega + prior_weight w_prior) with
    P = diag(0, ..., 0, 1, ..., 1) (the first ``free_columns`` weights, e.g. an intercept, are not
    shrunk towards 0). With ``ridge = prior_weight = 0`` this is Eq. 3.14.

    Args:
        Phi: (N, M') features; Omega: (N, d_omega) parameters; d: (N,) weights, normalised here.
        ridge: >= 0, shrinkage towards 0 (deviation from Eq. 3.14 for rank-deficient Phi).
        w_prior: (M', d_omega) weights the fit is shrunk towards with ``prior_weight`` (e.g. the
            current policy's; ignored when ``prior_weight == 0``).
        prior_weight: >= 0, in the units of the normalised weights d (sum 1): ``n0 / N_eff``
            makes ``w_prior`` count like ``n0`` samples at unit features.
        free_columns: the first ``free_columns`` weights are not penalised by the ridge (an intercept).

    Returns:
        ``(w, Sigma_omega)``: w (M', d_omega) as above and Sigma_omega (d_omega, d_omega)
        = sum_i d_i r_i r_i^T / (1 - sum_i d_i^2) with residuals r_i = omega_i - w^T phi(s_i).
        If one sample carries (numerically) all the weight the denominator is floored at 1e-12;
        the caller's eigenvalue floor keeps Sigma PD. If the fit is not regularised and
        Phi^T D Phi is singular, the minimum-norm weighted least-squares solution is returned.
    """
    Phi, Omega, d, ridge, prior_weight, w_prior = _check_fit_inputs(Phi, Omega, d, ridge, w_prior, prior_weight)
    k = Phi.shape[1]
    d = d / np.sum(d)
    # Solve the regularised normal equations as the equivalent augmented least-squares problem
    # [sqrt(D) Phi; sqrt(ridge) P; sqrt(prior_weight) I] w = [sqrt(D) Omega; 0; sqrt(prior_weight) w_prior]:
    # an SVD solve that avoids squaring the (often poor) condition number of the RBF features.
    sqrt_d = np.sqrt(d)[:, None]
    penalty = np.full(k, math.sqrt(ridge))
    penalty[:free_columns] = 0.0  # e.g. the bias: an unpenalised intercept (see ContextualREPS, free_bias)
    A_rows, B_rows = [sqrt_d * Phi, np.diag(penalty)], [sqrt_d * Omega, np.zeros((k, Omega.shape[1]))]
    if prior_weight > 0.0:
        A_rows.append(math.sqrt(prior_weight) * np.eye(k))
        B_rows.append(math.sqrt(prior_weight) * w_prior)
    w = np.linalg.lstsq(np.vstack(A_rows), np.vstack(B_rows), rcond=None)[0]
    resid = Omega - Phi @ w
    denom = max(1.0 - float(np.sum(d**2)), 1e-12)
    Sigma = (resid * d[:, None]).T @ resid / denom
    return w, 0.5 * (Sigma + Sigma.T)


def _check_fit_inputs(Phi: Any, Omega: Any, d: Any, ridge: float, w_prior: Any, prior_weight: float):
    Phi = check_finite_2d(Phi, "Phi")
    Omega = check_finite_2d(Omega, "Omega")
    d = check_finite_1d(d, "d", length=Phi.shape[0])
    if Omega.shape[0] != Phi.shape[0]:
        raise InvalidData(f"Omega has {Omega.shape[0]} rows but Phi has {Phi.shape[0]}.")
    if np.any(d < 0.0) or not np.sum(d) > 0.0:
        raise InvalidData("sample weights d must be non-negative with a positive sum.")
    ridge, prior_weight = float(ridge), float(prior_weight)
    if not (math.isfinite(ridge) and ridge >= 0.0 and math.isfinite(prior_weight) and prior_weight >= 0.0):
        raise ConfigError(f"ridge and prior_weight must be finite and >= 0, got {ridge} and {prior_weight}.")
    k = Phi.shape[1]
    if prior_weight > 0.0:
        if w_prior is None:
            raise InvalidData("prior_weight > 0 needs w_prior, the weights to shrink towards.")
        w_prior = check_finite_2d(w_prior, "w_prior")
        if w_prior.shape != (k, Omega.shape[1]):
            raise InvalidData(f"w_prior must have shape ({k}, {Omega.shape[1]}), got {w_prior.shape}.")
    return Phi, Omega, d, ridge, prior_weight, w_prior
