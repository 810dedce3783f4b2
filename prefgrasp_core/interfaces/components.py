"""Abstract interfaces of the learner's components.

Public methods validate shapes and finiteness and then call the protected method a plugin implements.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from ..errors import ConfigError, InvalidData, NoCandidates
from ..validation import as_matrix, as_pairs, as_ties  # re-exported: one rule for items and pairs
from .types import Answer, GlobalContext, LocalContext, Query, Rollout, checked_answer

if TYPE_CHECKING:
    from .task import Task

__all__ = [
    "CandidateGenerator",
    "RewardModel",
    "PreferenceRewardModel",
    "RegressionRewardModel",
    "LowerPolicy",
    "UpperPolicy",
    "Selection",
    "PreferenceOracle",
    "QueryScheme",
    "QueryView",
    "as_matrix",
    "as_pairs",
]


class CandidateGenerator(ABC):
    """Proposes local contexts s^k_i (with matching errors d) for an option given the global context.

    A generator that finds nothing for an option at a context returns an empty list or raises
    :class:`~prefgrasp_core.errors.NoCandidates` (``generate`` raises it for an empty list): the learner then leaves
    that option out at that context."""

    def generate(
        self, task: Task, context: GlobalContext, option: int, n: int, rng: np.random.Generator
    ) -> list[LocalContext]:
        if n < 1:
            raise InvalidData(f"number of candidates must be >= 1, got {n}")
        cands = self._generate(task, context, option, n, rng)
        if not cands:
            raise NoCandidates(
                f"candidate generator {type(self).__name__} produced no candidates for option {option} at "
                f"{context.key!r}"
            )
        for c in cands:
            if c.s.shape != (task.context_dim,) or not np.all(np.isfinite(c.s)) or not np.isfinite(c.matching_error):
                raise InvalidData(f"candidate generator {type(self).__name__} produced an invalid candidate {c.s!r}")
        return cands

    @abstractmethod
    def _generate(
        self, task: Task, context: GlobalContext, option: int, n: int, rng: np.random.Generator
    ) -> list[LocalContext]: ...

    def observe(self, task: Task, rollout: Rollout) -> None:  # noqa: B027  (an optional hook: empty by default)
        """Called by the learner after every executed, valid rollout (demonstrations and initial rollouts included,
        and again for each rollout replayed on resume, in the same order), so a generator can learn from outcomes
        (e.g. add the contacts of a successful grasp to a template database). Default: nothing."""


class RewardModel(ABC):
    """A probabilistic reward model with a Gaussian predictive distribution."""

    input_dim: int
    #: set by the learner from ``learner.incremental``: a model may then update its fit incrementally between
    #: hyperparameter refits (growing factors, warm starts) instead of refitting from scratch; others ignore it
    incremental: bool = False
    #: set by the learner from ``learner.refit_subset``: a model may optimise its hyperparameters on the evidence
    #: of at most this many data (None: all), then fit all data at the optimum; others ignore it
    evidence_subset: int | None = None

    def predict(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """Predictive mean (q,) and variance (q,) of the latent reward at X (q, d)."""
        return self._predict(as_matrix(X, "X", self.input_dim))

    @abstractmethod
    def _predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def predict_mean(self, X: Any) -> np.ndarray:
        """Predictive mean (q,) alone at X (q, d); a model may skip the variance's cost (default: ``predict``)."""
        return self.predict(X)[0]

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe state for checkpoints."""


_Preference = TypeVar("_Preference", bound="PreferenceRewardModel")


class PreferenceRewardModel(RewardModel):
    """Learns a latent reward from pairwise preferences (thesis Eq. 2.7–2.12, 3.3–3.6).

    "Equal" answers are data for a model whose :attr:`uses_ties` is true: :meth:`fit` passes them to
    ``_fit_with_ties(X, pairs, ties, rng, optimize)`` and :meth:`information_gain` receives them. Other models
    get none (``_fit(X, pairs, rng, optimize)``): ties are dropped.
    """

    @property
    def uses_ties(self) -> bool:
        """Whether "equal" answers are data for this model (default: no, they are dropped)."""
        return False

    def fit(
        self: _Preference,
        X: Any,
        pairs: Any,
        rng: np.random.Generator | None = None,
        optimize: bool = True,
        ties: Any = None,
    ) -> _Preference:
        """Fit to preferences ``pairs`` (m, 2) ``[winner, loser]`` and, if :attr:`uses_ties`, ``ties`` (t, 2)."""
        X = as_matrix(X, "X", self.input_dim, min_rows=1)
        pairs = as_pairs(pairs, X.shape[0])
        ties = as_ties(ties, X.shape[0])
        if self.uses_ties:
            self._fit_with_ties(X, pairs, ties, rng, optimize)
        else:
            self._fit(X, pairs, rng, optimize)
        return self

    @abstractmethod
    def _fit(self, X: np.ndarray, pairs: np.ndarray, rng: np.random.Generator | None, optimize: bool) -> None: ...

    def _fit_with_ties(
        self, X: np.ndarray, pairs: np.ndarray, ties: np.ndarray, rng: np.random.Generator | None, optimize: bool
    ) -> None:
        """Fit to preferences and ties (t, 2); a model whose :attr:`uses_ties` is true implements it."""
        raise NotImplementedError(f"{type(self).__name__} says it uses ties but does not implement _fit_with_ties")

    @abstractmethod
    def prob_prefer(self, Xa: np.ndarray, Xb: np.ndarray) -> np.ndarray:
        """p(a > b | D) for rows of Xa (q, d) and Xb (q, d) (Eq. 3.6)."""

    @abstractmethod
    def information_gain(
        self,
        X: np.ndarray,
        pairs: np.ndarray,
        candidate: tuple[int, int],
        criterion: str | None = None,
        ties: np.ndarray | None = None,
    ) -> float:
        """Expected information gain (nats) of asking ``candidate`` given data (X, pairs) (Eq. 3.7 or variant).

        ``criterion``: ``"laplace-kl"`` (Eq. 3.7: the expected KL between the Laplace posteriors after and before the
        answer) or ``"bald"`` (the mutual information between the answer and the latent rewards, at most ln 2, or
        ln 3 when "equal" is a modelled answer); None: the model's configured one. ``ties``: the "equal" answers,
        given to a model that :attr:`uses_ties`."""

    def predict_joint(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint predictive of the latent rewards at rows of X (q, d): mean (q,) and covariance (q, q).

        Optional: the query schemes that score pairs of stored items (``bald-pair``, ``eubo-pair``) need it; the
        default refuses with :class:`~prefgrasp_core.errors.ConfigError`."""
        raise ConfigError(
            f"reward model {type(self).__name__} gives no joint predictive (predict_joint); choose a query scheme "
            "that does not need one, e.g. most-informative"
        )

    @property
    def answer_noise(self) -> float | None:
        """sigma_n of the answer likelihood (Eq. 2.7), or None if the model has none (default)."""
        return None

    @property
    def fit_info(self) -> dict[str, Any]:
        """Diagnostics of the last fit (e.g. log evidence, optimiser restarts), logged with every model update.
        JSON-safe values; default: none."""
        return {}


