"""Built-in query schemes: which stored outcome the newest one is compared with.

* ``consecutive`` — the thesis: the previous (valid) rollout.
* ``best`` — the stored outcome with the highest predicted reward (the thesis's §4.3 suggestion).
* ``most-informative`` — the stored outcome whose comparison with the new one has the largest expected information
  gain (§4.3: "pair the new outcome with the most informative stored one"; comparing with a stored rollout means
  replaying it to the person).
* ``bald-pair`` — both items of the question chosen among the newest ``pool`` stored items (the newest included):
  the pair whose answer has the largest mutual information with the latent rewards (BALD, Houlsby et al. 2011).
* ``eubo-pair`` — the same search, scored by the expected utility of the better of the two (EUBO, Lin et al. 2022):
  it prefers pairs that are good as well as uncertain.
* ``best-of-k`` — the person sees k rollouts, the newest and the k - 1 stored ones whose comparisons with it have
  the largest expected information gain, and picks the best; the answer becomes k - 1 preferences (best > each
  other one), each with the probit likelihood of Eq. 2.7. A multinomial probit (P(i best) = P(f_i + eps_i >
  f_j + eps_j for all j), the synthetic oracle's exact model) has no closed form for k > 2; the pairwise form keeps
  the model unchanged, at the price that the k - 1 pairs, which share the winner's noise, are treated as
  independent answers (over-confident about the winner) and say nothing about the order of the others.

The pair searches include the newest item in their pool (it is the rollout the person has just seen, and a pair of
two older items is still possible); ties go to the pair found first, newest items first.

Each reads only the learner's :class:`~prefgrasp_core.interfaces.QueryView`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydantic import Field

from ..active import bald_information_gain, expected_utility_of_best
from ..config import StrictModel
from ..errors import ConfigError
from ..interfaces import QueryScheme, QueryView

__all__ = [
    "ConsecutiveScheme",
    "BestScheme",
    "MostInformativeConfig",
    "MostInformativeScheme",
    "PairSearchConfig",
    "BaldPairScheme",
    "EuboPairScheme",
    "BestOfKConfig",
    "BestOfKScheme",
]


class ConsecutiveScheme(QueryScheme):
    def __init__(self, config=None):
        self.config = config

    def partner(self, new, candidates, view, rng):
        return candidates[-1] if len(candidates) else None


class BestScheme(QueryScheme):
    def __init__(self, config=None):
        self.config = config

    def partner(self, new, candidates, view, rng):
        if not len(candidates):
            return None
        mean = view.outcome_reward(list(candidates))
        return candidates[int(np.argmax(mean))]


class MostInformativeConfig(StrictModel):
    pool: int = Field(30, ge=1, description="stored outcomes considered: the most recent `pool` ones")


class MostInformativeScheme(QueryScheme):
    def __init__(self, config: MostInformativeConfig | None = None):
        self.config = config or MostInformativeConfig()

    def partner(self, new, candidates, view, rng):
        ranked = _by_information(new, candidates, view, self.config.pool)
        return ranked[0] if ranked else None


def _by_information(new: int, candidates: Sequence[int], view: QueryView, pool: int) -> list[int]:
    """The newest ``pool`` of ``candidates``, by the expected information gain of comparing each with ``new``,
    largest first (ties: the older first)."""
    recent = list(candidates)[-pool:] if len(candidates) else []
    gains = np.array([view.information_gain(new, j) for j in recent])
    return [recent[i] for i in np.argsort(-gains, kind="stable")]


class PairSearchConfig(StrictModel):
    pool: int = Field(
        20, ge=2, description="items searched: the newest `pool` stored ones, the newest rollout included"
    )


class _PairSearch(QueryScheme):
    """Scores every pair among the newest ``pool`` items on the view's joint predictive and asks the best pair."""

    name = ""

    def __init__(self, config: PairSearchConfig | None = None):
        self.config = config or PairSearchConfig()

    def _score(self, mean2: np.ndarray, cov2: np.ndarray, view: QueryView) -> float:
        raise NotImplementedError

    def _predictive(self, view: QueryView, items: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        if view.predictive is None:
            raise ConfigError(
                f"query scheme {self.name!r} needs the reward model's joint predictive, which this learner's view "
                "does not give; choose another query.type, e.g. most-informative"
            )
        mean, cov = view.predictive(list(items))
        return np.asarray(mean, float), np.asarray(cov, float)

    def _scores(self, pool: list[int], pairs: list[tuple[int, int]], view: QueryView) -> np.ndarray:
        """Score of each pair (positions into ``pool``), from one joint predictive of the whole pool."""
        mean, cov = self._predictive(view, pool)
        return np.array([self._score(mean[[i, j]], cov[np.ix_([i, j], [i, j])], view) for i, j in pairs])

    def question(self, new, candidates, view, rng):
        """(newer, older) item of the best-scoring pair among the newest ``pool`` items (the newest included);
        ties go to the pair found first, newest first."""
        pool = [new] + list(candidates)[::-1][: self.config.pool - 1]
        if len(pool) < 2:
            return None
        pairs = [(i, j) for i in range(len(pool)) for j in range(i + 1, len(pool))]
        i, j = pairs[int(np.argmax(self._scores(pool, pairs, view)))]
        return (pool[i], pool[j])  # pool is newest first: pool[i] is the newer item

    def partner(self, new, candidates, view, rng):
        """The stored item that forms the best-scoring pair with ``new`` (the newest ``pool - 1`` considered)."""
        recent = list(candidates)[::-1][: self.config.pool - 1]
        if not recent:
            return None
        scores = self._scores([new] + recent, [(0, j) for j in range(1, len(recent) + 1)], view)
        return recent[int(np.argmax(scores))]


class BaldPairScheme(_PairSearch):
    """Pair of maximal BALD mutual information between the answer and the latent rewards (nats,
    :func:`~prefgrasp_core.active.bald_information_gain`)."""

    name = "bald-pair"

    def _score(self, mean2, cov2, view):
        if view.answer_noise is None:
            raise ConfigError(
                "query scheme 'bald-pair' needs the answer noise sigma_n of the reward model, which this learner's "
                "model does not give; choose query.type = 'eubo-pair' or 'most-informative'"
            )
        return bald_information_gain(mean2, cov2, view.answer_noise)


class EuboPairScheme(_PairSearch):
    """Pair of maximal expected utility of the better item (:func:`~prefgrasp_core.active.expected_utility_of_best`)."""

    name = "eubo-pair"

    def _score(self, mean2, cov2, view):
        return expected_utility_of_best(mean2, cov2)


class BestOfKConfig(StrictModel):
    k: int = Field(3, ge=2, description="rollouts shown per question (the newest and k - 1 stored ones); k >= 2")
    pool: int = Field(30, ge=1, description="stored outcomes considered: the most recent `pool` ones")


class BestOfKScheme(QueryScheme):
    """The newest item and the k - 1 stored ones of largest expected information gain of a comparison with it
    (ranked like ``most-informative``; k = 2 is ``most-informative``)."""

    def __init__(self, config: BestOfKConfig | None = None):
        self.config = config or BestOfKConfig()

    def partner(self, new, candidates, view, rng):
        ranked = _by_information(new, candidates, view, self.config.pool)
        return ranked[0] if ranked else None

    def question(self, new, candidates, view, rng):
        """(new, the k - 1 most informative stored items, most informative first); fewer while fewer are stored."""
        ranked = _by_information(new, candidates, view, self.config.pool)
        return (new, *ranked[: self.config.k - 1]) if ranked else None
