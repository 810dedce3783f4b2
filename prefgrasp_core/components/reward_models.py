"""Built-in reward models: the GP preference outcome model and the GP regression context-parameter model.

``kernel`` selects the covariance, a registered kernel (a nested component, ``{type = name, ...params}`` or just the
name): ``"se"`` (ARD squared exponential, Eq. 2.2, the thesis) or, with the prefgrasp-kernels-additive plugin,
``"additive-se"`` (SE + SE with separate lengthscales, the thesis's §4.3 suggestion for a discontinuous grasp reward).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import Field, PositiveFloat, model_validator

from ..active import bald_information_gain, expected_information_gain
from ..config import ComponentOf, ComponentSpec, StrictModel, component_field
from ..gp.hyperprior import dimension_scaled_lengthscale_prior
from ..gp.kernels import Kernel, OptionKernel
from ..gp.likelihoods import Likelihood
from ..gp.preference import GPPreference, laplace_posterior
from ..gp.regression import GPRegression
from ..interfaces import PreferenceRewardModel, RegressionRewardModel, as_pairs
from ..validation import as_matrix, as_ties

if TYPE_CHECKING:
    from ..gp.laplace_state import LaplaceState

__all__ = ["GPPreferenceConfig", "GPPreferenceModel", "GPRegressionConfig", "GPRegressionModel"]

KernelSpec = Annotated[ComponentSpec, ComponentOf("kernels")]
KERNEL_HELP = "covariance function: a registered kernel, name or {type = name, ...its params}"


class GPPreferenceConfig(StrictModel):
    kernel: KernelSpec = component_field("se", description=KERNEL_HELP)
    noise: float = Field(1.0, gt=0, description="sigma_n of Eq. 2.7 (the oracle's assumed noise)")
    fit_noise: bool = False
    n_restarts: int = Field(1, ge=0)
    criterion: Literal["laplace-kl", "bald"] = Field("laplace-kl", description="information gain used by queries")
    lengthscale_prior: Literal["dimension-scaled", "none"] | tuple[PositiveFloat, PositiveFloat] = Field(
        "dimension-scaled",
        description="prior on every kernel lengthscale (in the model's input units, standardised outcomes); the "
        "fit maximises evidence + log prior (MAP-II): 'dimension-scaled' (default, an extension) Gamma(3, "
        "sqrt(2/d)) on d input columns, mode sqrt(2d); [concentration, rate] a Gamma prior of your own; "
        "'none' the thesis's plain evidence (Eq. 2.12c)",
    )
    likelihood: Literal["probit", "logit"] = Field(
        "probit",
        description="likelihood of a preference: 'probit' (Thurstone, Eq. 2.7) or 'logit' (Bradley-Terry, "
        "sigmoid(d / s) with s = (sqrt(pi)/2) noise: the probit's slope at d = 0, heavier tails)",
    )
    ties: Literal["drop", "model"] = Field(
        "model",
        description="'equal' answers: 'model' makes them data (ordinal probit with a tie band, used once the data "
        "hold a tie; needs likelihood = 'probit'); 'drop' records them and leaves them out of the model",
    )
    tie_band: float = Field(
        0.5,
        gt=0,
        description="half-width delta of the tie band in latent units (those of noise): an answer is 'equal' when "
        "the noisy utility difference lies within +-delta; the start of the search with fit_tie_band",
    )
    fit_tie_band: bool = Field(False, description="fit log tie_band with the kernel hyperparameters (evidence)")

    @model_validator(mode="after")
    def _check_ties(self):
        if self.ties == "model" and self.likelihood != "probit":
            raise ValueError(
                "ties: the tie band is an ordinal probit; with likelihood = 'logit' set ties = 'drop' "
                "(or keep likelihood = 'probit' to model 'equal' answers)"
            )
        return self


class GPRegressionConfig(StrictModel):
    kernel: KernelSpec = component_field("se", description=KERNEL_HELP)
    noise_variance: float = Field(0.1, gt=0, description="initial sigma_n^2, in units of the standardised targets")
    n_restarts: int = Field(2, ge=0)
    prior_mean: Literal["data", "zero"] = Field(
        "data",
        description="the GP's prior mean, where a prediction falls back away from the data: 'data' the mean of the "
        "targets (standardised targets); 'zero' 0, the thesis's Eq. 3.1 (targets scaled by their root mean square "
        "only) — with the outcome model's zero-mean latent reward, 0 is that model's prior reward",
    )


class GPPreferenceModel(PreferenceRewardModel):
    """Outcome reward model p(R_o | D_>, o) (Eq. 3.3–3.6).

    With ``option_dim`` set, the first input column is an option index and the kernel is
    ``OptionKernel * base``: independent latent functions per option tied together only through cross-option
    preferences (the no-ORM baseline's joint context-parameter model). Inputs are then not standardised by the
    model; the caller scales them.
    """

    def __init__(self, input_dim: int, config: GPPreferenceConfig | None = None, option_dim: bool = False):
        self.input_dim = input_dim
        self.config = config or GPPreferenceConfig()
        self.option_dim = option_dim
        self.model = GPPreference(
            kernel=self._kernel(),
            noise=self.config.noise,
            fit_noise=self.config.fit_noise,
            n_restarts=self.config.n_restarts,
            standardize_x=not option_dim,
            hyperprior=self._hyperprior(),
            likelihood=self.config.likelihood,
            tie_band=self.config.tie_band,
            fit_tie_band=self.config.fit_tie_band,
        )
        self._X = np.zeros((0, input_dim))
        self._pairs = np.zeros((0, 2), dtype=np.int64)
        self._ties = np.zeros((0, 2), dtype=np.int64)
        # hyperparameters optimised once: the incremental path keeps them (and their input scaling) between refits
        self._optimised = False
        # (X, pairs, ties, K, state) of the last information-gain call: a query scheme asks many
        self._before: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, LaplaceState | None] | None = None

    @property
    def uses_ties(self) -> bool:
        """``ties = "model"``: "equal" answers are data (:mod:`prefgrasp_core.gp.likelihoods`)."""
        return self.config.ties == "model"

    def _hyperprior(self) -> dict | None:
        """The configured lengthscale prior; ``d`` of the dimension-scaled one counts the columns the kernel
        relates by distance (not the option index of ``option_dim``)."""
        prior = self.config.lengthscale_prior
        if prior == "none":
            return None
        if prior == "dimension-scaled":
            return {"lengthscale": dimension_scaled_lengthscale_prior(self.input_dim - int(self.option_dim))}
        return {"lengthscale": tuple(prior)}

    def _kernel(self) -> Kernel:
        if not self.option_dim:
            return self.config.kernel.build(self.input_dim)
        base = self.config.kernel.build(self.input_dim - 1)
        base = _shift_active_dims(base, 1)
        return OptionKernel(dim=0) * base

    @property
    def n_train(self) -> int:
        return self._X.shape[0]

    def _fit(self, X: np.ndarray, pairs: np.ndarray, rng, optimize: bool) -> None:
        self._fit_with_ties(X, pairs, np.zeros((0, 2), dtype=np.int64), rng, optimize)

    def _fit_with_ties(self, X: np.ndarray, pairs: np.ndarray, ties: np.ndarray, rng, optimize: bool) -> None:
        if self.incremental and self._optimised and not optimize and self.model.extends_fit(X, pairs, ties):
            self.model.extend_fit(X, pairs, ties)  # hyperparameters and scaling kept: no refactorisation
            self._X, self._pairs, self._ties = X.copy(), pairs.copy(), ties.copy()
            self._before = None
            return
        f_init = None
        if self.n_train and X.shape[0] >= self.n_train and np.array_equal(X[: self.n_train], self._X):
            old = self.model.latent_
            if X.shape[0] > self.n_train:
                new_mean, _ = self.model.predict(X[self.n_train :])
                f_init = np.concatenate([old, new_mean])
            else:
                f_init = old
        compared = pairs.shape[0] + ties.shape[0] > 0
        self.model.max_evidence_pairs = self.evidence_subset
        self.model.fit(X, pairs, rng=rng, f_init=f_init, optimize=optimize and compared, ties=ties)
        self._optimised = self._optimised or (optimize and compared)
        self._X, self._pairs, self._ties = X.copy(), pairs.copy(), ties.copy()
        self._before = None

    def _likelihood(self, ties: np.ndarray) -> Likelihood:
        """The likelihood for data with ``ties``: the fitted one's band (or the configured band) when there are ties."""
        if ties.shape[0] == 0:
            return Likelihood(self.config.likelihood)
        band = self.model.tie_band_ if self.model.tie_band_ is not None else self.config.tie_band
        return Likelihood(self.config.likelihood, band)

    def _kernel_now(self) -> Kernel:
        kernel = self.model.kernel_ if self.model.kernel_ is not None else self.model.kernel
        assert kernel is not None  # the model is built with one
        return kernel

    def _gram(self, X: np.ndarray) -> np.ndarray:
        K = self._kernel_now()(self.model.transform(X))
        K[np.diag_indices_from(K)] += self.model.jitter
        return K

    def _predict(self, X: np.ndarray):
        if self.n_train == 0:
            return np.zeros(X.shape[0]), self._kernel_now().diag(self.model.transform(X))
        return self.model.predict(X)

    def predict_mean(self, X) -> np.ndarray:
        """The predictive mean of :meth:`predict` without its variance (``O(n q)`` instead of ``O(m^2 q)``)."""
        X = as_matrix(X, "X", self.input_dim)
        if self.n_train == 0:
            return np.zeros(X.shape[0])
        return self.model.predict_mean(X)

    def prob_prefer(self, Xa, Xb) -> np.ndarray:
        return self.model.prob_prefer(np.asarray(Xa, float), np.asarray(Xb, float))

    def predict_joint(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Joint Laplace predictive (Eq. 3.4, 3.5 with the full covariance) at rows of X (q, d); the GP prior
        (zero mean, K + jitter) before the first fit."""
        X = np.asarray(X, dtype=float)
        if self.n_train == 0:
            return np.zeros(X.shape[0]), self._gram(X)
        return self.model.predict(X, full_cov=True)

    @property
    def answer_noise(self) -> float:
        return float(self.model.noise_)

    def information_gain(self, X, pairs, candidate, criterion=None, ties=None) -> float:
        """Expected information gain (nats) of ``candidate`` with hyperparameters fixed (Eq. 3.7, or BALD).

        With ``ties`` modelled (``ties = "model"`` and at least one tie) the answer has three outcomes, first,
        second and equal, and both criteria take all three into account (:mod:`prefgrasp_core.active`)."""
        X = np.asarray(X, dtype=float)
        pairs = as_pairs(pairs, X.shape[0])
        ties = as_ties(ties if self.uses_ties else None, X.shape[0])
        likelihood = self._likelihood(ties)
        if (criterion or self.config.criterion) == "bald":
            a, b = candidate
            mean, cov = self.predict_joint(X[[a, b]])
            return float(bald_information_gain(mean, cov, self.model.noise_, likelihood))
        cached = self._before
        if (
            cached is not None
            and np.array_equal(cached[0], X)
            and np.array_equal(cached[1], pairs)
            and np.array_equal(cached[2], ties)
        ):
            K, state = cached[3], cached[4]
        else:
            state = None
            n = self.n_train
            same_data = np.array_equal(pairs, self._pairs) and np.array_equal(ties, self._ties)
            if self.incremental and n and same_data and self.model.extends_fit(X, pairs, ties):
                K, state = self.model.extended(X, exact_hessian=True)  # the fitted MAP on the new points: no solve
            else:
                K = self._gram(X)
            if state is None and n and X.shape[0] >= n and np.array_equal(X[:n], self._X) and same_data:
                # the fitted MAP extended to new, not yet compared points (their a = K^-1 f is exactly 0)
                a0 = np.concatenate([self.model.state_.a, np.zeros(X.shape[0] - n)])
                state = laplace_posterior(K, pairs, self.model.noise_, a_init=a0, ties=ties, likelihood=likelihood)
            self._before = (X.copy(), pairs.copy(), ties.copy(), K, state)
        gain = expected_information_gain(
            K, pairs, self.model.noise_, tuple(candidate), state=state, ties=ties, likelihood=likelihood
        )
        return float(gain.value)

    @property
    def fit_info(self) -> dict[str, Any]:
        """The GP's last fit: log evidence, optimiser starts and evaluations (see ``GPPreference.fit``)."""
        return self.model.fit_info_

    def to_dict(self) -> dict[str, Any]:
        return {"type": "gp-preference", "config": self.config.model_dump(), "model": self.model.to_dict()}


def _shift_active_dims(kernel: Kernel, offset: int) -> Kernel:
    """The same kernel reading columns shifted by ``offset`` (through its JSON form, so composites work)."""
    spec = kernel.to_dict()

    def shift(node):
        if isinstance(node, dict):
            out = {k: shift(v) for k, v in node.items()}
            if "active_dims" in node:
                dims = node["active_dims"]
                n = node.get("input_dim")
                if dims is None:
                    dims = list(range(n)) if n is not None else None
                out["active_dims"] = None if dims is None else [int(d) + offset for d in dims]
            return out
        if isinstance(node, list):
            return [shift(v) for v in node]
        return node

    return Kernel.from_dict(shift(spec))


class GPRegressionModel(RegressionRewardModel):
    """Context-parameter reward model p(R_{s omega} | D^k, s, omega) (Eq. 3.1–3.2), one per option."""

    def __init__(self, input_dim: int, config: GPRegressionConfig | None = None):
        self.input_dim = input_dim
        self.config = config or GPRegressionConfig()
        self.model = GPRegression(
            kernel=self.config.kernel.build(input_dim),
            noise_variance=self.config.noise_variance,
            n_restarts=self.config.n_restarts,
            center_y=self.config.prior_mean == "data",
        )
        self.fitted = False

    def _fit(self, X, y, rng, optimize) -> None:
        self.model.lean_evidence = self.model.grow_factor = self.incremental
        self.model.max_evidence_points = self.evidence_subset
        # random restarts at every optimisation, on the incremental path too: warm-started alone, a refit can follow
        # the changing targets into a degenerate optimum (every lengthscale at its lower bound, no noise) and never
        # leave it, which stalled learning in 5 of 10 ball-throw trials
        self.model.fit(X, y, rng=rng, optimize=None if optimize else False)
        self.fitted = True

    def _predict(self, X):
        return self.model.predict(X)

    def _prior_variance(self, X):
        return self.model.prior_variance(X)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "gp-regression", "config": self.config.model_dump(), "model": self.model.to_dict()}
