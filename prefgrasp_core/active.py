r"""Stream-based active learning for preference queries (thesis §3.1.2, Eq. 3.7).

A new pair of outcomes ``(a, b)`` is shown to the human only if the expected information gain

.. math:: \mathrm{EIG}(a, b) = p(a \succ b | D)\, \mathrm{KL}(q_{a \succ b} \,\|\, q)
          + p(b \succ a | D)\, \mathrm{KL}(q_{b \succ a} \,\|\, q) > \lambda     \tag{3.7}

where ``q`` is the Laplace posterior over the latent rewards of all ``n`` outcomes given the
current preferences, ``q_{a > b}`` the Laplace posterior after adding ``a > b`` (each a
warm-started Newton solve), and ``p(a > b | D)`` the predictive preference of Eq. 3.6.

Units and scale
---------------
All values are in **nats**. For an exact posterior the expected KL is the mutual information
between the answer and the latent reward, which is at most the entropy of a binary answer,
``ln 2 ~ 0.693`` nats (1 bit). The Laplace posteriors are only Gaussian approximations (the
"after" posterior is re-centred at its own MAP with its own Hessian), so the Laplace KL is not
bounded by ``ln 2`` and can exceed it, for example when an answer contradicts a confident model.
The thesis's thresholds ``lambda = 0.3 / 0.5 / 0.9`` are read as nats of exactly this
Laplace-KL criterion, i.e. as the thesis's own numbers; ``0.9 > ln 2`` only makes sense because
of that. :func:`bald_information_gain` gives the bounded alternative (Houlsby et al. 2011):
the mutual information between the answer and the latent utility difference under the
Gaussian predictive, always in ``[0, ln 2]``.

Likelihoods and "equal" answers
-------------------------------
Both criteria use the model's likelihood (:mod:`prefgrasp_core.gp.likelihoods`). With a tie band (the
outcome model's data hold "equal" answers) a question has three outcomes, first, second and equal, and
both criteria sum over all three: Eq. 3.7 adds ``p(a = b | D) KL(q_{a = b} || q)`` (a third Laplace
solve, the tie appended as a tie row), and the mutual information is taken over the three-valued
answer, at most ``ln 3`` nats (``log2 3 ~ 1.58`` bits): an answer that may be "equal" tells more than a
forced choice. Without ties, and for the logit, the answer is two-valued as above.

KL in M-space
-------------
With ``q0 = N(f0, S0)``, ``q1 = N(f1, S1)``, ``S_i = (K^-1 + L_i^T L_i)^-1``,
``B_i = I + L_i K L_i^T`` (M_i, M_i) and ``d = f0 - f1``:

.. math:: 2\,\mathrm{KL}(q_1 \| q_0) = \mathrm{tr}(B_1^{-1}) - M_1
          + \mathrm{tr}(L_0 S_1 L_0^T) + (a_0 - a_1)^T d + \|L_0 d\|^2
          + \log|B_1| - \log|B_0|,

using ``tr(K^-1 S1) = n - M1 + tr(B1^-1)``, ``d^T K^-1 d = (a0 - a1)^T d`` (``f = K a``),
``log|S0| - log|S1| = log|B1| - log|B0|`` and
``L0 S1 L0^T = L0 K L0^T - (chol(B1)^-1 L1 K L0^T)^T (chol(B1)^-1 L1 K L0^T)``. No ``n x n``
inverse is formed; the dimension ``n`` cancels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from scipy.special import log_ndtr, ndtr

from prefgrasp_core.errors import ConfigError, InvalidData, InvalidPreference
from prefgrasp_core.gp.laplace import laplace_add_pairs, laplace_posterior, laplace_predictive
from prefgrasp_core.gp.laplace_state import LaplaceState
from prefgrasp_core.gp.likelihoods import PROBIT, Likelihood, _entropy
from prefgrasp_core.gp.probit import pair_cross_gram, predictive_preference
from prefgrasp_core.validation import as_pairs, as_ties

__all__ = [
    "InfoGain",
    "expected_information_gain",
    "laplace_kl",
    "bald_information_gain",
    "expected_utility_of_best",
    "ask",
]

_LN2 = math.log(2.0)
_QUOTIENT_GUARD = 1e-2  # w1 / w0 below which a KL trace term is computed directly


@dataclass(frozen=True)
class InfoGain:
    """Expected information gain of a query (Eq. 3.7), in nats.

    Attributes:
        value: ``p_first * kl_first + (1 - p_first) * kl_second`` (plus ``p_tie * kl_tie`` with a tie band,
            where ``p_first + p_second + p_tie = 1``).
        p_first: predictive probability ``p(a > b | D)`` (Eq. 3.6) of the candidate's first item winning.
        kl_first: ``KL(q_{a > b} || q)``. kl_second: ``KL(q_{b > a} || q)``.
        p_tie, kl_tie: the "equal" answer's probability and ``KL(q_{a = b} || q)`` (0 without a tie band).
    """

    value: float
    p_first: float
    kl_first: float
    kl_second: float
    p_tie: float = 0.0
    kl_tie: float = 0.0


def laplace_kl(K: np.ndarray, after: LaplaceState, before: LaplaceState) -> float:
    """``KL(after || before)`` between two Laplace posteriors that share the prior ``K`` (n, n).

    Computed in M-space (module docstring); clipped at 0 against round-off. When ``after``'s
    pairs extend ``before``'s (the active-learning case) one triangular solve suffices
    (:func:`_nested_trace`).
    """
    if after.n_points != before.n_points or K.shape != (after.n_points, after.n_points):
        raise InvalidData(
            f"laplace_kl needs two posteriors over the same {K.shape[0]} points, got "
            f"{after.n_points} and {before.n_points}."
        )
    d = before.f - after.f
    total = float((before.a - after.a) @ d)
    m0, m1 = before.n_pairs, after.n_pairs
    if m0:
        Ld = before.sqrt_w * (d[before.pairs[:, 0]] - d[before.pairs[:, 1]])
        total += float(Ld @ Ld) - before.logdet_B
    if m1:
        total += after.logdet_B
    if m1 and m1 >= m0 and np.array_equal(after.pairs[:m0], before.pairs) and _same_kinds(after, before):
        total += _nested_trace(after, before)
        return max(0.5 * total, 0.0)
    if m1:
        inv_chol1, info = scipy.linalg.lapack.dtrtri(after.chol_B, lower=1)
        if info != 0:
            raise InvalidData(f"the Cholesky factor of B is singular (LAPACK info {info}).")
        total += float(np.sum(inv_chol1 * inv_chol1)) - m1  # tr(B1^-1)
    if m0:
        total += float(np.sum(before.w * np.diag(before.gram)))  # tr(L0 K L0^T)
        if m1:
            cross = after.sqrt_w[:, None] * pair_cross_gram(K, after.pairs, before.pairs) * before.sqrt_w[None, :]
            V = scipy.linalg.solve_triangular(after.chol_B, cross, lower=True, check_finite=False)
            total -= float(np.sum(V * V))
    return max(0.5 * total, 0.0)


def _same_kinds(after: LaplaceState, before: LaplaceState) -> bool:
    """Whether ``before``'s rows are the same kinds (strict or tie) as the first rows of ``after``."""
    if before.tie is None:
        return after.tie is None or not np.any(after.tie[: before.n_pairs])
    return after.tie is not None and np.array_equal(after.tie[: before.n_pairs], before.tie)


