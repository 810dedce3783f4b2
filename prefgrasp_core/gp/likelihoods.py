r"""Per-comparison likelihoods of the preference GP, in the scaled latent difference ``z = d / s``.

A comparison is a row ``[i, j]`` of the (M, 2) array the Laplace code works on, ``d = f_i - f_j`` (``A f``
with the signed incidence matrix ``A``). A strict row says "i better than j", a *tie* row "i and j are
equal" (symmetric in ``i, j``); a boolean mask ``tie`` (M,) tells them apart, so both kinds share the
incidence algebra ``grad log p = A^T r / s``, ``Gamma = A^T diag(h / s^2) A``. Each likelihood returns,
per row, ``log p``, ``r = d log p / dz``, ``h = -d^2 log p / dz^2`` and ``h' = dh/dz`` (what the evidence
gradient needs); all are log-concave, so ``h >= 0`` and ``Gamma`` is PSD.

* ``probit`` (Thurstone, Eq. 2.7, the default): ``Phi(z)``, ``s = sqrt(2) sigma_n``, ``h`` in (0, 1).
* ``logit`` (Bradley-Terry): ``sigmoid(z)``, ``s = (sqrt(pi) / 2) sigma_n``. The scale makes the
  slope at ``d = 0`` equal to the probit's, ``1 / (2 sqrt(pi) sigma_n)``, and with it the curvature
  ``h / s^2 = 1 / (pi sigma_n^2)`` there: the two agree for small differences, the logit has the heavier
  tails (a surprising answer is penalised linearly instead of quadratically). ``h = sigma(z) sigma(-z)``
  in (0, 1/4].
* ordinal probit with a *tie band* ``delta`` (latent units, the units of ``f`` and ``sigma_n``;
  ``b = delta / s``): a tie has likelihood ``Phi(b - z) - Phi(-b - z)`` (the noisy difference fell inside
  ``(-delta, delta)``) and a strict preference ``Phi(z - b)`` (it cleared the band). The tie term is
  evaluated as ``log`` of a difference of normal CDFs from the tail the pair lies in
  (:func:`log_ndtr_diff`), so neither side underflows; its ``h = 1 - Var[t | -b - z < t < b - z]`` for a
  standard normal ``t`` lies in (0, 1). ``delta -> 0`` gives the probit back.

A likelihood with a band also gives the derivatives in ``b`` (``l_b``, ``r_b``, ``h_b``) that the
evidence gradient with respect to ``log delta`` needs (:mod:`prefgrasp_core.gp.evidence`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import expit, log_expit, log_ndtr, ndtr

from prefgrasp_core.errors import ConfigError
from prefgrasp_core.gp.probit import _probit_terms, predictive_preference

__all__ = ["LIKELIHOODS", "Likelihood", "PROBIT", "RowLikelihood", "log_ndtr_diff"]

LIKELIHOODS = ("probit", "logit")
_LN2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_LOGIT_SCALE = 0.5 * math.sqrt(math.pi)  # s / sigma_n of the logit: the probit's slope at d = 0
_PANELS, _PANEL_NODES = 8, 24  # composite Gauss-Legendre rule of the predictive integrals on [-1, 1]
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_PANEL_NODES)
_QUAD_X = (np.arange(_PANELS)[:, None] * 2.0 + 1.0 + _GL_X[None, :]).ravel() / _PANELS - 1.0
_QUAD_W = np.tile(_GL_W, _PANELS) / _PANELS
_GAUSS_REACH = 8.5  # predictive standard deviations the integrals cover
_LIK_REACH = {"probit": 12.0, "logit": 30.0}  # scales s beyond the band where p(answer | d) is 0 or 1


def _log1mexp(x: np.ndarray) -> np.ndarray:
    """``log(1 - exp(x))`` for ``x <= 0``, accurate at both ends (Maechler 2012)."""
    with np.errstate(divide="ignore"):
        return np.where(x > -_LN2, np.log(-np.expm1(np.minimum(x, 0.0))), np.log1p(-np.exp(np.minimum(x, -_LN2))))


def log_ndtr_diff(hi: Any, lo: Any) -> np.ndarray:
    """``log(Phi(hi) - Phi(lo))`` for ``hi > lo``, from the lower tail when ``lo <= 0``, else from the upper
    tail (``Phi(-lo) - Phi(-hi)``), so that pairs far in either tail neither underflow nor cancel."""
    hi, lo = np.asarray(hi, dtype=float), np.asarray(lo, dtype=float)
    upper = lo > 0.0
    a = np.where(upper, -lo, hi)
    c = np.where(upper, -hi, lo)
    log_a = log_ndtr(a)
    return log_a + _log1mexp(log_ndtr(c) - log_a)


def _tie_terms(z: np.ndarray, b: float):
    """Tie rows: ``log(Phi(b - z) - Phi(-b - z))`` with ``r, h, h'`` in ``z`` and ``l_b, r_b, h_b`` in ``b``.

    With ``u1 = b - z``, ``u2 = -b - z``, ``D = Phi(u1) - Phi(u2)`` and ``rho_i = phi(u_i) / D``:
    ``r = rho2 - rho1``, ``h = u1 rho1 - u2 rho2 + r^2``, ``h' = r + u1^2 rho1 - u2^2 rho2 + r^3 - 3 r h``;
    ``l_b = rho1 + rho2``, ``r_b = u1 rho1 + u2 rho2 - l_b r``,
    ``h_b = l_b - u1^2 rho1 - u2^2 rho2 - l_b (u1 rho1 - u2 rho2) + 2 r r_b``.
    """
    u1, u2 = b - z, -b - z
    log_d = log_ndtr_diff(u1, u2)
    rho1 = np.exp(-0.5 * u1 * u1 - _HALF_LOG_2PI - log_d)
    rho2 = np.exp(-0.5 * u2 * u2 - _HALF_LOG_2PI - log_d)
    r = rho2 - rho1
    m1 = u1 * rho1 - u2 * rho2
    h = m1 + r * r
    q = u1 * u1 * rho1 - u2 * u2 * rho2
    dh = r + q + r**3 - 3.0 * r * h
    l_b = rho1 + rho2
    r_b = u1 * rho1 + u2 * rho2 - l_b * r
    h_b = l_b - (u1 * u1 * rho1 + u2 * u2 * rho2) - l_b * m1 + 2.0 * r * r_b
    return log_d, r, np.clip(h, 0.0, 1.0), dh, l_b, r_b, h_b


def _logit_terms(z: np.ndarray):
    """``log sigmoid(z)``, ``r = sigmoid(-z)``, ``h = sigmoid(z) sigmoid(-z)`` and
    ``h' = h (sigmoid(-z) - sigmoid(z))``."""
    p, q = expit(z), expit(-z)
    h = p * q
    return log_expit(z), q, h, h * (q - p)


