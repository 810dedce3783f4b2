r"""Gaussian-process preference learning with the Laplace approximation (Chu & Ghahramani 2005): the estimator.

Thesis §2.1.2 (Eq. 2.7-2.12) and §3.1.2 (Eq. 3.3-3.6).

``N`` points ``X`` (N, d) carry latent utilities ``f ~ N(0, K)``. Each of the ``M`` preferences is
a row ``[v_k, u_k]`` of an integer array ``pairs`` (M, 2): point ``v_k`` (winner) was preferred to
``u_k`` (loser), with the Thurstone likelihood (Eq. 2.7, 2.8) ``p(v_k > u_k | f) = Phi(z_k)``,
``z_k = (f_{v_k} - f_{u_k}) / (sqrt(2) sigma_n)``. :class:`GPPreference` fits and predicts; the
numerics live in single-purpose modules, whose public names are re-exported here:

* :mod:`prefgrasp_core.gp.probit`: likelihood terms, incidence-matrix algebra, the predictive
  preference (Eq. 3.6);
* :mod:`prefgrasp_core.gp.laplace_state` and :mod:`prefgrasp_core.gp.laplace`: the Laplace/Newton MAP
  solve (Eq. 2.8-2.11), the predictive latent distribution (Eq. 3.4, 3.5);
* :mod:`prefgrasp_core.gp.evidence`: the approximate evidence and its analytic gradient (Eq. 2.12);
* :mod:`prefgrasp_core.gp.hyperopt`, :mod:`prefgrasp_core.gp.quasi_newton`,
  :mod:`prefgrasp_core.gp.hyperprior`: the hyperparameter search (log-space parameters, restarts,
  coarse to fine over pair subsets, optional priors).

Identifiability and noise
-------------------------
Only the ratio of the signal scale ``sigma_f`` to ``sigma_n`` enters the likelihood, so the two are
nearly non-identifiable from preferences alone. The outcome model therefore keeps ``sigma_n`` fixed by
default (``fit_noise=False``, ``noise=1.0``, the synthetic oracle's noise; see
``prefgrasp_core.components.reward_models.GPPreferenceConfig``) and learns the kernel hyperparameters
only; ``fit_noise=True`` adds ``log sigma_n`` as the last entry of the optimised vector.

Likelihoods and ties
--------------------
``likelihood`` is ``"probit"`` (Eq. 2.7) or ``"logit"`` (Bradley-Terry, scaled to the probit's slope at
zero); :mod:`prefgrasp_core.gp.likelihoods`. "Equal" answers are passed to :meth:`GPPreference.fit` as
``ties`` (t, 2): with at least one tie the likelihood becomes the ordinal probit with band ``tie_band``
(``delta``, latent units): a tie ``Phi((delta - d)/s) - Phi((-delta - d)/s)``, a strict preference
``Phi((d - delta)/s)``; ``fit_tie_band`` adds ``log delta`` as the last entry of the optimised vector.
Without ties the model is the two-outcome likelihood exactly (the band's maximum-likelihood value is 0
when no answer was "equal"). Skipped comparisons are the caller's business; repeated and contradicting
pairs are allowed.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from prefgrasp_core.errors import ConfigError, InvalidData, ModelFittingError
from prefgrasp_core.gp.evidence import _Evidence, laplace_evidence_gradient
from prefgrasp_core.gp.growing_cholesky import GrowingMatrix
from prefgrasp_core.gp.hyperopt import optimise_hyperparameters
from prefgrasp_core.gp.hyperprior import (
    WEAK_LENGTHSCALE_PRIOR,
    _check_hyperprior,
    dimension_scaled_lengthscale_prior,
    hyperprior_log_density,
)
from prefgrasp_core.gp.kernels import Kernel, kernel_from_spec
from prefgrasp_core.gp.laplace import (
    _check_noise,
    check_pairs,
    comparison_rows,
    laplace_add_pairs,
    laplace_posterior,
    laplace_predictive,
)
from prefgrasp_core.gp.laplace_incremental import add_comparisons, extend_points, refresh_hessian
from prefgrasp_core.gp.laplace_state import LaplaceState
from prefgrasp_core.gp.likelihoods import LIKELIHOODS, Likelihood
from prefgrasp_core.gp.linalg import Standardizer, check_finite_1d, check_finite_2d
from prefgrasp_core.gp.probit import pair_cross_gram, predictive_preference
from prefgrasp_core.validation import as_pairs, as_ties

__all__ = [
    "GPPreference",
    "LaplaceState",
    "WEAK_LENGTHSCALE_PRIOR",
    "check_pairs",
    "dimension_scaled_lengthscale_prior",
    "hyperprior_log_density",
    "laplace_posterior",
    "laplace_predictive",
    "laplace_evidence_gradient",
    "laplace_add_pairs",
    "pair_cross_gram",
    "predictive_preference",
]


class GPPreference:
    """GP preference model over outcomes (§3.1.2), Laplace approximation, evidence-fitted kernel.

    Settings are keyword-only. Those the outcome-model config owns (``kernel``, ``noise``, ``fit_noise``,
    ``n_restarts``, ``hyperprior``, ``likelihood``, ``tie_band``, ``fit_tie_band``, and ``standardize_x``,
    which the component derives) have no default here: their defaults live once, in
    ``components.reward_models.GPPreferenceConfig``. The numerical settings no config exposes keep their
    defaults here.

    Args:
        kernel: a :class:`~prefgrasp_core.gp.kernels.Kernel` (its theta is the optimiser's start);
            ``None`` builds an ARD squared exponential (Eq. 2.2) on the input dimension at fit time.
        noise: ``sigma_n`` of Eq. 2.7 (fixed unless ``fit_noise``).
        fit_noise: also optimise ``log sigma_n`` (the outcome-model config keeps it off: only
            ``sigma_f / sigma_n`` is identifiable from preferences, see module docs).
        noise_bounds: natural-unit bounds of ``sigma_n`` when fitted.
        n_restarts: additional optimiser starts, log-uniform inside the bounds and drawn from
            the ``rng`` given to :meth:`fit`; the first start is always the kernel's theta. Without
            an ``rng`` only that deterministic start is run (``fit_info_["n_starts"]`` records it).
        standardize_x: standardise input columns before the kernel (lengthscales then refer
            to standardised units).
        optimize: maximise the evidence; otherwise keep the kernel's hyperparameters.
        newton_tol, max_newton_iter: Newton stopping rule (:func:`laplace_posterior`).
        jitter: nugget added to the diagonal of ``K``. ``K`` is never inverted; the nugget keeps
            the prior proper when inputs coincide, so that the posterior density (and the KL of
            the active-learning criterion) is defined.
        hyperprior: optional Gamma priors on the kernel's lengthscales and/or variances, e.g.
            ``{"lengthscale": (2.4, 2.7)}`` (concentration, rate; natural units). With it the fit
            maximises ``log Z + log p(theta)`` (MAP-II; an extension, the thesis maximises Eq.
            2.12c alone); ``fit_info_["log_evidence"]`` still reports ``log Z``. A prior applies to
            every hyperparameter whose name contains the key (:func:`hyperprior_log_density`).
        likelihood: ``"probit"`` or ``"logit"`` (module docs).
        tie_band: ``delta`` > 0 of the ordinal probit (latent units), used when ``fit`` is given ties.
        fit_tie_band: also optimise ``log delta`` (within ``tie_band_bounds``, natural units) when there are ties.
    """

    def __init__(
        self,
        *,
        kernel: Kernel | None,
        noise: float,
        fit_noise: bool,
        n_restarts: int,
        standardize_x: bool,
        hyperprior: dict | None,
        likelihood: str,
        tie_band: float,
        fit_tie_band: bool,
        noise_bounds: tuple[float, float] = (1e-2, 1e1),
        tie_band_bounds: tuple[float, float] = (1e-2, 1e1),
        optimize: bool = True,
        newton_tol: float = 1e-8,
        max_newton_iter: int = 100,
        jitter: float = 1e-8,
    ) -> None:
        if kernel is not None and not isinstance(kernel, Kernel):
            raise ConfigError(f"kernel must be a Kernel instance or None, got {type(kernel).__name__}.")
        self.kernel = kernel
        self.noise = _check_noise(noise)
        self.fit_noise = bool(fit_noise)
        lo, hi = (float(b) for b in noise_bounds)
        if not (0.0 < lo <= hi and np.isfinite(hi)):
            raise ConfigError(f"noise_bounds must be finite, positive and ordered, got {noise_bounds}.")
        self.noise_bounds = (lo, hi)
        if int(n_restarts) < 0:
            raise ConfigError(f"n_restarts counts additional optimiser starts and must be >= 0, got {n_restarts}.")
        self.n_restarts = int(n_restarts)
        self.standardize_x = bool(standardize_x)
        self.optimize = bool(optimize)
        self._set_newton_settings(newton_tol, max_newton_iter, jitter)
        self.hyperprior = _check_hyperprior(hyperprior)
        if likelihood not in LIKELIHOODS:
            raise ConfigError(f"likelihood must be one of {LIKELIHOODS}, got {likelihood!r}.")
        self.likelihood = likelihood
        self.tie_band = float(Likelihood("probit", tie_band).tie_band or 0.0)  # refuses delta <= 0, NaN
        self.fit_tie_band = bool(fit_tie_band)
        lo, hi = (float(b) for b in tie_band_bounds)
        if not (0.0 < lo <= hi and np.isfinite(hi)):
            raise ConfigError(f"tie_band_bounds must be finite, positive and ordered, got {tie_band_bounds}.")
        self.tie_band_bounds = (lo, hi)
        self.kernel_: Kernel | None = None
        self.noise_: float = self.noise
        self.tie_band_: float | None = None  # the band of the last fit; None when it had no ties
        self.X_train_: np.ndarray | None = None
        self.pairs_: np.ndarray | None = None
        self.ties_: np.ndarray | None = None
        self.fit_info_: dict = {}
        self._scaler: Standardizer | None = None
        self._Z: np.ndarray | None = None
        self._K: np.ndarray | None = None
        self._state: LaplaceState | None = None
        # buffers in which the incremental path grows K and the comparisons' gram A K A^T (extend_fit)
        self._K_grow: GrowingMatrix | None = None
        self._C_grow: GrowingMatrix | None = None
        #: optimise the hyperparameters on the evidence of at most this many comparisons, evenly spread over them
        #: (None: all); the posterior is then solved on all comparisons at the optimum
        self.max_evidence_pairs: int | None = None

    def _set_newton_settings(self, newton_tol: float, max_newton_iter: int, jitter: float) -> None:
        if not (newton_tol > 0.0):
            raise ConfigError(f"newton_tol must be positive, got {newton_tol}.")
        self.newton_tol = float(newton_tol)
        if int(max_newton_iter) < 1:
            raise ConfigError(f"max_newton_iter must be >= 1, got {max_newton_iter}.")
        self.max_newton_iter = int(max_newton_iter)
        if not (jitter >= 0.0):
            raise ConfigError(f"jitter must be non-negative, got {jitter}.")
        self.jitter = float(jitter)

    # ---- helpers -------------------------------------------------------------------------
    def _require_fitted(self) -> LaplaceState:
        if self._state is None:
            raise ModelFittingError("GPPreference is not fitted; call fit(X, pairs) first.")
        return self._state

    def _fitted(self) -> tuple[LaplaceState, Kernel, np.ndarray]:
        """The Laplace solution, the fitted kernel and the standardised training inputs Z (fit sets them together)."""
        state = self._require_fitted()
        assert self.kernel_ is not None and self._Z is not None
        return state, self.kernel_, self._Z

    def transform(self, X: Any) -> np.ndarray:
        """The inputs (q, d) as the kernel sees them: standardised with the training statistics.

        Before the first fit there are no statistics and ``X`` is returned validated but unscaled.
        """
        if self._Z is None:
            return check_finite_2d(X, "X")
        return self._transform(X, "X")

    def _transform(self, X: Any, name: str) -> np.ndarray:
        X = check_finite_2d(X, name)
        assert self._Z is not None  # callers transform only after a fit
        if X.shape[1] != self._Z.shape[1]:
            raise InvalidData(f"{name} has {X.shape[1]} columns but the model was fitted on {self._Z.shape[1]}.")
        return self._scaler.transform(X) if self._scaler is not None else X

    def _gram(self, kernel: Kernel, Z: np.ndarray, eval_gradient: bool):
        out = kernel(Z, eval_gradient=eval_gradient)
        K, dK = out if eval_gradient else (out, None)
        K = np.array(K, dtype=float)  # own copy: the nugget is added in place
        K[np.diag_indices_from(K)] += self.jitter
        return K, dK

    def _split(self, x: np.ndarray, kernel: Kernel, banded: bool = False) -> tuple[np.ndarray, float, float | None]:
        """``(kernel theta, sigma_n, delta or None)`` from the optimiser vector ``x``; ``banded``: the data hold
        ties, so the likelihood has a band (fitted as the last entry of ``x`` with ``fit_tie_band``)."""
        P = kernel.n_params
        fit_band = banded and self.fit_tie_band
        expected = P + (1 if self.fit_noise else 0) + (1 if fit_band else 0)
        x = np.asarray(x, dtype=float).ravel()
        if x.shape != (expected,):
            raise InvalidData(
                f"theta must have {expected} entries (kernel theta"
                f"{' + log noise' if self.fit_noise else ''}{' + log tie band' if fit_band else ''}), got {x.shape[0]}."
            )
        noise = float(np.exp(x[P])) if self.fit_noise else self.noise
        band = None
        if fit_band:
            band = float(np.exp(x[-1]))
        elif banded:
            band = self.tie_band
        return x[:P], noise, band

    def _evidence(self, kernel, Z, pairs, x, f_warm, eval_gradient, tie=None):
        """``(log Z, gradient or None, state, K)`` at the optimiser vector ``x`` (``tie``: the rows' tie mask)."""
        banded = tie is not None and bool(np.any(tie))
        objective = _Evidence(self, kernel, Z, pairs, f_warm, tie=tie, banded=banded)
        logz, grad, state, K, _ = objective.evaluate(x, eval_gradient)
        return logz, grad, state, K

    # ---- fitting -------------------------------------------------------------------------
    def fit(
        self,
        X: Any,
        pairs: Any,
        rng: np.random.Generator | None = None,
        f_init: Any = None,
        optimize: bool | None = None,
        ties: Any = None,
    ) -> GPPreference:
        """Fit the latent posterior and (if ``optimize``) the hyperparameters by evidence maximisation.

        Args:
            X: outcome points (n, d), finite, n >= 1.
            pairs: preferences (m, 2) of integer ``[winner, loser]`` row indices into ``X``; m = 0 (and no
                ties) gives the prior and skips hyperparameter optimisation.
            ties: "equal" answers (t, 2) ``[i, j]`` into ``X``; t > 0 switches to the ordinal probit with the
                tie band (module docs; refused with ``likelihood = "logit"``).
            rng: generator for the ``n_restarts`` random optimiser starts (skipped without it).
            f_init: warm start (n,) for the MAP latent values (e.g. the previous fit's ``latent_``
                extended by predictions for new points).
            optimize: overrides the constructor's ``optimize`` for this call (e.g. ``False`` to
                refit the posterior with the current hyperparameters kept).

        Hyperparameters maximise Eq. 2.12c on the analytic gradient, starting from the current
        hyperparameters: those of the previous fit (same input dimension), else the constructor's
        ``kernel`` (and ``noise``). Refits in a learning loop therefore start near the optimum;
        build a new model for a fit that ignores history. The search is a bounded quasi-Newton
        method; beyond 256 preferences it runs coarse to fine on nested subsets of the pairs
        (:func:`~prefgrasp_core.gp.hyperopt.optimise_hyperparameters`), because one evaluation costs
        ``O(m^3)``. Each evaluation solves the Laplace problem warm-started from the previous
        evaluation's MAP. Results are stored in ``kernel_``, ``noise_``, ``latent_`` and ``fit_info_``
        (log_evidence, theta, noise, n_newton (total Newton and chord steps on all pairs), n_evals
        (evidence evaluations on all pairs), n_evals_subset (on subsets), n_starts, converged,
        optimizer_message).

        Raises:
            InvalidData / InvalidPreference: bad inputs. ConfigError: restarts without ``rng``.
            ModelFittingError: every evaluation of the evidence failed.
        """
        X, pairs, ties, f_init = self._check_fit_inputs(X, pairs, rng, f_init, ties)
        banded = ties.shape[0] > 0
        rows, rl = comparison_rows(
            pairs, ties, X.shape[0], self.noise, self._likelihood(self.tie_band if banded else None)
        )
        scaler = Standardizer().fit(X) if self.standardize_x else None
        Z = scaler.transform(X) if scaler is not None else X
        kernel, x0, bounds, refit = self._optimiser_start(X.shape[1], banded)
        info = {"n_newton": 0, "n_evals": 0, "n_evals_subset": 0, "n_starts": 0, "optimizer_message": "not optimised"}
        x_best, solved = x0, None
        optimize = self.optimize if optimize is None else bool(optimize)
        if optimize and rows.shape[0] > 0 and x0.size > 0:
            x_best, solved = optimise_hyperparameters(
                self, kernel, Z, rows, x0, bounds, rng, f_init, info, refit, rl.tie, banded
            )

        theta, noise, band = self._split(x_best, kernel, banded)
        kernel.theta = theta
        if solved is None:
            solved = self._solve_posterior(kernel, Z, pairs, ties, noise, band, f_init, info)
        state, K = solved
        self.kernel_, self.noise_, self.tie_band_ = kernel, noise, band
        self.X_train_, self.pairs_, self.ties_ = X, pairs, ties
        self._scaler, self._Z, self._K, self._state = scaler, Z, K, state
        self.fit_info_ = _fit_summary(state, x_best, noise, info, band)
        return self

    # ---- incremental updates ---------------------------------------------------------------
    def extends_fit(self, X: np.ndarray, pairs: np.ndarray, ties: np.ndarray) -> bool:
        """Whether ``(X, pairs, ties)`` extend the fitted data by appended rows only, with the likelihood unchanged
        (ties before and now, or neither): then :meth:`extend_fit` applies."""
        if self._state is None or self.X_train_ is None or self.pairs_ is None or self.ties_ is None:
            return False
        n, m, t = self.X_train_.shape[0], self.pairs_.shape[0], self.ties_.shape[0]
        return (
            X.shape[0] >= n
            and X.shape[1] == self.X_train_.shape[1]
            and pairs.shape[0] >= m
            and ties.shape[0] >= t
            and (t > 0) == (ties.shape[0] > 0)
            and np.array_equal(X[:n], self.X_train_)
            and np.array_equal(pairs[:m], self.pairs_)
            and np.array_equal(ties[:t], self.ties_)
        )

    def extended(self, X: Any, exact_hessian: bool = False) -> tuple[np.ndarray, LaplaceState]:
        """``(K, state)`` on rows ``X`` (N, d) that extend the training inputs (n, d), ``N >= n``: the prior
        covariance (N, N) with the nugget, the fitted block reused and the new rows computed (``O(n (N - n))``
        kernel entries), and the fitted solution extended exactly to the new, not yet compared points
        (:func:`~prefgrasp_core.gp.laplace_incremental.extend_points`). Hyperparameters and input scaling are
        the fitted ones. ``exact_hessian``: a Hessian kept by :meth:`extend_fit` is first recomputed at the MAP
        (:func:`~prefgrasp_core.gp.laplace_incremental.refresh_hessian`, one factorisation) and kept."""
        state, kernel, Z = self._fitted()
        assert self._K is not None
        if exact_hessian and not state.hessian_at_map:
            state = self._state = refresh_hessian(self._K, state)
        X = check_finite_2d(X, "X")
        n = Z.shape[0]
        if X.shape[0] == n:
            return self._K, state
        Z_new = self._transform(X[n:], "X")
        K12 = kernel(Z, Z_new)
        K22, _ = self._gram(kernel, Z_new, False)
        if self._K_grow is None or not self._K_grow.holds(self._K):
            self._K_grow = GrowingMatrix(self._K)
        return self._K_grow.extended(n, K12, K22), extend_points(state, K12)

    def extend_fit(self, X: Any, pairs: Any, ties: Any = None) -> GPPreference:
        """The posterior after data were appended (:meth:`extends_fit` must hold), hyperparameters and input
        scaling kept (those of the last :meth:`fit`): new points extend the prior covariance and the solution
        exactly, new comparisons are added by a block extension of the factor of ``B`` and chord steps
        (:func:`~prefgrasp_core.gp.laplace_incremental.add_comparisons`). The MAP meets the Newton tolerance of a
        full refit; the kept Hessian is discussed there. ``fit_info_`` is left as the last full fit's."""
        X = check_finite_2d(X, "X")
        pairs, ties = as_pairs(pairs, X.shape[0]), as_ties(ties, X.shape[0])
        if not self.extends_fit(X, pairs, ties):
            raise InvalidData("extend_fit needs data that extend the fitted data by appended rows; call fit instead")
        assert self.pairs_ is not None and self.ties_ is not None
        K, state = self.extended(X)
        new_pairs, new_ties = pairs[self.pairs_.shape[0] :], ties[self.ties_.shape[0] :]
        if new_pairs.shape[0] + new_ties.shape[0]:
            if self._C_grow is None or not self._C_grow.holds(state.gram):
                self._C_grow = GrowingMatrix(state.gram)
                state = dataclasses.replace(state, gram=self._C_grow.view())
            state = add_comparisons(
                K, state, new_pairs, new_ties, self.newton_tol, self.max_newton_iter, gram=self._C_grow
            )
        self.X_train_, self.pairs_, self.ties_ = X, pairs, ties
        self._Z = self._transform(X, "X")
        self._K, self._state = K, state
        return self

    def _likelihood(self, band: float | None) -> Likelihood:
        return Likelihood(self.likelihood, band)

    def _solve_posterior(self, kernel, Z, pairs, ties, noise, band, f_init, info) -> tuple[LaplaceState, np.ndarray]:
        """The Laplace solution and ``K`` at the chosen hyperparameters (when the search has not left them)."""
        K, _ = self._gram(kernel, Z, False)
        state = laplace_posterior(
            K,
            pairs,
            noise,
            f_init=f_init,
            tol=self.newton_tol,
            max_iter=self.max_newton_iter,
            ties=ties,
            likelihood=self._likelihood(band),
        )
        info["n_newton"] += state.n_iter
        return state, K

    def _check_fit_inputs(self, X: Any, pairs: Any, rng: Any, f_init: Any, ties: Any = None):
        X = check_finite_2d(X, "X")
        n = X.shape[0]
        pairs = as_pairs(pairs, n)
        ties = as_ties(ties, n)
        if ties.shape[0] and self.likelihood != "probit":
            raise ConfigError(
                f"likelihood {self.likelihood!r} has no tie outcome: fit it without ties (ties = 'drop'), "
                "or use likelihood = 'probit', whose ordinal tie band models them."
            )
        if f_init is not None:
            f_init = check_finite_1d(f_init, "f_init", n)
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ConfigError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}.")
        return X, pairs, ties, f_init

    def _optimiser_start(self, d: int, banded: bool = False):
        """A copy of the current kernel (the previous fit's for the same input dimension ``d``, else the
        constructor's), the start ``x0`` of the optimiser's vector, its bounds (P, 2), and whether this
        is a refit. ``banded``: append ``log delta`` when it is fitted."""
        refit = self.kernel_ is not None and self._Z is not None and self._Z.shape[1] == d
        if refit:
            assert self.kernel_ is not None
            kernel, noise0 = self.kernel_, self.noise_  # current hyperparameters
            band0 = self.tie_band_ if self.tie_band_ is not None else self.tie_band
        else:
            kernel = self.kernel if self.kernel is not None else kernel_from_spec("se", d)
            noise0, band0 = self.noise, self.tie_band
        kernel = kernel.clone_with_theta(kernel.theta)
        x0 = kernel.theta
        bounds = np.asarray(kernel.bounds, dtype=float).reshape(-1, 2)
        if self.fit_noise:
            lo, hi = np.log(self.noise_bounds)
            x0 = np.append(x0, np.clip(np.log(noise0), lo, hi))
            bounds = np.vstack([bounds, [lo, hi]])
        if banded and self.fit_tie_band:
            lo, hi = np.log(self.tie_band_bounds)
            x0 = np.append(x0, np.clip(np.log(band0), lo, hi))
            bounds = np.vstack([bounds, [lo, hi]])
        return kernel, x0, bounds, refit

    # ---- prediction ----------------------------------------------------------------------
    @property
    def latent_(self) -> np.ndarray:
        """MAP latent values at the training points (n,)."""
        return self._require_fitted().f.copy()

    @property
    def state_(self) -> LaplaceState:
        """The Laplace solution at the training points."""
        return self._require_fitted()

    @property
    def K_train_(self) -> np.ndarray:
        """Prior covariance (n, n) at the (standardised) training inputs, including the nugget."""
        self._require_fitted()
        assert self._K is not None  # set with the solution
        return self._K

    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Laplace posterior at the training points: mean (n,) and covariance (n, n) (Eq. 2.10c)."""
        state = self._require_fitted()
        return state.f.copy(), state.covariance(self.K_train_)

    def predict(self, Xs: Any, full_cov: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Predictive latent mean (q,) and variance (q,) or covariance (q, q) (Eq. 3.4, 3.5)."""
        state, kernel, Z = self._fitted()
        Zs = self._transform(Xs, "Xs")
        kappa = kernel(Z, Zs)
        K_test = kernel(Zs) if full_cov else kernel.diag(Zs)
        return laplace_predictive(state, kappa, K_test, full_cov)

    def predict_mean(self, Xs: Any) -> np.ndarray:
        """The predictive latent mean (q,) of :meth:`predict` (Eq. 3.4, ``kappa^T a``) without the variance."""
        state, kernel, Z = self._fitted()
        return kernel(Z, self._transform(Xs, "Xs")).T @ state.a

    def prob_prefer(self, Xa: Any, Xb: Any, chunk: int = 512) -> np.ndarray:
        """``p(Xa[i] > Xb[i] | D)`` (q,) from the joint predictive of each pair (Eq. 3.6): with a tie band the
        probability of a strict "first" answer (``p(first) + p(second) + p(equal) = 1``)."""
        state, kernel, Z = self._fitted()
        Za, Zb = self._transform(Xa, "Xa"), self._transform(Xb, "Xb")
        if Za.shape[0] != Zb.shape[0]:
            raise InvalidData(f"Xa has {Za.shape[0]} rows but Xb has {Zb.shape[0]}; give one row per pair.")
        out = np.empty(Za.shape[0])
        for start in range(0, Za.shape[0], chunk):
            sl = slice(start, start + chunk)
            ka, kb = kernel(Z, Za[sl]), kernel(Z, Zb[sl])
            mu_a, mu_b = ka.T @ state.a, kb.T @ state.a
            kab = np.diag(kernel(Za[sl], Zb[sl]))
            var_diff = kernel.diag(Za[sl]) + kernel.diag(Zb[sl]) - 2.0 * kab
            if state.n_pairs:
                Va, Vb = state.project(ka), state.project(kb)
                var_diff = var_diff - np.sum((Va - Vb) ** 2, axis=0)
            if state.likelihood.plain:
                out[sl] = predictive_preference(mu_a - mu_b, var_diff, self.noise_)
            else:
                out[sl] = state.likelihood.predictive(mu_a - mu_b, var_diff, self.noise_)[:, 0]
        return out

    def log_evidence(self, theta: Any = None, eval_gradient: bool = False):
        """Laplace log evidence (Eq. 2.12c) of the training data at ``theta``.

        ``theta`` = kernel theta (log space), plus ``log sigma_n`` if ``fit_noise``, plus ``log delta`` last
        if the fit had ties and ``fit_tie_band``; ``None`` means the fitted values. Returns ``log Z`` or
        ``(log Z, gradient)``. The fitted model is not modified.
        """
        state, kernel, Z = self._fitted()
        if theta is None:
            theta = kernel.theta
            if self.fit_noise:
                theta = np.append(theta, np.log(self.noise_))
            if self.tie_band_ is not None and self.fit_tie_band:
                theta = np.append(theta, np.log(self.tie_band_))
        logz, grad, _, _ = self._evidence(kernel, Z, state.pairs, theta, state.f, eval_gradient, state.tie)
        return (logz, grad) if eval_gradient else logz

    # ---- serialisation -------------------------------------------------------------------
    def _params(self) -> dict:
        return {
            "noise": self.noise,
            "fit_noise": self.fit_noise,
            "noise_bounds": list(self.noise_bounds),
            "n_restarts": self.n_restarts,
            "standardize_x": self.standardize_x,
            "optimize": self.optimize,
            "newton_tol": self.newton_tol,
            "max_newton_iter": self.max_newton_iter,
            "jitter": self.jitter,
            "hyperprior": None if self.hyperprior is None else {k: list(v) for k, v in self.hyperprior.items()},
            "likelihood": self.likelihood,
            "tie_band": self.tie_band,
            "fit_tie_band": self.fit_tie_band,
            "tie_band_bounds": list(self.tie_band_bounds),
        }

    def to_dict(self) -> dict:
        """JSON-safe description: settings, initial kernel and (if fitted) data and solution."""
        d = {
            "type": "gp_preference",
            "params": self._params(),
            "kernel": None if self.kernel is None else self.kernel.to_dict(),
            "fitted": None,
        }
        if self._state is not None:
            assert self.kernel_ is not None and self.X_train_ is not None and self.pairs_ is not None  # set with it
            d["fitted"] = {
                "kernel": self.kernel_.to_dict(),
                "noise": self.noise_,
                "X": self.X_train_.tolist(),
                "pairs": self.pairs_.tolist(),
                "ties": [] if self.ties_ is None else self.ties_.tolist(),
                "tie_band": self.tie_band_,
                "a": self._state.a.tolist(),
                "scaler": None if self._scaler is None else self._scaler.to_dict(),
                "fit_info": self.fit_info_,
            }
        return d

    @classmethod
    def from_dict(cls, d: dict) -> GPPreference:
        """Rebuild a model written by :meth:`to_dict` (the posterior is re-factorised at the stored solution)."""
        if not isinstance(d, dict) or d.get("type") != "gp_preference":
            raise ConfigError("not a GPPreference dict (expected type 'gp_preference').")
        p = d["params"]
        model = cls(
            kernel=None if d.get("kernel") is None else Kernel.from_dict(d["kernel"]),
            noise=p["noise"],
            fit_noise=p["fit_noise"],
            noise_bounds=tuple(p["noise_bounds"]),
            n_restarts=p["n_restarts"],
            standardize_x=p["standardize_x"],
            optimize=p["optimize"],
            newton_tol=p["newton_tol"],
            max_newton_iter=p["max_newton_iter"],
            jitter=p["jitter"],
            hyperprior=p.get("hyperprior"),
            likelihood=p.get("likelihood", "probit"),  # checkpoints written before these settings existed
            tie_band=p.get("tie_band", 0.5),
            fit_tie_band=p.get("fit_tie_band", False),
            tie_band_bounds=tuple(p.get("tie_band_bounds", (1e-2, 1e1))),
        )
        fitted = d.get("fitted")
        if fitted:
            X = check_finite_2d(fitted["X"], "X")
            pairs = as_pairs(np.asarray(fitted["pairs"], dtype=np.int64).reshape(-1, 2), X.shape[0])
            ties = as_ties(np.asarray(fitted.get("ties", []), dtype=np.int64).reshape(-1, 2), X.shape[0])
            band = fitted.get("tie_band") if ties.shape[0] else None
            kernel = Kernel.from_dict(fitted["kernel"])
            scaler = None if fitted.get("scaler") is None else Standardizer.from_dict(fitted["scaler"])
            Z = scaler.transform(X) if scaler is not None else X
            K, _ = model._gram(kernel, Z, False)
            noise = float(fitted["noise"])
            state = laplace_posterior(
                K,
                pairs,
                noise,
                tol=model.newton_tol,
                max_iter=model.max_newton_iter,
                a_init=np.asarray(fitted["a"], dtype=float),
                ties=ties,
                likelihood=model._likelihood(None if band is None else float(band)),
            )
            model.kernel_, model.noise_, model.tie_band_ = kernel, noise, None if band is None else float(band)
            model.X_train_, model.pairs_, model.ties_ = X, pairs, ties
            model._scaler, model._Z, model._K, model._state = scaler, Z, K, state
            model.fit_info_ = dict(fitted.get("fit_info") or {})
        return model


def _fit_summary(state: LaplaceState, x_best: np.ndarray, noise: float, info: dict, band: float | None) -> dict:
    band_info = {} if band is None else {"tie_band": float(band), "n_ties": state.n_ties}
    return {
        "log_evidence": float(state.log_evidence),
        "theta": [float(t) for t in x_best],
        "noise": float(noise),
        "n_newton": int(info["n_newton"]),
        "n_evals": int(info["n_evals"]),
        "n_evals_subset": int(info["n_evals_subset"]),
        "n_starts": int(info["n_starts"]),
        "converged": bool(state.converged),
        "optimizer_message": str(info["optimizer_message"]),
        **({"evidence_pairs": int(info["evidence_pairs"])} if "evidence_pairs" in info else {}),
        **band_info,
    }