def _nested_trace(after: LaplaceState, before: LaplaceState) -> float:
    r"""``tr(P0 S1) - n = tr((Gamma_0 - Gamma_1) S1)`` when ``after.pairs`` starts with ``before.pairs``.

    With ``P0 = P1 + Gamma_0 - Gamma_1`` and both ``Gamma = A^T diag(w) A`` on the rows of ``A1``
    (``w0 = 0`` on the new rows) the trace is ``sum_k (w0_k - w1_k) (A1 S1 A1^T)_kk``. Since
    ``w1_k (A1 S1 A1^T)_kk = 1 - (B1^-1)_kk =: e_k``, a term is ``(w0_k / w1_k - 1) e_k``, and
    ``diag(B1^-1)`` costs one triangular inversion (``m^3 / 3``). Where ``w1_k`` is tiny next to
    ``w0_k`` that quotient would amplify the rounding error of ``e_k``; those few terms use
    ``(A1 S1 A1^T)_kk = C1_kk - ||chol(B1)^-1 diag(sqrt w1) C1[:, k]||^2`` directly.
    """
    m0 = before.n_pairs
    inv_chol, info = scipy.linalg.lapack.dtrtri(after.chol_B, lower=1)
    if info != 0:
        raise InvalidData(f"the Cholesky factor of B is singular (LAPACK info {info}).")
    e = np.clip(1.0 - np.einsum("ij,ij->j", inv_chol, inv_chol), 0.0, 1.0)  # B^-1 = L^-T L^-1
    w0 = np.zeros(after.n_pairs)
    w0[:m0] = before.w
    w1 = after.w
    direct = w1 <= _QUOTIENT_GUARD * w0
    terms = np.zeros(after.n_pairs)
    ok = ~direct
    terms[ok] = (w0[ok] / w1[ok] - 1.0) * e[ok]
    for k in np.flatnonzero(direct):
        column = after.sqrt_w * after.gram[:, k]
        y = inv_chol @ column
        terms[k] = (w0[k] - w1[k]) * (after.gram[k, k] - float(y @ y))
    return float(np.sum(terms))


