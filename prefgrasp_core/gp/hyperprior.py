"""Optional Gamma priors on the kernel hyperparameters of the preference GP (MAP-II, an extension of the thesis).

The hyperparameters live in log space; a prior on a natural-unit value enters the fit's objective as a
density of its logarithm (:func:`hyperprior_log_density`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from prefgrasp_core.errors import ConfigError

__all__ = ["WEAK_LENGTHSCALE_PRIOR", "dimension_scaled_lengthscale_prior", "hyperprior_log_density"]

_HYPERPRIOR_KEYS = ("lengthscale", "variance")

#: Gamma(concentration 2, rate 0.5) on every lengthscale of standardised inputs (mode 2, mean 4), the optional
#: weak prior of ``hyperprior={"lengthscale": WEAK_LENGTHSCALE_PRIOR}`` (``outcome_model.lengthscale_prior``).
#: As a density of theta = log l it is ``2 theta - 0.5 e^theta``: highest at l = 4, 2 nats per e-fold below, and
#: falling doubly exponentially above. The plain evidence of smooth utilities keeps rising along the ridge
#: l, sigma_f^2 -> inf (the linear limit), which the fit follows until sigma_f^2 reaches its bound; the prior keeps
#: the lengthscales from the far end of that ridge. Chosen on
#: seeds 100-139 of ``benchmarks/bench_preference_gp.py``'s problem (whose reported seeds are 0-4): held-out pair
#: accuracy +1.2-1.9 points at N = 25, +0.1-0.25 at N = 100-200, within +-0.02 points at N = 400-800 (random
#: and consecutive pairs, 30-40 seeds each).
WEAK_LENGTHSCALE_PRIOR = (2.0, 0.5)


def dimension_scaled_lengthscale_prior(d: int) -> tuple[float, float]:
    """Gamma(3, sqrt(2 / d)) on every lengthscale of ``d`` standardised input columns: the outcome model's default
    (``outcome_model.lengthscale_prior = "dimension-scaled"``), returned as (concentration, rate).

    Mode ``sqrt(2 d)`` (2 at d = 2, the mode of :data:`WEAK_LENGTHSCALE_PRIOR`), mean ``3 sqrt(d / 2)``. Why the
    mode grows with ``sqrt(d)``: the SE kernel sums ``d`` squared scaled distances, so for the prior to keep the
    correlation of two typical points (its complexity) as ``d`` grows, every lengthscale must grow like
    ``sqrt(d)`` (the argument of Hvarfner, Hellsten & Nardi 2024, "Vanilla Bayesian optimization performs great
    in high dimensions", whose prior is a wide log-normal). Why concentration 3: as a density of theta = log l
    it is ``3 theta - sqrt(2 / d) e^theta``, about 2 nats per unit of l / mode beyond the mode, which keeps the
    evidence of a few comparisons from switching a relevant column off (l at its upper bound, seen with the plain
    evidence from N = 100 comparisons of 6- and 10-D utilities), while an irrelevant column still gets a
    lengthscale several times the unit range. Chosen between concentration 2 and 3 (same mode) on seeds 0-2 of
    ``benchmarks/bench_preference_gp.py --issue``; the figures reported there are on seeds 10-14.
    """
    if int(d) < 1:
        raise ConfigError(f"the dimension-scaled lengthscale prior needs d >= 1 input columns, got {d}.")
    return 3.0, math.sqrt(2.0 / int(d))


def _check_hyperprior(hyperprior: Any) -> dict | None:
    if hyperprior is None:
        return None
    if not isinstance(hyperprior, dict) or not hyperprior:
        raise ConfigError(f"hyperprior must be None or a dict like {{'lengthscale': (2.4, 2.7)}}, got {hyperprior!r}.")
    out = {}
    for key, value in hyperprior.items():
        if key not in _HYPERPRIOR_KEYS:
            raise ConfigError(f"unknown hyperprior key {key!r}; valid: {', '.join(_HYPERPRIOR_KEYS)}.")
        try:
            concentration, rate = (float(v) for v in value)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"hyperprior[{key!r}] must be (concentration, rate), got {value!r}.") from exc
        if not (concentration > 0 and rate > 0 and math.isfinite(concentration) and math.isfinite(rate)):
            raise ConfigError(f"hyperprior[{key!r}] needs a positive, finite concentration and rate, got {value!r}.")
        out[key] = (concentration, rate)
    return out


def hyperprior_log_density(hyperprior: dict, names: list[str], x: Any) -> tuple[float, np.ndarray]:
    """``log p(x)`` (up to a constant) and its gradient for log-space hyperparameters ``x``.

    A Gamma(``alpha``, ``beta``) prior on a natural-unit value ``l = e^x`` is, as a density of
    ``x``, ``alpha x - beta e^x + const`` (Jacobian included), with gradient ``alpha - beta e^x``.
    It applies to the entries whose ``names`` contain a key of ``hyperprior``; entries beyond
    ``names`` (``log sigma_n``) get none.
    """
    x = np.asarray(x, dtype=float)
    log_p, grad = 0.0, np.zeros_like(x)
    for i, name in enumerate(names):
        for key, (alpha, beta) in hyperprior.items():
            if key in name:
                log_p += alpha * x[i] - beta * math.exp(x[i])
                grad[i] += alpha - beta * math.exp(x[i])
    return float(log_p), grad
