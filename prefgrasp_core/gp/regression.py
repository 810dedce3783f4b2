"""Gaussian-process regression with evidence maximisation (thesis §2.1.1 and §3.1.1).

Model (Eq. 2.1, 3.1): ``y = f(x) + eps``, ``f ~ GP(0, k)``, ``eps ~ N(0, sigma_n^2)``. With ``normalize_y`` the
GP is fitted to standardised targets ``(y - mean(y)) / std(y)``, so that its prior mean is the targets' mean (the
default, a deviation from Eq. 3.1); with ``center_y=False`` only the scale is taken out, ``y / rms(y)``, and the prior
mean stays 0 as in Eq. 3.1: away from the data the prediction falls back to 0, not to the mean target.
Prediction (Eq. 2.4 / 3.2) at test inputs with cross-covariances ``kappa`` (n, m)::

    mu_*      = kappa^T K_y^{-1} y,                  K_y = K + sigma_n^2 I
    sigma_*^2 = k(x_*, x_*) - kappa^T K_y^{-1} kappa

The printed Eq. 2.4a multiplies by the latent ``f``; the observed targets ``y`` are meant (as in
Eq. 3.2a). Hyperparameters maximise the log marginal likelihood (Eq. 2.6)::

    log p(y | theta) = -1/2 y^T K_y^{-1} y - 1/2 log|K_y| - n/2 log(2 pi)

(the thesis writes ``d/2 log 2 pi`` with ``d`` "the dimensionality of the data", i.e. the
number of targets ``n``), with gradient ``1/2 tr((a a^T - K_y^{-1}) dK_y/dtheta_i)``,
``a = K_y^{-1} y``. All hyperparameters live in log space: ``[kernel.theta, log sigma_n^2]``.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from prefgrasp_core.errors import ConfigError, InvalidData, ModelFittingError
from prefgrasp_core.gp.growing_cholesky import GrowingCholesky
from prefgrasp_core.gp.kernels import Kernel, SquaredExponential
from prefgrasp_core.gp.linalg import (
    Standardizer,
    check_finite_1d,
    check_finite_2d,
    cho_solve,
    cholesky_jitter,
    evenly_spread,
    logdet_from_cholesky,
)

__all__ = ["GPRegression"]

_LOG_2PI = float(np.log(2.0 * np.pi))


class GPRegression:
    """GP regression whose hyperparameters are fitted by maximising Eq. 2.6 (zero mean in model space; see the
    module docstring for the targets' standardisation).

    Settings are keyword-only. Those the parameter-model config owns (``kernel``, ``noise_variance``,
    ``n_restarts``, ``center_y`` — its ``prior_mean``) have no default here: their defaults live once, in
    ``components.reward_models.GPRegressionConfig``. The settings no config exposes keep their defaults here.

    Args:
        kernel: prior covariance; ``None`` means an ARD :class:`SquaredExponential` on all input
            dimensions (created at the first ``fit``). The object passed in is never modified;
            the fitted copy is ``kernel_``.
        noise_variance: initial observation-noise variance ``sigma_n^2`` (in normalised y units
            when ``normalize_y``).
        noise_bounds: ``(lo, hi)`` for ``sigma_n^2`` in natural units.
        n_restarts: extra optimiser starts drawn log-uniformly within the bounds (only when
            ``fit`` receives an ``rng``).
        normalize_y: fit on ``(y - mean) / std`` and undo it in ``predict``.
        center_y: with ``normalize_y``, subtract the targets' mean (the prior mean becomes the mean target);
            ``False`` divides by the root mean square only, keeping the prior mean at 0 (Eq. 3.1).
        standardize_x: fit on per-column standardised inputs (:class:`Standardizer`). Turn it
            off for kernels that read raw column values, such as :class:`OptionKernel` (its
            option index would be rescaled before rounding).
        optimize: maximise the marginal likelihood; ``False`` keeps the given hyperparameters.
        jitter: relative diagonal jitter passed to :func:`cholesky_jitter` when ``K_y`` is not
            numerically positive definite.
    """

    def __init__(
        self,
        *,
        kernel: Kernel | None,
        noise_variance: float,
        n_restarts: int,
        center_y: bool,
        noise_bounds: tuple[float, float] = (1e-6, 10.0),
        normalize_y: bool = True,
        standardize_x: bool = True,
        optimize: bool = True,
        jitter: float = 1e-8,
    ) -> None:
        if kernel is not None and not isinstance(kernel, Kernel):
            raise ConfigError(f"kernel must be a Kernel or None, got {type(kernel).__name__}.")
        lo, hi = (float(b) for b in noise_bounds)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
            raise ConfigError(f"noise_bounds must be finite, positive and ordered, got {noise_bounds}.")
        noise_variance = float(noise_variance)
        if not lo <= noise_variance <= hi:
            raise ConfigError(f"noise_variance {noise_variance} lies outside noise_bounds {noise_bounds}.")
        if int(n_restarts) < 0:
            raise ConfigError(f"n_restarts must be >= 0, got {n_restarts}.")
        if not (np.isfinite(jitter) and jitter > 0):
            raise ConfigError(f"jitter must be finite and positive, got {jitter}.")
        self.kernel = kernel
        self.noise_variance = noise_variance
        self.noise_bounds = (lo, hi)
        self.n_restarts = int(n_restarts)
        self.normalize_y = bool(normalize_y)
        self.center_y = bool(center_y)
        self.standardize_x = bool(standardize_x)
        self.optimize = bool(optimize)
        self.jitter = float(jitter)
        #: evidence gradients by kernel contractions (``Kernel._gradient_dot``) and ``K_y^-1`` from the factor
        #: (LAPACK ``potri``), never forming the (n, n, P) tensor ``dK``: the same values up to rounding, several
        #: times cheaper for large n (the incremental learner path turns it on)
        self.lean_evidence = False
        #: a fit with ``optimize=False`` on inputs that extend the last fit's by appended rows extends the Cholesky
        #: factor of ``K_y`` by those rows (``O(n^2 k)``, :class:`GrowingCholesky`) instead of refactorising
        self.grow_factor = False
        #: maximise Eq. 2.6 of at most this many training points, evenly spread over them (None: all); the factor
        #: for prediction is then computed on all points at the optimum
        self.max_evidence_points: int | None = None
        self._reset_fit()

    def _reset_fit(self) -> None:
        self.kernel_: Kernel | None = None
        self.noise_variance_: float = self.noise_variance
        self.X_train_: np.ndarray | None = None
        self.y_train_: np.ndarray | None = None
        self.x_scaler_: Standardizer | None = None
        self.y_mean_: float = 0.0
        self.y_std_: float = 1.0
        self.fit_info_: dict = {}
        self._Z: np.ndarray | None = None  # model-space training inputs
        self._t: np.ndarray | None = None  # model-space training targets
        self._L: np.ndarray | None = None
        self._alpha: np.ndarray | None = None
        self._growing: GrowingCholesky | None = None  # the factor's buffer when it was grown (grow_factor)
        self._grown: np.ndarray | None = None  # the _L that _growing holds

    # ---- properties ------------------------------------------------------------------------
    @property
    def n_train(self) -> int:
        """Number of training points (0 before ``fit``)."""
        return 0 if self.X_train_ is None else int(self.X_train_.shape[0])

    @property
    def is_fitted(self) -> bool:
        return self._L is not None

    @property
    def theta_(self) -> np.ndarray:
        """Current log-space hyperparameters ``[kernel_.theta, log sigma_n^2]``."""
        if self.kernel_ is None:
            raise ModelFittingError("GPRegression is not fitted; call fit(X, y) first.")
        return np.append(self.kernel_.theta, np.log(self.noise_variance_))

    # ---- fitting ---------------------------------------------------------------------------
    def fit(self, X: Any, y: Any, rng: np.random.Generator | None = None, optimize: bool | None = None) -> GPRegression:
        """Fit to ``X`` (n, d) and ``y`` (n,), maximising Eq. 2.6 when ``optimize``.

        Starts from the previous fit's hyperparameters when refitting on inputs of the same
        dimension (warm start), else from the constructor values; with ``rng``, ``n_restarts``
        further starts are drawn log-uniformly within the bounds. The best finite optimum is
        kept; if every optimisation fails the starting hyperparameters are kept and
        ``fit_info_["warning"]`` says so. ``optimize`` overrides the constructor's for this call; ``False`` on a
        fitted model of the same input dimension keeps its hyperparameters and its input scaling too (the
        hyperparameters are lengthscales of the scaled inputs), and with :attr:`grow_factor` extends the factor
        when ``X`` extends the training inputs. :attr:`max_evidence_points` caps the points of the evidence.

        Raises:
            InvalidData: empty, mis-shaped or non-finite ``X``/``y``.
            ModelFittingError: ``K_y`` cannot be factorised even at the fallback hyperparameters.
        """
        X = check_finite_2d(X, "X")
        y = check_finite_1d(y, "y", length=X.shape[0])
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ConfigError(f"rng must be a numpy.random.Generator or None, got {type(rng).__name__}.")
        n, d = X.shape

        kernel = self._starting_kernel(d)
        noise = self.noise_variance_ if self.kernel_ is not None and self._same_dim(d) else self.noise_variance
        kept = optimize is False and self.is_fitted and self._same_dim(d)  # hyperparameters and scaling kept
        old_n, old_L = self.n_train, self._L
        old_X = self.X_train_
        grows = kept and self.grow_factor and old_X is not None and n >= old_n and np.array_equal(X[:old_n], old_X)

        if kept:
            scaler = self.x_scaler_
        else:
            scaler = Standardizer().fit(X) if self.standardize_x else None
        Z = scaler.transform(X) if scaler is not None else X.copy()
        y_mean, y_std = self._target_scaling(y)
        t = (y - y_mean) / y_std

        self._L = self._alpha = None  # a failed fit must not leave a stale factorisation behind
        self.X_train_, self.y_train_, self.x_scaler_ = X.copy(), y.copy(), scaler
        self.y_mean_, self.y_std_ = y_mean, y_std
        self._Z, self._t = Z, t
        self.kernel_ = kernel

        start = np.append(kernel.theta, np.log(noise))
        bounds = self._theta_bounds()
        start = np.clip(start, bounds[:, 0], bounds[:, 1])
        optimize = self.optimize if optimize is None else bool(optimize)
        if optimize and n >= 2:
            theta, info = self._optimize(start, bounds, rng)
        elif kept:
            theta, info = start, {"n_iter": 0, "restarts": 0, "converged": True, "warning": None, "skipped": "kept"}
        else:
            lml = self._safe_lml(start)
            reason = "optimize=False" if not optimize else "a single training point"
            theta = start
            info = {"lml": lml, "n_iter": 0, "restarts": 0, "converged": True, "warning": None, "skipped": reason}
        self._set_hyperparameters(theta)
        if grows and old_L is not None:
            self._grow_factor(old_L, old_n)
        else:
            self._factorise()
        if "lml" not in info or "evidence_points" in info:  # of all points, from the factor just computed
            assert self._L is not None and self._alpha is not None
            info["lml"] = -0.5 * float(t @ self._alpha) - 0.5 * logdet_from_cholesky(self._L) - 0.5 * n * _LOG_2PI
        info["theta"] = theta.tolist()
        info["hyperparameter_names"] = self.kernel_.hyperparameter_names + ["noise_variance"]
        self.fit_info_ = info
        return self

    def _target_scaling(self, y: np.ndarray) -> tuple[float, float]:
        """(offset, scale) of the model-space targets ``t = (y - offset) / scale``; the offset is the prior mean."""
        if not self.normalize_y:
            return 0.0, 1.0
        if self.center_y:
            y_mean, y_std = float(y.mean()), float(y.std())
            return y_mean, y_std if y_std > 1e-12 * max(1.0, abs(y_mean)) else 1.0
        rms = float(np.sqrt(np.mean(y**2)))
        return 0.0, rms if rms > 1e-12 else 1.0

    def _same_dim(self, d: int) -> bool:
        return self._Z is not None and self._Z.shape[1] == d

    def _starting_kernel(self, d: int) -> Kernel:
        if self.kernel_ is not None and self._same_dim(d):
            return self.kernel_  # warm start
        if self.kernel is not None:
            return copy.deepcopy(self.kernel)
        return SquaredExponential(input_dim=d)

    def _theta_bounds(self) -> np.ndarray:
        assert self.kernel_ is not None
        return np.vstack([self.kernel_.bounds.reshape(-1, 2), np.log([self.noise_bounds])])

    def _set_hyperparameters(self, theta: np.ndarray) -> None:
        assert self.kernel_ is not None
        self.kernel_.theta = theta[:-1]
        self.noise_variance_ = float(np.exp(theta[-1]))

    def _optimize(self, start: np.ndarray, bounds: np.ndarray, rng: np.random.Generator | None):
        """The best optimum of Eq. 2.6 (on at most :attr:`max_evidence_points` evenly spread points) and its info."""
        assert self._Z is not None and self._t is not None
        cap, n = self.max_evidence_points, self._t.shape[0]
        if cap is None or n <= cap:
            return self._optimize_on_all(start, bounds, rng)
        Z, t = self._Z, self._t
        rows = evenly_spread(n, cap)
        self._Z, self._t = Z[rows], t[rows]
        try:
            theta, info = self._optimize_on_all(start, bounds, rng)
        finally:
            self._Z, self._t = Z, t
        info["evidence_points"] = int(rows.shape[0])
        return theta, info

    def _optimize_on_all(self, start: np.ndarray, bounds: np.ndarray, rng: np.random.Generator | None):
        starts = [start]
        if rng is not None:
            starts += [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(self.n_restarts)]

        def negative_lml(theta):
            try:
                value, grad = self.log_marginal_likelihood(theta, eval_gradient=True)
            except (ModelFittingError, InvalidData, np.linalg.LinAlgError, FloatingPointError):
                return 1e25, np.zeros_like(theta)
            if not np.isfinite(value) or not np.all(np.isfinite(grad)):
                return 1e25, np.zeros_like(theta)
            return -value, -grad

        best_theta, best_lml, best_res, n_ok = None, -np.inf, None, 0
        for x0 in starts:
            try:
                res = scipy.optimize.minimize(negative_lml, x0, jac=True, method="L-BFGS-B", bounds=bounds)
            except (ValueError, FloatingPointError, np.linalg.LinAlgError):
                continue
            theta = np.clip(res.x, bounds[:, 0], bounds[:, 1])
            lml = self._safe_lml(theta)
            if not np.isfinite(lml):
                continue
            n_ok += 1
            if lml > best_lml:
                best_theta, best_lml, best_res = theta, lml, res
        if best_theta is None or best_res is None:  # set together
            return start, {
                "lml": self._safe_lml(start),
                "n_iter": 0,
                "restarts": len(starts) - 1,
                "converged": False,
                "warning": "every marginal-likelihood optimisation failed; kept the starting hyperparameters",
            }
        return best_theta, {
            "lml": best_lml,
            "n_iter": int(best_res.nit),
            "restarts": len(starts) - 1,
            "successful_starts": n_ok,
            "converged": bool(best_res.success),
            "warning": None if best_res.success else f"optimiser stopped early: {best_res.message}",
        }

    def _safe_lml(self, theta: np.ndarray) -> float:
        try:
            value = self.log_marginal_likelihood(theta)
        except (ModelFittingError, InvalidData, np.linalg.LinAlgError, FloatingPointError):
            return -np.inf
        return float(value) if np.isfinite(value) else -np.inf

    def _factorise(self) -> None:
        assert self.kernel_ is not None and self._Z is not None and self._t is not None
        Ky = self.kernel_(self._Z)
        Ky[np.diag_indices_from(Ky)] += self.noise_variance_
        self._L, _ = cholesky_jitter(Ky, jitter=self.jitter)
        self._growing = None
        self._alpha = cho_solve(self._L, self._t)

    def _grow_factor(self, old_L: np.ndarray, old_n: int) -> None:
        """The factor of ``K_y`` on all training points from ``old_L`` on the first ``old_n``, hyperparameters kept."""
        assert self.kernel_ is not None and self._Z is not None and self._t is not None
        if self._growing is None or old_L is not self._grown:
            self._growing = GrowingCholesky(old_L)
        if self._Z.shape[0] > old_n:
            Z_old, Z_new = self._Z[:old_n], self._Z[old_n:]
            K22 = self.kernel_(Z_new)
            K22[np.diag_indices_from(K22)] += self.noise_variance_
            self._growing.extend(self.kernel_(Z_old, Z_new), K22, jitter=self.jitter)
        # a compact copy: LAPACK would copy the strided view of the buffer at every solve
        self._L = self._grown = np.asfortranarray(self._growing.L)
        self._alpha = cho_solve(self._L, self._t)

    # ---- evidence --------------------------------------------------------------------------
    def log_marginal_likelihood(self, theta: Any = None, eval_gradient: bool = False):
        """Eq. 2.6 of the training targets (normalised when ``normalize_y``).

        Args:
            theta: log-space ``[kernel theta, log sigma_n^2]``, shape (P + 1,); ``None`` uses the
                current hyperparameters.
            eval_gradient: also return the gradient (P + 1,) with respect to ``theta``.

        Raises:
            ModelFittingError: before ``fit`` or when ``K_y`` cannot be factorised.
        """
        if self.kernel_ is None or self._Z is None or self._t is None:
            raise ModelFittingError("log_marginal_likelihood needs training data; call fit(X, y) first.")
        theta = self.theta_ if theta is None else np.asarray(theta, dtype=float)
        P = self.kernel_.n_params
        if theta.shape != (P + 1,):
            raise InvalidData(f"theta must have {P + 1} entries (kernel + log noise), got shape {theta.shape}.")
        kernel = self.kernel_.clone_with_theta(theta[:-1])
        noise = float(np.exp(theta[-1]))
        n = self._t.shape[0]
        lean = eval_gradient and self.lean_evidence
        if eval_gradient and not lean:
            K, dK = kernel(self._Z, eval_gradient=True)
        else:
            K = kernel(self._Z)
        K[np.diag_indices_from(K)] += noise
        L, _ = cholesky_jitter(K, jitter=self.jitter)
        alpha = cho_solve(L, self._t)
        lml = -0.5 * float(self._t @ alpha) - 0.5 * logdet_from_cholesky(L) - 0.5 * n * _LOG_2PI
        if not eval_gradient:
            return lml
        if lean:
            W = np.outer(alpha, alpha) - _inverse_from_cholesky(L)
            grad = 0.5 * kernel._gradient_dot(self._Z, W)
            return lml, np.append(grad, 0.5 * noise * np.trace(W))
        W = np.outer(alpha, alpha) - cho_solve(L, np.eye(n))
        grad_kernel = 0.5 * np.einsum("ij,ijk->k", W, dK)
        grad_noise = 0.5 * noise * np.trace(W)  # dK_y / dlog sigma_n^2 = sigma_n^2 I
        return lml, np.append(grad_kernel, grad_noise)

    # ---- prediction ------------------------------------------------------------------------
    def predict(self, X: Any, return_cov: bool = False):
        """Predictive distribution of the latent ``f`` at ``X`` (m, d) (Eq. 3.2a/b).

        Returns ``(mean (m,), var (m,))`` or, with ``return_cov``, ``(mean (m,), cov (m, m))``,
        in the units of the training ``y``. No observation noise is added; variances are
        clipped at 0. Before ``fit`` the prior is returned: mean 0 and the kernel's variance,
        evaluated on ``X`` as given (no input standardisation is known yet).
        """
        X = check_finite_2d(X, "X")
        if not self.is_fitted:
            kernel = self._prior_kernel(X.shape[1])
            mean = np.zeros(X.shape[0])
            if return_cov:
                return mean, kernel(X)
            return mean, np.maximum(kernel.diag(X), 0.0)
        assert self._Z is not None and self.kernel_ is not None
        Zs = self._standardised(X)
        kappa = self.kernel_(self._Z, Zs)  # (n, m)
        mean = kappa.T @ self._alpha * self.y_std_ + self.y_mean_
        v = scipy.linalg.solve_triangular(self._L, kappa, lower=True, check_finite=False)
        scale = self.y_std_**2
        if return_cov:
            cov = (self.kernel_(Zs) - v.T @ v) * scale
            cov = 0.5 * (cov + cov.T)
            cov[np.diag_indices_from(cov)] = np.maximum(np.diag(cov), 0.0)
            return mean, cov
        var = (self.kernel_.diag(Zs) - np.einsum("ij,ij->j", v, v)) * scale
        return mean, np.maximum(var, 0.0)

    def prior_variance(self, X: Any) -> np.ndarray:
        """Prior variance (m,) of the latent ``f`` at ``X`` (m, d), in the units of the training ``y``: the kernel's
        variance at the fitted hyperparameters (before ``fit``, at the starting ones). :meth:`predict`'s variance
        divided by it is the share of the prior's uncertainty that the data leave at ``X``."""
        X = check_finite_2d(X, "X")
        if not self.is_fitted:
            return np.maximum(self._prior_kernel(X.shape[1]).diag(X), 0.0)
        assert self.kernel_ is not None
        return np.maximum(self.kernel_.diag(self._standardised(X)), 0.0) * self.y_std_**2

    def _prior_kernel(self, d: int) -> Kernel:
        """The kernel before ``fit``: the configured one, or an SE kernel over ``d`` columns."""
        return self.kernel if self.kernel is not None else SquaredExponential(input_dim=d)

    def _standardised(self, X: np.ndarray) -> np.ndarray:
        """``X`` (m, d) in the fitted model's input scaling (columns checked against the training inputs)."""
        assert self._Z is not None
        if X.shape[1] != self._Z.shape[1]:
            raise InvalidData(f"X has {X.shape[1]} columns but the model was fitted on {self._Z.shape[1]}.")
        return self.x_scaler_.transform(X) if self.x_scaler_ is not None else X

    # ---- serialisation ---------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-safe state; :meth:`from_dict` rebuilds a model with identical predictions."""
        fitted = None
        if self.is_fitted:
            assert self.kernel_ is not None and self.X_train_ is not None and self.y_train_ is not None
            fitted = {
                "kernel": self.kernel_.to_dict(),
                "noise_variance": self.noise_variance_,
                "X_train": self.X_train_.tolist(),
                "y_train": self.y_train_.tolist(),
                "x_scaler": None if self.x_scaler_ is None else self.x_scaler_.to_dict(),
                "y_mean": self.y_mean_,
                "y_std": self.y_std_,
                "fit_info": _json_safe(self.fit_info_),
            }
        return {
            "type": "gp_regression",
            "kernel": None if self.kernel is None else self.kernel.to_dict(),
            "noise_variance": self.noise_variance,
            "noise_bounds": list(self.noise_bounds),
            "n_restarts": self.n_restarts,
            "normalize_y": self.normalize_y,
            "center_y": self.center_y,
            "standardize_x": self.standardize_x,
            "optimize": self.optimize,
            "jitter": self.jitter,
            "fitted": fitted,
        }

    @classmethod
    def from_dict(cls, d: dict) -> GPRegression:
        if not isinstance(d, dict) or d.get("type") != "gp_regression":
            raise ConfigError("from_dict expects a dict written by GPRegression.to_dict (type 'gp_regression').")
        model = cls(
            kernel=None if d["kernel"] is None else Kernel.from_dict(d["kernel"]),
            noise_variance=d["noise_variance"],
            noise_bounds=tuple(d["noise_bounds"]),
            n_restarts=d["n_restarts"],
            normalize_y=d["normalize_y"],
            center_y=d.get("center_y", True),  # written before the option existed: centred
            standardize_x=d["standardize_x"],
            optimize=d["optimize"],
            jitter=d["jitter"],
        )
        f = d.get("fitted")
        if f is not None:
            model.kernel_ = Kernel.from_dict(f["kernel"])
            model.noise_variance_ = float(f["noise_variance"])
            model.X_train_ = check_finite_2d(f["X_train"], "X_train")
            model.y_train_ = check_finite_1d(f["y_train"], "y_train", length=model.X_train_.shape[0])
            model.x_scaler_ = None if f["x_scaler"] is None else Standardizer.from_dict(f["x_scaler"])
            model.y_mean_, model.y_std_ = float(f["y_mean"]), float(f["y_std"])
            model._Z = model.x_scaler_.transform(model.X_train_) if model.x_scaler_ is not None else model.X_train_
            model._t = (model.y_train_ - model.y_mean_) / model.y_std_
            model.fit_info_ = dict(f.get("fit_info") or {})
            model._factorise()
        return model

    def __repr__(self) -> str:
        state = f"fitted on {self.n_train} points" if self.is_fitted else "not fitted"
        return (
            f"GPRegression(kernel={self.kernel_ or self.kernel!r}, noise_variance={self.noise_variance_:.3g}, {state})"
        )


def _inverse_from_cholesky(L: np.ndarray) -> np.ndarray:
    """``(L L^T)^-1`` (n, n), symmetric, from the lower factor ``L`` (LAPACK ``potri``)."""
    inv, info = scipy.linalg.lapack.dpotri(L, lower=1)
    if info != 0:
        raise ModelFittingError(f"inverting K_y from its Cholesky factor failed (LAPACK info {info}).")
    lower = np.tril(inv)
    return lower + np.tril(lower, -1).T


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, float)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    return value