_Regression = TypeVar("_Regression", bound="RegressionRewardModel")


class RegressionRewardModel(RewardModel):
    """Learns R(x) from noisy reward targets (thesis Eq. 3.1–3.2)."""

    def fit(
        self: _Regression, X: Any, y: Any, rng: np.random.Generator | None = None, optimize: bool = True
    ) -> _Regression:
        """Fit to targets ``y`` (n,) at ``X`` (n, d); ``optimize=False`` keeps the hyperparameters (and any input
        scaling) of the previous fit, where there is one."""
        X = as_matrix(X, "X", self.input_dim, min_rows=1)
        y = np.asarray(y, dtype=float)
        if y.shape != (X.shape[0],) or not np.all(np.isfinite(y)):
            raise InvalidData(f"targets y must be finite with shape ({X.shape[0]},), got {y.shape}")
        self._fit(X, y, rng, optimize)
        return self

    @abstractmethod
    def _fit(self, X: np.ndarray, y: np.ndarray, rng: np.random.Generator | None, optimize: bool) -> None: ...

    def prior_variance(self, X: Any) -> np.ndarray:
        """Prior variance (q,) of R at X (q, d), in the targets' units: :meth:`predict`'s variance over it is the share
        of the prior's uncertainty that the data leave there.

        Optional: ``learner.matching_prior = "evidence"`` needs it; the default refuses with
        :class:`~prefgrasp_core.errors.ConfigError`."""
        return self._prior_variance(as_matrix(X, "X", self.input_dim))

    def _prior_variance(self, X: np.ndarray) -> np.ndarray:
        raise ConfigError(
            f"reward model {type(self).__name__} gives no prior variance (prior_variance); use "
            'learner.matching_prior = "fixed" or a GP regression parameter model'
        )


