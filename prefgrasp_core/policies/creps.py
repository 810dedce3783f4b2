"""Contextual relative entropy policy search (REPS) with CECER covariance shrinkage.

The lower-level policy of one option is a linear-Gaussian policy over motion parameters
omega (d_omega,) given a context s (ds,) (Eq. 3.12a),

    pi(omega | s) = N(omega | phi(s)^T w, Sigma),   w (M', d_omega),  Sigma (d_omega, d_omega),

with RBF context features phi (see :mod:`prefgrasp_core.policies.features`). One update from
N samples (s_i, omega_i, R_i) drawn from the current policy q does:

1. Dual of contextual REPS (Eq. 2.22), sample version with V(s) = phi_V(s)^T v,

       g(eta, v) = eta * eps + v^T phi_hat + eta * log (1/N) sum_i exp((R_i - V(s_i)) / eta),

   phi_hat = (1/N) sum_i phi_V(s_i), minimised over (log eta, v) by L-BFGS-B with the analytic
   gradient (:mod:`prefgrasp_core.policies.reps_dual`). At the optimum the weights below have
   KL(d || uniform) = eps (or less, if the bound cannot be reached) and match the observed feature mean.
2. Sample weights d_i proportional to exp((R_i - V(s_i)) / eta) (Eq. 2.23), normalised to sum 1.
3. Weighted maximum likelihood mean weights (Eq. 3.14), w = (Phi^T D Phi + ridge I)^-1 Phi^T D Omega;
   with ``mean_prior = n0 > 0`` the MAP weights under a Gaussian prior centred on the current weights
   w_q, w = (Phi^T D Phi + ridge I + (n0 / N_eff) I)^-1 (Phi^T D Omega + (n0 / N_eff) w_q).
4. Weighted covariance of the residuals (Eq. 3.12b) with denominator 1 - sum_i d_i^2.
5. CECER (Eq. 3.15-3.16): Sigma = lambda Sigma_q + (1 - lambda) Sigma_omega with lambda chosen so
   that the entropy (Eq. 2.14) drops by Delta H = alpha * N_eff, N_eff = 1 / sum_i d_i^2.
6. Symmetrise Sigma and floor its eigenvalues so that it stays positive definite.

Steps 1-2 are :mod:`prefgrasp_core.policies.reps_dual`, steps 3-4
:mod:`prefgrasp_core.policies.linear_gaussian`, steps 5-6 :mod:`prefgrasp_core.policies.cecer`; this
module holds the policy (:class:`ContextualREPS`) and re-exports their public functions.

Deviations from the thesis, all deliberate:

* Rewards are standardised before the dual is solved. REPS weights are invariant to a shift of
  R (the normalisation of d cancels it, and g only moves by the shift) and a scaling R -> c R
  only rescales the optimum to (c eta, c v); reported eta and dual values are in the original
  reward units.
* The ridge term in step 3 (1e-6 in the lower-policy config, on the normalised weights) keeps the solve defined
  when Phi is rank deficient (fewer effective samples than features, duplicate centres).
* ``mean_prior`` (0: Eq. 3.14 as printed) shrinks the new mean weights towards the current
  ones with the weight of n0 pseudo-samples. The sample weights of Eq. 2.23 keep the new *sample
  distribution* within KL eps of the old one, but the weighted ML fit of the mean is unconstrained
  wherever the effective samples say little: in context regions with few (or few heavily weighted)
  samples, and beyond the sampled contexts, where the RBF features extrapolate. There a few weighted
  samples can move the mean arbitrarily far (measured on the ball-throwing task: in some trials the
  left arm's mean throw reached 30-45 m/s at goals beyond its sampled ones after its first
  updates, and stayed there). With the prior, a region without evidence keeps the current policy, and where the data are
  informative (N_eff >> n0) the fit is Eq. 3.14.
* Eq. 3.12b corrects only for the estimated mean of the sample weights, not for the M' fitted
  regression parameters; it is kept as in the thesis.
* If all rewards are identical, every eta gives uniform weights; the dual is then skipped and
  eta is reported as +inf (infinitely soft weighting).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.linalg

from prefgrasp_core.errors import ConfigError, InvalidData
from prefgrasp_core.gp.linalg import check_finite_1d, check_finite_2d
from prefgrasp_core.policies.cecer import _floor_eigenvalues, cecer_lambda, gaussian_entropy
from prefgrasp_core.policies.features import RBFContextFeatures
from prefgrasp_core.policies.linear_gaussian import weighted_linear_gaussian_fit
from prefgrasp_core.policies.reps_dual import DualSolution, _kl_to_uniform, reps_dual, solve_reps_dual

__all__ = [
    "REPSUpdateInfo",
    "DualSolution",
    "ContextualREPS",
    "reps_dual",
    "solve_reps_dual",
    "weighted_linear_gaussian_fit",
    "cecer_lambda",
    "gaussian_entropy",
]


@dataclass
class REPSUpdateInfo:
    """Diagnostics of one :meth:`ContextualREPS.update`.

    ``eta`` and ``dual_value`` are in the units of the rewards passed in; ``kl`` is
    KL(d || uniform) = sum_i d_i log(N d_i) of the sample weights; ``n_eff`` = 1 / sum_i d_i^2;
    ``cecer_lambda`` is None when CECER is disabled; entropies are Eq. 2.14 of the covariance
    before and after the update.
    """

    eta: float
    kl: float
    n_eff: float
    cecer_lambda: float | None
    entropy_before: float
    entropy_after: float
    n_samples: int
    dual_value: float
    converged: bool

    def to_dict(self) -> dict:
        """JSON-safe dict; non-finite floats (eta = inf for identical rewards) become None."""
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        return out


class ContextualREPS:
    """Linear-Gaussian contextual policy pi(omega | s) = N(phi(s)^T w, Sigma), updated by REPS.

    The data (``mean``, ``cov``, ``features``) are positional, the settings keyword-only. Those the
    lower-policy config owns (``epsilon``, ``cecer_alpha``, ``ridge``, ``mean_prior``, ``free_bias``)
    have no default here: their defaults live once, in ``components.lower.CREPSConfig``, which every
    experiment uses. The settings no config exposes keep their defaults here.

    Args:
        mean: (d_omega,) initial mean; w starts so that the mean is ``mean`` for every context
            (bias weights = mean, others 0). Without a bias feature a constant cannot be
            represented exactly; w is then the ridge least-squares fit of ``mean`` at the centres.
        cov: (d_omega, d_omega) positive-definite initial covariance.
        features: context features phi of the policy mean.
        epsilon: KL bound of the REPS update (Eq. 2.18).
        cecer_alpha: alpha of CECER, Delta H = alpha * N_eff (Eq. 3.16); None disables CECER.
        ridge: ridge of the weighted mean fit (Eq. 3.14 deviation).
        free_bias: leave the bias weight out of the ridge. With the ridge on every weight, the fit of a
            context-independent mean spreads it over the bias and the (nearly collinear) RBF features
            of the centres, so far from the centres, where the RBF features vanish, the mean shrinks
            towards 0 (measured: half of the demonstrations' palm positions on familiar objects).
        mean_prior: n0 >= 0 pseudo-samples of a Gaussian prior on the new mean weights centred on
            the current ones (see the module docstring); 0 is Eq. 3.14.
        min_eigenvalue: floor of the covariance eigenvalues after an update.
        bounds: optional (d_omega, 2) [low, high] parameter ranges, kept as ``param_bounds`` for
            documentation only; samples are never clipped (clipping would bias the update).
        value_features: features phi_V of the REPS baseline V(s); default ``features``.
            Keep their number well below the batch size: a V that can interpolate the rewards
            makes every weight uniform and stalls learning.
    """

    def __init__(
        self,
        mean: Any,
        cov: Any,
        features: RBFContextFeatures,
        *,
        epsilon: float,
        cecer_alpha: float | None,
        ridge: float,
        mean_prior: float,
        free_bias: bool,
        min_eigenvalue: float = 1e-10,
        bounds: Any = None,
        value_features: RBFContextFeatures | None = None,
    ) -> None:
        mean, cov = _check_mean_and_cov(mean, cov)
        _check_features(features, value_features)
        epsilon = float(epsilon)
        if not (math.isfinite(epsilon) and epsilon > 0.0):
            raise ConfigError(f"epsilon must be a positive finite KL bound, got {epsilon}.")
        if cecer_alpha is not None:
            cecer_alpha = float(cecer_alpha)
            if not (math.isfinite(cecer_alpha) and cecer_alpha >= 0.0):
                raise ConfigError(f"cecer_alpha must be None or a finite number >= 0, got {cecer_alpha}.")
        ridge = float(ridge)
        if not (math.isfinite(ridge) and ridge >= 0.0):
            raise ConfigError(f"ridge must be a finite number >= 0, got {ridge}.")
        mean_prior = float(mean_prior)
        if not (math.isfinite(mean_prior) and mean_prior >= 0.0):
            raise ConfigError(f"mean_prior counts pseudo-samples and must be a finite number >= 0, got {mean_prior}.")
        min_eigenvalue = float(min_eigenvalue)
        if not (math.isfinite(min_eigenvalue) and min_eigenvalue > 0.0):
            raise ConfigError(f"min_eigenvalue must be positive and finite, got {min_eigenvalue}.")

        self.features = features
        self.value_features = value_features if value_features is not None else features
        self.epsilon = epsilon
        self.cecer_alpha = cecer_alpha
        self.ridge = ridge
        self.mean_prior = mean_prior
        self.free_bias = bool(free_bias) and features.bias
        self.min_eigenvalue = min_eigenvalue
        self.param_bounds = _check_param_bounds(bounds, mean.shape[0])
        self.cov = cov
        self.w = self._constant_mean_weights(mean)

    # ------------------------------------------------------------------ shapes
    @property
    def param_dim(self) -> int:
        return int(self.w.shape[1])

    @property
    def context_dim(self) -> int:
        return self.features.context_dim

    def _constant_mean_weights(self, mean: np.ndarray) -> np.ndarray:
        w = np.zeros((self.features.n_features, mean.shape[0]))
        if self.features.bias:
            w[0] = mean
            return w
        Phi = self.features(self.features.centres)
        A = Phi.T @ Phi + max(self.ridge, 1e-10) * np.eye(Phi.shape[1])
        return np.linalg.solve(A, Phi.T @ np.tile(mean, (Phi.shape[0], 1)))

    def _contexts(self, S: Any, name: str = "S") -> tuple[np.ndarray, bool]:
        """(n, ds) contexts and whether a single (ds,) context was given."""
        arr = np.asarray(S, dtype=float)
        if arr.ndim == 1:
            if arr.shape[0] != self.context_dim:
                raise InvalidData(
                    f"{name} given as a 1-D array must be one context of length {self.context_dim}, "
                    f"got length {arr.shape[0]}; pass several contexts as ({arr.shape[0]}, "
                    f"{self.context_dim})."
                )
            arr = arr[None, :]
            single = True
        else:
            single = False
        arr = check_finite_2d(arr, name)
        if arr.shape[1] != self.context_dim:
            raise InvalidData(f"{name} has {arr.shape[1]} context dimensions, expected {self.context_dim}.")
        return arr, single

    # ------------------------------------------------------------------ policy
    def mean_action(self, S: Any) -> np.ndarray:
        """Policy mean phi(s)^T w (Eq. 3.12a): (n, d_omega) for S (n, ds), (d_omega,) for S (ds,)."""
        S2, single = self._contexts(S)
        M = self.features(S2) @ self.w
        return M[0] if single else M

    def sample(self, S: Any, rng: np.random.Generator) -> np.ndarray:
        """One omega ~ pi(omega | s) per context: (n, d_omega) for S (n, ds), (d_omega,) for S (ds,)."""
        S2, single = self._contexts(S)
        L = np.linalg.cholesky(self.cov)
        mean = self.features(S2) @ self.w
        out = mean + rng.standard_normal(mean.shape) @ L.T
        return out[0] if single else out

    def log_prob(self, S: Any, W: Any) -> np.ndarray | float:
        """log N(omega_i | phi(s_i)^T w, Sigma): (n,) for S (n, ds), W (n, d_omega); float for one pair."""
        S2, single = self._contexts(S)
        W2 = np.atleast_2d(np.asarray(W, dtype=float))
        W2 = check_finite_2d(W2, "W")
        if W2.shape != (S2.shape[0], self.param_dim):
            raise InvalidData(f"W must have shape ({S2.shape[0]}, {self.param_dim}), got {np.shape(W)}.")
        L = np.linalg.cholesky(self.cov)
        resid = W2 - self.features(S2) @ self.w
        z = scipy.linalg.solve_triangular(L, resid.T, lower=True)
        logdet = 2.0 * float(np.sum(np.log(np.diag(L))))
        lp = -0.5 * (np.sum(z**2, axis=0) + logdet + self.param_dim * math.log(2.0 * math.pi))
        return float(lp[0]) if single else lp

    def entropy(self) -> float:
        """Entropy of the policy's Gaussian (Eq. 2.14); the same for every context."""
        return gaussian_entropy(self.cov)

    # ------------------------------------------------------------------ update
    def update(self, S: Any, W: Any, R: Any) -> REPSUpdateInfo:
        """One contextual REPS update from N >= 2 samples drawn from the current policy.

        Args:
            S: (N, ds) contexts; W: (N, d_omega) sampled parameters; R: (N,) rewards.

        Steps 1-6 of the module docstring. The old covariance is the CECER anchor Sigma_q.

        Raises:
            InvalidData: non-finite or mis-shaped inputs, mismatched N, or N < 2.
        """
        S2, W2, R1 = self._check_samples(S, W, R)
        N = S2.shape[0]
        dual = solve_reps_dual(R1, self.value_features(S2), self.epsilon)
        d = dual.weights
        n_eff = 1.0 / float(np.sum(d**2))
        w_new, Sigma_omega = weighted_linear_gaussian_fit(
            self.features(S2),
            W2,
            d,
            self.ridge,
            self.w,
            prior_weight=self.mean_prior / n_eff,
            free_columns=int(self.free_bias),
        )

        Sigma_q = self.cov
        entropy_before = gaussian_entropy(Sigma_q)
        lam: float | None = None
        if self.cecer_alpha is not None:
            lam = cecer_lambda(Sigma_q, Sigma_omega, self.cecer_alpha * n_eff)
            Sigma_new = lam * Sigma_q + (1.0 - lam) * Sigma_omega
        else:
            Sigma_new = Sigma_omega
        Sigma_new = _floor_eigenvalues(Sigma_new, self.min_eigenvalue)

        self.w = w_new
        self.cov = Sigma_new
        return REPSUpdateInfo(
            eta=float(dual.eta),
            kl=_kl_to_uniform(d),
            n_eff=n_eff,
            cecer_lambda=lam,
            entropy_before=entropy_before,
            entropy_after=gaussian_entropy(Sigma_new),
            n_samples=N,
            dual_value=float(dual.dual_value),
            converged=dual.converged,
        )

    def _check_samples(self, S: Any, W: Any, R: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        S2 = check_finite_2d(S, "S")
        if S2.shape[1] != self.context_dim:
            raise InvalidData(f"S has {S2.shape[1]} context dimensions, expected {self.context_dim}.")
        W2 = check_finite_2d(W, "W")
        if W2.shape[1] != self.param_dim:
            raise InvalidData(f"W has {W2.shape[1]} parameters per row, expected {self.param_dim}.")
        R1 = check_finite_1d(R, "R")
        N = S2.shape[0]
        if W2.shape[0] != N or R1.shape[0] != N:
            raise InvalidData(
                f"S, W and R must have the same number of samples, got {N}, {W2.shape[0]}, {R1.shape[0]}."
            )
        if N < 2:
            raise InvalidData(f"S needs at least 2 samples for a REPS update, got {N}.")
        return S2, W2, R1

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        """JSON-safe state; value features are stored only if they differ from ``features``."""
        return {
            "type": "ContextualREPS",
            "w": self.w.tolist(),
            "cov": self.cov.tolist(),
            "features": self.features.to_dict(),
            "value_features": None if self.value_features is self.features else self.value_features.to_dict(),
            "epsilon": self.epsilon,
            "cecer_alpha": self.cecer_alpha,
            "ridge": self.ridge,
            "free_bias": self.free_bias,
            "mean_prior": self.mean_prior,
            "min_eigenvalue": self.min_eigenvalue,
            "param_bounds": None if self.param_bounds is None else self.param_bounds.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> ContextualREPS:
        try:
            features = RBFContextFeatures.from_dict(d["features"])
            vf = d.get("value_features")
            w = check_finite_2d(d["w"], "w")
            cov = np.asarray(d["cov"], dtype=float)
            if w.shape[0] != features.n_features:
                raise InvalidData(f"w has {w.shape[0]} rows but the features have {features.n_features}.")
            obj = cls(
                mean=np.zeros(w.shape[1]),
                cov=cov,
                features=features,
                epsilon=d["epsilon"],
                cecer_alpha=d.get("cecer_alpha"),
                # files written before these settings existed: the values those versions used
                ridge=d.get("ridge", 1e-6),
                free_bias=d.get("free_bias", False),
                mean_prior=d.get("mean_prior", 0.0),
                min_eigenvalue=d.get("min_eigenvalue", 1e-10),
                bounds=d.get("param_bounds"),
                value_features=None if vf is None else RBFContextFeatures.from_dict(vf),
            )
        except KeyError as exc:
            raise InvalidData(f"ContextualREPS dict is missing the key {exc}.") from exc
        obj.w = w
        return obj

    def __repr__(self) -> str:
        return (
            f"ContextualREPS(param_dim={self.param_dim}, context_dim={self.context_dim}, "
            f"n_features={self.features.n_features}, epsilon={self.epsilon:g}, "
            f"cecer_alpha={self.cecer_alpha})"
        )


def _check_mean_and_cov(mean: Any, cov: Any) -> tuple[np.ndarray, np.ndarray]:
    mean = check_finite_1d(mean, "mean")
    dim = mean.shape[0]
    if dim == 0:
        raise InvalidData("mean must have at least one parameter.")
    cov = np.asarray(cov, dtype=float)
    if cov.shape != (dim, dim):
        raise InvalidData(f"cov must have shape ({dim}, {dim}) to match mean, got {cov.shape}.")
    if not np.all(np.isfinite(cov)):
        raise InvalidData("cov contains NaN/inf entries.")
    if not np.allclose(cov, cov.T, rtol=1e-8, atol=1e-12):
        raise InvalidData("cov must be symmetric.")
    cov = 0.5 * (cov + cov.T)
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError as exc:
        raise InvalidData("cov must be positive definite; pass e.g. a diagonal of variances.") from exc
    return mean, cov


def _check_features(features: Any, value_features: Any) -> None:
    if not isinstance(features, RBFContextFeatures):
        raise ConfigError("features must be an RBFContextFeatures instance.")
    if value_features is not None:
        if not isinstance(value_features, RBFContextFeatures):
            raise ConfigError("value_features must be an RBFContextFeatures instance or None.")
        if value_features.context_dim != features.context_dim:
            raise ConfigError(
                f"value_features expect {value_features.context_dim} context dimensions but "
                f"features expect {features.context_dim}."
            )


def _check_param_bounds(bounds: Any, dim: int) -> np.ndarray | None:
    if bounds is None:
        return None
    param_bounds = np.asarray(bounds, dtype=float)
    if param_bounds.shape != (dim, 2) or not np.all(param_bounds[:, 0] <= param_bounds[:, 1]):
        raise ConfigError(f"bounds must be ({dim}, 2) rows [low, high] with low <= high.")
    return param_bounds