def _check_candidate(candidate: Any, n: int) -> tuple[int, int]:
    """The query ``(a, b)``, validated as one preference row (:func:`prefgrasp_core.validation.as_pairs`)."""
    try:
        rows = np.asarray([candidate])
    except (TypeError, ValueError) as exc:
        raise InvalidPreference(f"candidate must be a pair of point indices (a, b), got {candidate!r}.") from exc
    if rows.size == 0:
        raise InvalidPreference(f"candidate must be a pair of point indices (a, b), got {candidate!r}.")
    a, b = as_pairs(rows, n)[0]
    return int(a), int(b)


def expected_information_gain(
    K: Any,
    pairs: Any,
    noise: float,
    candidate: tuple[int, int],
    state: LaplaceState | None = None,
    tol: float = 1e-8,
    max_iter: int = 100,
    ties: Any = None,
    likelihood: Likelihood | None = None,
) -> InfoGain:
    """Eq. 3.7 for the query ``candidate = (a, b)`` given preferences ``pairs`` (m, 2) (and ``ties``).

    Args:
        K: prior covariance (n, n) of the latent rewards at all outcomes (including ``a``, ``b``).
        pairs: current preferences ``[winner, loser]`` (m, 2); may be empty.
        noise: ``sigma_n`` of Eq. 2.7.
        candidate: point indices ``(a, b)`` of the query.
        state: Laplace solution for ``(K, pairs, noise)`` if already known (it is reused, not checked
            beyond its shape); otherwise it is computed.
        tol, max_iter: Newton settings for the "after" posteriors. Each starts from
            ``state``'s MAP with ``state``'s factor of ``B`` extended by the new row
            (:func:`~prefgrasp_core.gp.laplace.laplace_add_pairs`), so a decision costs about
            one ``O(m^3 / 3)`` factorisation and one triangular inversion per answer.
        ties, likelihood: "equal" answers (t, 2) and the likelihood
            (:func:`~prefgrasp_core.gp.laplace.laplace_posterior`) when ``state`` is not given; a ``state``
            brings its own. With a tie band the answer "equal" is a third outcome (module docs).

    Returns:
        :class:`InfoGain` in nats.
    """
    K = np.asarray(K, dtype=float)
    if K.ndim != 2 or K.shape[0] != K.shape[1]:
        raise InvalidData(f"K must be square (n, n), got shape {K.shape}.")
    n = K.shape[0]
    pairs = as_pairs(pairs, n)
    n_ties = as_ties(ties, n).shape[0]
    a, b = _check_candidate(candidate, n)
    if state is None:
        state = laplace_posterior(K, pairs, noise, tol=tol, max_iter=max_iter, ties=ties, likelihood=likelihood)
    elif state.n_points != n or state.n_pairs != pairs.shape[0] + n_ties:
        raise InvalidData(
            f"state is for {state.n_points} points and {state.n_pairs} comparisons, but K, pairs and ties "
            f"describe {n} points and {pairs.shape[0] + n_ties} comparisons."
        )
    idx = np.array([a, b])
    mean2, cov2 = laplace_predictive(state, K[:, idx], K[np.ix_(idx, idx)], full_cov=True)
    var_diff = cov2[0, 0] + cov2[1, 1] - 2.0 * cov2[0, 1]
    if state.likelihood.plain:
        p_first = float(predictive_preference(mean2[0] - mean2[1], var_diff, state.noise))
        probs = [p_first, 1.0 - p_first]
    else:
        probs = [float(p) for p in state.likelihood.predictive(mean2[0] - mean2[1], var_diff, state.noise)[0]]

    kls = []
    for new in ([a, b], [b, a]):
        # Newton from the current MAP; B's factor is extended by the new row, not recomputed
        after = laplace_add_pairs(K, state, np.array([new], dtype=np.int64), tol=tol, max_iter=max_iter)
        kls.append(laplace_kl(K, after, state))
    if state.likelihood.tie_band is None:
        value = probs[0] * kls[0] + probs[1] * kls[1]
        return InfoGain(value=float(value), p_first=probs[0], kl_first=kls[0], kl_second=kls[1])
    tie_after = laplace_add_pairs(K, state, [], tol=tol, max_iter=max_iter, new_ties=np.array([[a, b]]))
    kl_tie = laplace_kl(K, tie_after, state)
    value = probs[0] * kls[0] + probs[1] * kls[1] + probs[2] * kl_tie
    return InfoGain(
        value=float(value), p_first=probs[0], kl_first=kls[0], kl_second=kls[1], p_tie=probs[2], kl_tie=kl_tie
    )