class LowerPolicy(ABC):
    """pi^k(omega | s): a Gaussian over motion parameters given the local context (one per option)."""

    context_dim: int
    param_dim: int

    def sample(self, S: Any, rng: np.random.Generator) -> np.ndarray:
        """One omega per context row: S (n, d_s) -> (n, d_omega)."""
        return self._sample(as_matrix(S, "contexts S", self.context_dim, 1), rng)

    def mean_action(self, S: Any) -> np.ndarray:
        return self._mean_action(as_matrix(S, "contexts S", self.context_dim, 1))

    @property
    def context_scale(self) -> np.ndarray | None:
        """(d_s,) per-dimension scale in which the policy measures local contexts (e.g. of its context features),
        or None if it has none. The no-outcome-model baseline scales its joint model's context inputs by it."""
        return None

    def update(self, S: Any, W: Any, R: Any) -> dict[str, Any]:
        S = as_matrix(S, "contexts S", self.context_dim, 2)
        W = as_matrix(W, "motion parameters W", self.param_dim, S.shape[0])
        R = np.asarray(R, dtype=float)
        if W.shape[0] != S.shape[0] or R.shape != (S.shape[0],) or not np.all(np.isfinite(R)):
            raise InvalidData(f"policy update needs matching finite S {S.shape}, W {W.shape}, R {R.shape}")
        return self._update(S, W, R)

    @abstractmethod
    def _sample(self, S: np.ndarray, rng: np.random.Generator) -> np.ndarray: ...

    @abstractmethod
    def _mean_action(self, S: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _update(self, S: np.ndarray, W: np.ndarray, R: np.ndarray) -> dict[str, Any]: ...

    @abstractmethod
    def to_dict(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class Selection:
    """The upper-level choice: option, index of the chosen candidate, and every candidate's score."""

    option: int
    candidate: int
    scores: Mapping[int, np.ndarray]


Predictor = Callable[[int, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
Sampler = Callable[[int, np.ndarray, int, np.random.Generator], np.ndarray]


class UpperPolicy(ABC):
    """pi_u: chooses (s*, k*) from the candidates of every option (thesis §3.2.1)."""

    def select(
        self,
        candidates: Mapping[int, Sequence[LocalContext]],
        predict: Predictor,
        sample: Sampler,
        counts: Mapping[int, int],
        rng: np.random.Generator,
        explore: bool = True,
    ) -> Selection:
        if not candidates or any(len(c) == 0 for c in candidates.values()):
            raise InvalidData("the upper-level policy needs at least one candidate per option")
        return self._select(candidates, predict, sample, counts, rng, explore)

    @abstractmethod
    def _select(
        self,
        candidates: Mapping[int, Sequence[LocalContext]],
        predict: Predictor,
        sample: Sampler,
        counts: Mapping[int, int],
        rng: np.random.Generator,
        explore: bool,
    ) -> Selection: ...


class PreferenceOracle(ABC):
    """Answers preference queries. A person may answer ``equal`` or ``skip``; a synthetic oracle never skips.

    ``durable_answers``: each query and answer is fsynced to the event log before the next question (a person's
    answers are the most expensive data of the system). An oracle whose answers can be recomputed exactly from the
    run's seed may set it to False.
    """

    durable_answers: bool = True
    #: the learner fills ``Query.learned`` (its ranking of the stored rollouts) for an oracle that shows it
    wants_learner_view: bool = False

    def ask(self, query: Query) -> Answer:
        """The answer to ``query``: for a pairwise question (``query.k == 2``) one of ``first``, ``second``,
        ``equal``, ``skip``; for a best-of-k question (k > 2) the index 0 .. k-1 of the best of ``query.items``,
        ``equal`` or ``skip`` (:func:`~prefgrasp_core.interfaces.checked_answer`; anything else is
        :class:`~prefgrasp_core.errors.InvalidPreference`)."""
        return checked_answer(self._ask(query), query.k, f"oracle {type(self).__name__}")

    @abstractmethod
    def _ask(self, query: Query) -> Answer: ...

    def retractions(self) -> list[int]:
        """Ids of earlier questions whose answers the person withdrew (undo) since the last call; the learner logs a
        ``retraction`` for each before its next question, drops that answer, refits and asks the same rollouts
        again. Default: none (a synthetic oracle never withdraws)."""
        return []

    def answer_details(self, query_id: int) -> dict[str, Any]:
        """Extra fields for the ``answer`` event of question ``query_id`` (e.g. the side each rollout was shown on);
        called once right after :meth:`ask` returned. Default: none."""
        return {}

    def close(self) -> None:  # noqa: B027  (an optional hook: empty by default)
        """Release resources (servers, terminals)."""


@dataclass(frozen=True)
class QueryView:
    """What a query scheme may read of the learner: the stored items (valid rollouts, in the order they were stored)
    and the current reward model. Read-only; built by the learner for each new item.

    ``item_options`` (n,): the option of every stored item (item i is ``item_options[i]``'s rollout).
    ``outcome_reward(items)``: predicted mean reward (len(items),) of the given item indices.
    ``information_gain(a, b)``: expected information gain (nats) of asking whether item a is better than item b.
    ``predictive(items)``: the preference model's joint predictive of the items' latent rewards, mean (q,) and
    covariance (q, q) (None where the learner's model gives none).
    ``answer_noise``: sigma_n of the answer likelihood p(a > b | f) = Phi((f_a - f_b) / (sqrt(2) sigma_n))
    (Eq. 2.7; None where the model has none).
    """

    item_options: tuple[int, ...]
    outcome_reward: Callable[[Sequence[int]], np.ndarray]
    information_gain: Callable[[int, int], float]
    predictive: Callable[[Sequence[int]], tuple[np.ndarray, np.ndarray]] | None = None
    answer_noise: float | None = None

    @property
    def n_items(self) -> int:
        return len(self.item_options)


class QueryScheme(ABC):
    """Chooses what the person is asked about the newest rollout (thesis: compare it with the previous one).

    A scheme implements :meth:`partner` (the stored item the newest one is compared with); a scheme that asks about
    other items, or about more than two, also overrides :meth:`question`, which the learner calls.
    """

    @abstractmethod
    def partner(self, new: int, candidates: Sequence[int], view: QueryView, rng: np.random.Generator) -> int | None:
        """Item index to pair with item ``new``, from ``candidates`` (the earlier items); None asks nothing.

        ``view`` (:class:`QueryView`) gives the stored items' options, their predicted rewards and the information
        gain of a comparison; ``rng`` is the learner's planning stream (draw from it only if the scheme is random).
        """

    def question(
        self, new: int, candidates: Sequence[int], view: QueryView, rng: np.random.Generator
    ) -> tuple[int, ...] | None:
        """The items to show, k >= 2 distinct indices among ``candidates`` and ``new``; None asks nothing.

        k = 2 is a pairwise question (``items[0]`` is ``Query.first``); k > 2 asks which of the k is best. The gate
        (Eq. 3.7) compares the information of the comparisons of ``items[0]`` with each other item with lambda.
        Default: ``(new, partner(...))``.
        """
        p = self.partner(new, candidates, view, rng)
        return None if p is None else (new, p)