@dataclass(frozen=True)
class Likelihood:
    """A per-comparison likelihood: ``kind`` (``"probit"`` or ``"logit"``) and an optional tie band.

    Attributes:
        kind: ``"probit"`` (Eq. 2.7) or ``"logit"`` (Bradley-Terry), see the module docs for the scales.
        tie_band: ``delta`` > 0 in latent units: the ordinal probit with a tie outcome; ``None``: the
            two-outcome model (only a probit can carry a band).
    """

    kind: str = "probit"
    tie_band: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in LIKELIHOODS:
            raise ConfigError(f"likelihood must be one of {LIKELIHOODS}, got {self.kind!r}.")
        if self.tie_band is not None:
            band = float(self.tie_band)
            if not (math.isfinite(band) and band > 0.0):
                raise ConfigError(f"tie_band must be finite and > 0 (latent units), got {self.tie_band!r}.")
            if self.kind != "probit":
                raise ConfigError(
                    f"the tie band is an ordinal probit; likelihood {self.kind!r} has no tie outcome "
                    "(use likelihood = 'probit' to model ties, or ties = 'drop')."
                )
            object.__setattr__(self, "tie_band", band)

    @property
    def plain(self) -> bool:
        """Today's two-outcome probit, whose arithmetic the Laplace code keeps exactly."""
        return self.kind == "probit" and self.tie_band is None

    @property
    def n_outcomes(self) -> int:
        """Answers the likelihood distinguishes: 2 (first, second) or 3 (and equal)."""
        return 2 if self.tie_band is None else 3

    def scale(self, noise: float) -> float:
        """``s`` of ``z = d / s``: ``sqrt(2) sigma_n`` (probit), ``(sqrt(pi) / 2) sigma_n`` (logit)."""
        return math.sqrt(2.0) * noise if self.kind == "probit" else _LOGIT_SCALE * noise

    def bind(self, tie: np.ndarray | None, noise: float) -> RowLikelihood:
        """This likelihood on rows with the tie mask ``tie`` (M,) (None: all strict) at noise ``sigma_n``."""
        if tie is not None and self.tie_band is None and np.any(tie):
            raise ConfigError("tie rows need a likelihood with a tie band (ties = 'model').")
        return RowLikelihood(self, None if tie is None or not np.any(tie) else np.asarray(tie, bool), noise)

    # ---- predictive ---------------------------------------------------------------------------------
    def answer_probs(self, d: np.ndarray, noise: float) -> np.ndarray:
        """``p(answer | d)`` (..., n_outcomes) for latent differences ``d``: first, second (and equal)."""
        s = self.scale(noise)
        z = np.asarray(d, dtype=float) / s
        if self.kind == "logit":
            return np.stack([expit(z), expit(-z)], axis=-1)
        if self.tie_band is None:
            return np.stack([ndtr(z), ndtr(-z)], axis=-1)
        b = self.tie_band / s
        return np.stack([ndtr(z - b), ndtr(-z - b), np.exp(log_ndtr_diff(b - z, -b - z))], axis=-1)

    def predictive(self, mean_diff: Any, var_diff: Any, noise: float) -> np.ndarray:
        """Predictive answer probabilities (q, n_outcomes) for ``d ~ N(mean_diff, var_diff)`` (Eq. 3.6).

        Probit: ``p(first) = Phi((mu - delta) / sqrt(s^2 + v))``, ``p(second) = Phi((-mu - delta) / sqrt(s^2 + v))``
        (``delta = 0`` without a band), the rest is ``p(equal)``. Logit: ``E sigmoid(d / s)`` by quadrature
        (:meth:`_expectation`).
        """
        mu = np.atleast_1d(np.asarray(mean_diff, dtype=float))
        v = np.maximum(np.atleast_1d(np.asarray(var_diff, dtype=float)), 0.0)
        if self.kind == "logit":
            return self._expectation(mu, v, noise, entropy=False)
        if self.tie_band is None:
            p = predictive_preference(mu, v, noise)
            return np.stack([p, 1.0 - p], axis=-1)
        c = np.sqrt(self.scale(noise) ** 2 + v)
        lo, hi = (-self.tie_band - mu) / c, (self.tie_band - mu) / c
        return np.stack([ndtr(-hi), ndtr(lo), np.exp(log_ndtr_diff(hi, lo))], axis=-1)

    def expected_entropy(self, mean_diff: Any, var_diff: Any, noise: float) -> np.ndarray:
        """``E_d H[p(answer | d)]`` (q,) in nats for ``d ~ N(mean_diff, var_diff)`` (the second term of BALD)."""
        mu = np.atleast_1d(np.asarray(mean_diff, dtype=float))
        v = np.maximum(np.atleast_1d(np.asarray(var_diff, dtype=float)), 0.0)
        return self._expectation(mu, v, noise, entropy=True)

    def _expectation(self, mu: np.ndarray, v: np.ndarray, noise: float, entropy: bool) -> np.ndarray:
        """``E_d g(d)``, ``d ~ N(mu, v)``, for ``g = H[p(. | d)]`` (q,) or ``g = p(. | d)`` (q, n_outcomes).

        ``p(answer | d)`` is 0 or 1 outside ``|d| <= delta + c s`` (``c`` = 12 probit, 30 logit), so the
        integral is composite Gauss-Legendre (8 panels of 24 nodes) over that window intersected with
        ``mu -+ 8.5 sqrt(v)``; the
        Gaussian mass beyond the window's ends is added with the answer it gives there. ``v = 0`` evaluates
        ``g(mu)``.
        """
        s = self.scale(noise)
        reach = (self.tie_band or 0.0) + _LIK_REACH[self.kind] * s
        sd = np.sqrt(v)
        lo = np.maximum(mu - _GAUSS_REACH * sd, -reach)
        hi = np.maximum(np.minimum(mu + _GAUSS_REACH * sd, reach), lo)
        half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
        d = mid[:, None] + half[:, None] * _QUAD_X[None, :]  # (q, nodes)
        safe_sd = np.where(sd > 0.0, sd, 1.0)
        dens = np.exp(-0.5 * ((d - mu[:, None]) / safe_sd[:, None]) ** 2 - _HALF_LOG_2PI) / safe_sd[:, None]
        weights = dens * half[:, None] * _QUAD_W[None, :]  # (q, nodes)
        probs = self.answer_probs(d, noise)  # (q, nodes, k)
        point = sd == 0.0
        if entropy:
            g = _entropy(probs)
            out = np.sum(weights * g, axis=1)
            return np.where(point, _entropy(self.answer_probs(mu, noise)), out)
        out = np.einsum("qn,qnk->qk", weights, probs)
        # Gaussian mass beyond the window: there the first (above) or second (below) answer is certain
        above = np.where(point, 0.0, ndtr((mu - hi) / safe_sd))
        below = np.where(point, 0.0, ndtr((lo - mu) / safe_sd))
        out[:, 0] += above
        out[:, 1] += below
        out = np.where(point[:, None], self.answer_probs(mu, noise), out)
        return np.clip(out, 0.0, 1.0)