def bald_information_gain(mean2: Any, cov2: Any, noise: float, likelihood: Likelihood | None = None) -> float:
    r"""Mutual information (nats) between the answer to ``a > b`` and the latent utilities.

    For the default probit (``likelihood`` None or the plain probit) the closed form below; for any other
    likelihood (logit, or a tie band with its three answers) ``I = H[p(answer | D)] - E_Delta H[p(answer |
    Delta)]`` with the predictive answer probabilities of :meth:`Likelihood.predictive` and the expectation
    by quadrature (:meth:`Likelihood.expected_entropy`), clipped to ``[0, ln(number of answers)]``.

    With ``Delta = f_a - f_b ~ N(mu, v)`` (from the joint predictive ``mean2`` (2,), ``cov2`` (2, 2))
    and ``p(a > b | Delta) = Phi(Delta / s)``, ``s = sqrt(2) sigma_n``,
    ``I = H[Phi(mu / sqrt(s^2 + v))] - E_Delta H[Phi(Delta / s)]``. The second term uses Houlsby
    et al.'s (2011) approximation ``H[Phi(x)] ~ ln2 exp(-x^2 / (pi ln 2))``, which integrates in
    closed form: with ``C^2 = (pi ln 2 / 2) s^2``, ``E H ~ ln2 C / sqrt(v + C^2)
    exp(-mu^2 / (2 (v + C^2)))`` (Houlsby's bits formula with ``C = sqrt(pi ln 2 / 2) sqrt(2)
    sigma_n`` for our likelihood scale, times ln 2 for nats). Clipped to ``[0, ln 2]``.
    """
    mean2, cov2 = _pair_predictive(mean2, cov2, "bald_information_gain")
    noise = float(noise)
    if not (np.isfinite(noise) and noise > 0.0):
        raise ConfigError(f"noise must be finite and positive, got {noise}.")
    mu = mean2[0] - mean2[1]
    v = max(cov2[0, 0] + cov2[1, 1] - 2.0 * cov2[0, 1], 0.0)
    likelihood = PROBIT if likelihood is None else likelihood
    if not likelihood.plain:
        entropy_pred = float(_entropy(likelihood.predictive(mu, v, noise))[0])
        expected = float(likelihood.expected_entropy(mu, v, noise)[0])
        return float(min(max(entropy_pred - expected, 0.0), math.log(likelihood.n_outcomes)))
    s2 = 2.0 * noise * noise
    x = mu / math.sqrt(s2 + v)
    log_p, log_q = float(log_ndtr(x)), float(log_ndtr(-x))
    entropy = -(math.exp(log_p) * log_p + math.exp(log_q) * log_q)
    c2 = 0.5 * math.pi * _LN2 * s2
    expected_entropy = _LN2 * math.sqrt(c2 / (v + c2)) * math.exp(-mu * mu / (2.0 * (v + c2)))
    return float(min(max(entropy - expected_entropy, 0.0), _LN2))


