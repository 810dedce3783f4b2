"""Reward estimation: the strategy that turns answered comparisons into the rewards the policies are learned from.
The learner picks one from the config once (``reward_source`` and ``use_outcome_model``).

* :class:`DualEstimation` — the thesis's dual reward estimation (Algorithm 1): an outcome reward model
  p(R_o | D_>, o) learned from preferences over outcome features o = phi(tau) (Eq. 3.3–3.6), and per option a
  context-parameter model p(R_{s omega} | D^k, s, omega) regressed on the outcome model's predicted means
  (Eq. 3.1–3.2).
* :class:`JointPreferenceEstimation` — the thesis's no-ORM baseline: one preference GP directly over
  z = (k, s, omega), with a kernel that is zero across options (independent latent rewards per option, tied to each
  other only by cross-option preferences). It is both the items' and the policies' reward model.
* :class:`TrueRewardEstimation` — a reference, not a learner from preferences (``reward_source = "true-reward"``):
  the task's true reward of each rollout (Eq. 4.6 for grasping) stands in for the outcome model, the per-option
  context-parameter models regress it as in :class:`DualEstimation`, and no question is asked. It separates policy
  search from reward learning: the gap between it and the preference learner is what learning the reward costs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError, InvalidData
from ..interfaces import LowerPolicy, PreferenceRewardModel, RegressionRewardModel, Rollout
from ..runs.serialize import plain_info
from .data import PreferenceData
from .viewed_regression import ViewedRegression

__all__ = [
    "RewardEstimation",
    "PreferenceEstimation",
    "DualEstimation",
    "JointPreferenceEstimation",
    "TrueRewardEstimation",
    "make_estimation",
]


class RewardEstimation(ABC):
    """What the learner asks of its reward models. Items are indices into ``data.items``."""

    #: False: the strategy learns from no answer, so the learner asks no question at all
    asks_questions: bool = True

    def __init__(self, data: PreferenceData, fit_rng: np.random.Generator):
        self.data = data
        self.fit_rng = fit_rng

    @property
    def models_ties(self) -> bool:
        """Whether "equal" answers are data (else they are recorded and dropped)."""
        return False

    def predictive(self, items: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """Joint predictive (mean (q,), covariance (q, q)) of stored items' rewards, for the pair query schemes."""
        raise InvalidData(f"{type(self).__name__} has no preference model to predict the answers of questions")

    @property
    def answer_noise(self) -> float | None:
        """sigma_n of the answer likelihood (Eq. 2.7), or None without a preference model."""
        return None

    @abstractmethod
    def item_features(self, rollout: Rollout) -> np.ndarray:
        """The stored input of a valid rollout about to become an item (the preference model's, if there is one)."""

    @abstractmethod
    def predict_reward(self, option: int, S: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Context-parameter reward of ``option``: mean (q,) and variance (q,) of R_{s omega} at rows of (S, W)."""

    def reward_prior_variance(self, option: int, S: np.ndarray, W: np.ndarray) -> np.ndarray:
        """Prior variance (q,) of R_{s omega} of ``option`` at rows of (S, W) (``learner.matching_prior =
        "evidence"``); a strategy without a regression per option refuses."""
        raise ConfigError(
            f'learner.matching_prior = "evidence" needs a reward model per option; {type(self).__name__} has none '
            '(use_outcome_model = false fits one joint model): use matching_prior = "fixed"'
        )

    @abstractmethod
    def outcome_reward(self, items: Sequence[int]) -> np.ndarray:
        """Estimated reward (len(items),) of stored items: the targets of policy updates and query schemes."""

    @abstractmethod
    def information_gain(self, a: int, b: int, criterion: str | None = None) -> float:
        """Expected information gain (nats) of asking whether item a is better than item b (Eq. 3.7)."""

    @abstractmethod
    def refit_preferences(self, optimize: bool) -> None:
        """Refit to all items and answered pairs (hyperparameters too if ``optimize``)."""

    @abstractmethod
    def update_models(self, optimize: bool = True) -> dict[str, Any]:
        """Refit every reward model, with its hyperparameters unless ``optimize`` is False (then they are kept);
        returns the ``model_update`` event's payload."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe state of the models for checkpoints."""


class PreferenceEstimation(RewardEstimation):
    """A strategy built on a preference model fitted to the answered comparisons of the items."""

    def __init__(self, preference_model: PreferenceRewardModel, data: PreferenceData, fit_rng: np.random.Generator):
        super().__init__(data, fit_rng)
        self.preference_model = preference_model
        #: after the first model update, refits with the hyperparameters kept wait until the model is next read (set
        #: with ``learner.incremental``): the answers given in between are then added in one solve, to the same MAP
        self.defer_refits = False
        self._stale = False
        self._updated = False

    def fresh(self) -> None:
        """Carry out a deferred refit (:attr:`defer_refits`) before the preference model is read."""
        if self._stale:
            self._stale = False
            self._fit(optimize=False)

    def outcome_reward(self, items: Sequence[int]) -> np.ndarray:
        """Predicted mean reward (len(items),) of stored items: the targets of policy updates and query schemes."""
        self.fresh()
        X = self.data.item_matrix()[items]
        return self.preference_model.predict_mean(X)

    @property
    def models_ties(self) -> bool:
        """Whether "equal" answers are data for the preference model (its ``uses_ties``; else they are dropped)."""
        return self.preference_model.uses_ties

    def _ties(self) -> dict[str, np.ndarray]:
        """The ``ties=`` keyword for the preference model: the stored ties if it models them, else nothing."""
        return {"ties": self.data.tie_array()} if self.models_ties else {}

    def predictive(self, items: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """Joint predictive of stored items' latent rewards: mean (q,) and covariance (q, q) (see
        :meth:`PreferenceRewardModel.predict_joint`)."""
        self.fresh()
        return self.preference_model.predict_joint(self.data.item_matrix()[list(items)])

    @property
    def answer_noise(self) -> float | None:
        return self.preference_model.answer_noise

    def information_gain(self, a: int, b: int, criterion: str | None = None) -> float:
        """Eq. 3.7 (``criterion``: see :meth:`PreferenceRewardModel.information_gain`)."""
        self.fresh()
        return self.preference_model.information_gain(
            self.data.item_matrix(), self.data.pair_array(), (a, b), criterion=criterion, **self._ties()
        )

    def refit_preferences(self, optimize: bool) -> None:
        """Refit the preference model to all items, pairs and (if it models them) ties; hyperparameters too if
        ``optimize`` (a refit without is deferred with :attr:`defer_refits`)."""
        if not self.data.items:
            return
        if self.defer_refits and self._updated and not optimize:
            self._stale = True
            return
        self._stale = False
        self._fit(optimize)

    def _fit(self, optimize: bool) -> None:
        self.preference_model.fit(
            self.data.item_matrix(), self.data.pair_array(), rng=self.fit_rng, optimize=optimize, **self._ties()
        )

    def update_models(self, optimize: bool = True) -> dict[str, Any]:
        self.refit_preferences(optimize=optimize)
        self.fresh()
        self._updated = True
        self._refit_others(optimize)
        ties = {"ties": len(self.data.ties)} if self.data.ties else {}  # no key when there are none
        return {
            "pairs": len(self.data.pairs),
            **ties,
            "items": len(self.data.items),
            "fit": plain_info(self.preference_model.fit_info),
        }

    def _refit_others(self, optimize: bool) -> None:  # noqa: B027  (an optional hook: empty by default)
        """Models fitted after the preference model, with their hyperparameters if ``optimize`` (default: none)."""

    def to_dict(self) -> dict[str, Any]:
        self.fresh()
        return {"outcome_model": self.preference_model.to_dict(), "parameter_models": {}}


def _fit_parameter_models(
    models: Mapping[int, RegressionRewardModel],
    data: PreferenceData,
    targets,
    fit_rng: np.random.Generator,
    optimize: bool = True,
) -> None:
    """Eq. 3.1–3.2: each option's GP regresses ``targets(items)`` of its items on their (s, omega)."""
    for k, model in models.items():
        items = data.option_items(k)
        if items:
            model.fit(np.hstack(data.contexts_and_motions(items)), targets(items), rng=fit_rng, optimize=optimize)


class DualEstimation(PreferenceEstimation):
    """Outcome reward model over o plus one context-parameter GP per option (Algorithm 1, Eq. 3.1–3.6)."""

    def __init__(
        self,
        outcome_model: PreferenceRewardModel,
        parameter_models: Mapping[int, RegressionRewardModel],
        data: PreferenceData,
        fit_rng: np.random.Generator,
    ):
        super().__init__(outcome_model, data, fit_rng)
        self.parameter_models = dict(parameter_models)

    def item_features(self, rollout: Rollout) -> np.ndarray:
        return rollout.outcome.copy()

    def predict_reward(self, option, S, W):
        return self.parameter_models[option].predict(np.hstack([S, W]))

    def reward_prior_variance(self, option, S, W):
        return self.parameter_models[option].prior_variance(np.hstack([S, W]))

    def _refit_others(self, optimize: bool) -> None:
        """Eq. 3.1–3.2 on the outcome model's predicted means."""
        _fit_parameter_models(self.parameter_models, self.data, self.outcome_reward, self.fit_rng, optimize)

    def to_dict(self) -> dict[str, Any]:
        self.fresh()
        return {
            "outcome_model": self.preference_model.to_dict(),
            "parameter_models": {str(k): m.to_dict() for k, m in self.parameter_models.items()},
        }


class JointPreferenceEstimation(PreferenceEstimation):
    """The no-ORM baseline: one preference GP over z = (k, (s, omega) scaled), the option index in column 0.

    The (s, omega) columns are scaled once, at the first stored item, so that one kernel fits all options: the
    motion parameters by the initial policies' mean and spread (averaged over the options), the local context by the
    first option's policy's :attr:`~prefgrasp_core.interfaces.LowerPolicy.context_scale` (1 if it has none).
    """

    def __init__(
        self,
        model: PreferenceRewardModel,
        task,
        options: Sequence[int],
        policies: Mapping[int, LowerPolicy],
        data: PreferenceData,
        fit_rng: np.random.Generator,
    ):
        super().__init__(model, data, fit_rng)
        self.task = task
        self.options = list(options)
        self.policies = policies  # the learner's policies (made at initialisation, before the first item)
        self.z_scale: tuple[np.ndarray, np.ndarray] | None = None

    def z(self, option: int, S: np.ndarray, W: np.ndarray) -> np.ndarray:
        """(q, 1 + d_s + d_omega) joint-model inputs of rows of (S, W) for ``option``."""
        X = np.hstack([S, W])
        if self.z_scale is not None:
            X = (X - self.z_scale[0]) / self.z_scale[1]
        return np.hstack([np.full((X.shape[0], 1), float(option)), X])

    def item_features(self, rollout: Rollout) -> np.ndarray:
        if self.z_scale is None:
            self.z_scale = self._initial_scale()
        return self.z(rollout.option, rollout.local.s[None], rollout.omega[None])[0]

    def predict_reward(self, option, S, W):
        self.fresh()
        return self.preference_model.predict(self.z(option, S, W))

    def _initial_scale(self) -> tuple[np.ndarray, np.ndarray]:
        """(centre, scale) of the (s, omega) columns."""
        stds, means = [], []
        for k in self.options:
            mean, cov = self.task.initial_policy(k)
            means.append(np.asarray(mean, float))
            stds.append(np.sqrt(np.diag(np.asarray(cov, float))))
        ctx_scale = self.policies[self.options[0]].context_scale
        ctx_scale = np.ones(self.task.context_dim) if ctx_scale is None else np.asarray(ctx_scale, float)
        centre = np.concatenate([np.zeros(self.task.context_dim), np.mean(means, axis=0)])
        scale = np.concatenate([ctx_scale, np.maximum(np.mean(stds, axis=0), 1e-12)])
        return centre, scale


class TrueRewardEstimation(RewardEstimation):
    """The reference strategy: the task's true reward of each rollout in place of the outcome model.

    An item's stored feature is its rollout's true reward (1,) (filled by the learner for every valid rollout); the
    policies are updated on these rewards and the per-option context-parameter GPs (Eq. 3.1–3.2) regress them on
    (s, omega) for the upper-level policy. There is no preference model: nothing is asked (``asks_questions``).
    """

    asks_questions = False

    def __init__(
        self,
        parameter_models: Mapping[int, RegressionRewardModel],
        data: PreferenceData,
        fit_rng: np.random.Generator,
    ):
        super().__init__(data, fit_rng)
        self.parameter_models = dict(parameter_models)

    def item_features(self, rollout: Rollout) -> np.ndarray:
        if rollout.true_reward is None or not np.isfinite(rollout.true_reward):
            raise InvalidData(
                f"rollout {rollout.index} has no finite true reward; reward_source = 'true-reward' needs a task "
                "whose true_reward is defined on every valid rollout"
            )
        return np.array([float(rollout.true_reward)])

    def outcome_reward(self, items: Sequence[int]) -> np.ndarray:
        return self.data.item_matrix()[list(items), 0]

    def predict_reward(self, option, S, W):
        return self.parameter_models[option].predict(np.hstack([S, W]))

    def reward_prior_variance(self, option, S, W):
        return self.parameter_models[option].prior_variance(np.hstack([S, W]))

    def information_gain(self, a: int, b: int, criterion: str | None = None) -> float:
        return 0.0  # the true reward is known: an answer would add nothing

    def refit_preferences(self, optimize: bool) -> None:
        """Nothing to refit: there are no preferences."""

    def update_models(self, optimize: bool = True) -> dict[str, Any]:
        _fit_parameter_models(self.parameter_models, self.data, self.outcome_reward, self.fit_rng, optimize)
        return {"pairs": 0, "items": len(self.data.items), "fit": {"reward_source": "true-reward"}}

    def to_dict(self) -> dict[str, Any]:
        return {
            "outcome_model": None,
            "parameter_models": {str(k): m.to_dict() for k, m in self.parameter_models.items()},
        }


def make_estimation(
    use_outcome_model: bool,
    make: Callable[..., Any],
    task,
    options: Sequence[int],
    policies: Mapping[int, LowerPolicy],
    data: PreferenceData,
    fit_rng: np.random.Generator,
    reward_source: str = "preferences",
    incremental: bool = False,
    evidence_subset: int | None = None,
    reward_view: bool = False,
) -> RewardEstimation:
    """The configured strategy. ``make(key, input_dim, **options)`` builds the reward model configured under ``key``
    (``outcome_model`` or ``parameter_model``) for inputs of ``input_dim`` columns; ``incremental`` and
    ``evidence_subset`` are set on every model built (:attr:`~prefgrasp_core.interfaces.RewardModel.incremental`,
    :attr:`~prefgrasp_core.interfaces.RewardModel.evidence_subset`); ``incremental`` also defers the refits after
    answers (:attr:`PreferenceEstimation.defer_refits`). ``reward_view``: each option's context-parameter model
    regresses on the task's view of s (:class:`.viewed_regression.ViewedRegression`)."""
    ds, dw = task.context_dim, task.param_dim

    def build(key: str, input_dim: int, **kw) -> Any:
        model = make(key, input_dim, **kw)
        model.incremental = incremental
        model.evidence_subset = evidence_subset
        return model

    def parameter_model(k: int) -> RegressionRewardModel:
        view = task.policy_view(k) if reward_view else None
        if view is None:
            return build("parameter_model", ds + dw)
        dv = int(np.asarray(view(np.zeros((1, ds)))).shape[1])  # a view is a map of rows: its width at any row
        return ViewedRegression(build("parameter_model", dv + dw), view, ds, dv)

    if reward_view and (reward_source != "true-reward" and not use_outcome_model):
        raise ConfigError(
            "learner.reward_view needs a context-parameter model per option; use_outcome_model = false fits one joint "
            "model over (k, s, omega): set reward_view = false"
        )
    if reward_view and all(task.policy_view(k) is None for k in options):
        raise ConfigError(
            f"learner.reward_view needs a task with a view of its local contexts (Task.policy_view); task "
            f"{task.name!r} has none for any option: set reward_view = false, or the task's view (for grasping: "
            'task.policy_view = "grasp")'
        )
    if reward_source == "true-reward":
        return TrueRewardEstimation({k: parameter_model(k) for k in options}, data, fit_rng)
    estimation: PreferenceEstimation
    if use_outcome_model:
        outcome_model = build("outcome_model", task.outcome_dim)
        parameter_models = {k: parameter_model(k) for k in options}
        estimation = DualEstimation(outcome_model, parameter_models, data, fit_rng)
    else:
        model = build("outcome_model", 1 + ds + dw, option_dim=True)
        estimation = JointPreferenceEstimation(model, task, options, policies, data, fit_rng)
    estimation.defer_refits = incremental
    return estimation