def _entropy(p: np.ndarray) -> np.ndarray:
    """Entropy (nats) over the last axis, ``0 log 0 = 0``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0.0, -p * np.log(np.where(p > 0.0, p, 1.0)), 0.0)
    return np.sum(terms, axis=-1)


#: Today's likelihood: the two-outcome Thurstone probit of Eq. 2.7.
PROBIT = Likelihood()


@dataclass(frozen=True)
class RowLikelihood:
    """A :class:`Likelihood` bound to the rows of one problem (their tie mask) and to ``sigma_n``.

    ``tie`` is None when every row is strict. For the plain probit every method is exactly today's
    arithmetic (``log_ndtr(z)``, :func:`~prefgrasp_core.gp.probit._probit_terms`, ``S(0) = M log 2``).
    """

    likelihood: Likelihood
    tie: np.ndarray | None
    noise: float

    @property
    def s(self) -> float:
        return self.likelihood.scale(self.noise)

    @property
    def b(self) -> float:
        """The band in units of ``z``: ``delta / s`` (0 without a band)."""
        band = self.likelihood.tie_band
        return 0.0 if band is None else band / self.s

    def _tie_rows(self, m: int) -> np.ndarray:
        return np.zeros(m, dtype=bool) if self.tie is None else self.tie

    def log_lik(self, z: np.ndarray) -> np.ndarray:
        """``log p`` per row (M,)."""
        return self.terms(z)[0] if not self.likelihood.plain else log_ndtr(z)

    def terms(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(log p, r, h, h')`` per row (M,), derivatives in ``z``."""
        lik = self.likelihood
        if lik.plain:
            return _probit_terms(z)
        if lik.kind == "logit":
            return _logit_terms(z)
        out = [np.empty_like(z) for _ in range(4)]
        tie = self._tie_rows(z.shape[0])
        strict = ~tie
        b = self.b
        for dst, src in zip(out, _probit_terms(z[strict] - b), strict=True):
            dst[strict] = src
        for dst, src in zip(out, _tie_terms(z[tie], b)[:4], strict=True):
            dst[tie] = src
        return out[0], out[1], out[2], out[3]

    def band_terms(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(d log p / db, dr / db, dh / db)`` per row (M,) (a strict row is the probit at ``z - b``)."""
        tie = self._tie_rows(z.shape[0])
        strict = ~tie
        out = [np.empty_like(z) for _ in range(3)]
        _, r, h, dh = _probit_terms(z[strict] - self.b)
        out[0][strict], out[1][strict], out[2][strict] = -r, h, -dh
        tie_terms = _tie_terms(z[tie], self.b)
        out[0][tie], out[1][tie], out[2][tie] = tie_terms[4:]
        return out[0], out[1], out[2]

    def cold_objective(self, m: int) -> float:
        """``S(f = 0) = -sum_k log p_k(0)``: ``M log 2`` for the two-outcome likelihoods."""
        if self.likelihood.tie_band is None:
            return m * _LN2
        return float(-np.sum(self.terms(np.zeros(m))[0]))

    def extend(self, m: int, new_tie: np.ndarray) -> RowLikelihood:
        """The same likelihood on these ``m`` rows followed by rows with the tie mask ``new_tie`` (k,)."""
        new_tie = np.asarray(new_tie, dtype=bool)
        if self.tie is None and not np.any(new_tie):
            return self
        return self.likelihood.bind(np.concatenate([self._tie_rows(m), new_tie]), self.noise)

    def subset(self, rows: np.ndarray) -> RowLikelihood:
        """The same likelihood on a subset ``rows`` of the rows."""
        return self if self.tie is None else self.likelihood.bind(self.tie[rows], self.noise)

    def with_noise(self, noise: float) -> RowLikelihood:
        return self if noise == self.noise else RowLikelihood(self.likelihood, self.tie, noise)