def _pair_predictive(mean2: Any, cov2: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    mean2 = np.asarray(mean2, dtype=float).ravel()
    cov2 = np.asarray(cov2, dtype=float)
    if mean2.shape != (2,) or cov2.shape != (2, 2):
        raise InvalidData(f"{name} needs mean (2,) and covariance (2, 2), got {mean2.shape} and {cov2.shape}.")
    if not (np.all(np.isfinite(mean2)) and np.all(np.isfinite(cov2))):
        raise InvalidData(f"{name} got NaN/inf in the predictive mean or covariance.")
    return mean2, cov2


def expected_utility_of_best(mean2: Any, cov2: Any) -> float:
    r"""EUBO of the pair (a, b): ``E[max(f_a, f_b)]`` under the joint predictive ``mean2`` (2,), ``cov2`` (2, 2).

    Lin et al. (2022), "Preference exploration for efficient Bayesian optimisation with multiple outcomes", with the
    noiseless maximum. With ``Delta = f_a - f_b ~ N(mu, v)``,
    ``E max(f_a, f_b) = mu_b + E[max(Delta, 0)] = mu_b + mu Phi(mu / sqrt v) + sqrt(v) phi(mu / sqrt v)``;
    ``max(mu_a, mu_b)`` when v = 0. Large for a pair that is good (high mean) or whose order is uncertain.
    """
    mean2, cov2 = _pair_predictive(mean2, cov2, "expected_utility_of_best")
    mu = float(mean2[0] - mean2[1])
    v = max(float(cov2[0, 0] + cov2[1, 1] - 2.0 * cov2[0, 1]), 0.0)
    if v <= 1e-300:
        return float(max(mean2[0], mean2[1]))
    s = math.sqrt(v)
    z = mu / s
    return float(mean2[1] + mu * float(ndtr(z)) + s * math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))


def ask(info: InfoGain, threshold: float) -> bool:
    """Query the human iff ``info.value > threshold`` (Eq. 3.7; ``threshold`` = lambda in nats)."""
    threshold = float(threshold)
    if not (np.isfinite(threshold) and threshold >= 0.0):
        raise ConfigError(f"the active-learning threshold lambda must be finite and >= 0, got {threshold}.")
    return bool(info.value > threshold)
