"""The query gate: whether to ask the person a question about stored items now (Eq. 3.7 and the optional limits).

The learner asks :meth:`QueryGate.decide` for every candidate question and tells the gate what happened: every
rollout (:meth:`QueryGate.rollout_done`), every question asked (:meth:`QueryGate.asked`) and every answer that
changed the model (:meth:`QueryGate.model_changed`). The decision depends only on these calls and on the reward
model, which a resumed run replays exactly, so a resumed run takes the same decisions.

Learning phase, in this order (:class:`prefgrasp_core.config.ActiveConfig`):

1. ``budget`` questions asked already: never ask (``"budget"``);
2. ``max_rollouts_between`` rollouts without a question, this one included: ask whatever the information
   (``"max_gap"``);
3. the outcome model's ranking is stable (``stop_when_stable``): do not ask (``"stable"``);
4. fewer than ``min_rollouts_between`` rollouts since the last question: do not ask (``"min_gap"``);
5. the criterion: ``always`` asks (``"always"``), else ask when the expected information exceeds the threshold
   (``"threshold"``; ``"below_threshold"`` when it does not).

Initial rollouts are asked about always (``during_init = "always"`` or criterion ``always``) or by the threshold
alone: the limits are about the questions while learning. The information is computed only where it decides or is
reported with a question (steps 2 and 5), in the criterion's units (nats, or bits for ``mutual-information``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import kendalltau

from ..config import ActiveConfig
from ..interfaces.types import Phase

__all__ = ["GateDecision", "QueryGate", "ranking_agreement"]


@dataclass(frozen=True)
class GateDecision:
    """Whether to ask, why (one of the reasons in the module docstring), and the information if it was computed."""

    ask: bool
    reason: str
    info_gain: float | None = None


def ranking_agreement(before: np.ndarray, after: np.ndarray) -> float:
    """Kendall's tau-b between two score vectors (w,) of the same items; NaN when either is constant (no ranking)."""
    if np.ptp(before) == 0 or np.ptp(after) == 0:
        return math.nan
    return float(kendalltau(before, after).statistic)


class QueryGate:
    """Decides whether a question is asked (see the module docstring).

    Args:
        config: the ``active`` section.
        information_gain: ``information_gain(a, b, criterion=...)``, the expected information of comparing items a
            and b in nats (``criterion`` ``"laplace-kl"`` or ``"bald"``).
        predicted_reward: the outcome model's predicted mean reward (len(items),) of stored items.
        n_items: the number of stored items now.
    """

    def __init__(
        self,
        config: ActiveConfig,
        information_gain: Callable[..., float],
        predicted_reward: Callable[[Sequence[int]], np.ndarray],
        n_items: Callable[[], int],
    ):
        self.config = config
        self._information_gain = information_gain
        self._predicted_reward = predicted_reward
        self._n_items = n_items
        self.since_question = 0  # learning rollouts since the last learning-phase question (or the phase's start)
        self.learning_questions = 0  # asked in the learning phase, skips included
        self.stable_checks = 0  # consecutive checks with tau >= config.stop_when_stable.tau
        self.last_tau: float | None = None
        self._window: tuple[list[int], np.ndarray] | None = None  # (items, their predicted rewards) at the last check

    @property
    def limited(self) -> bool:
        """Whether any optional limit is set (then every gate event records its reason)."""
        return self.config.limited

    @property
    def stable(self) -> bool:
        rule = self.config.stop_when_stable
        return rule is not None and self.stable_checks >= rule.checks

    def to_dict(self) -> dict[str, int | float | bool | None]:
        """The gate's counters for checkpoints (a resumed run rebuilds them by replay)."""
        return {
            "learning_questions": self.learning_questions,
            "rollouts_since_question": self.since_question,
            "stable_checks": self.stable_checks,
            "stable": self.stable,
            "last_tau": None if self.last_tau is None or math.isnan(self.last_tau) else self.last_tau,  # JSON: no NaN
        }

    # ------------------------------------------------------------------------------------------------ decide --
    def decide(self, items: Sequence[int], phase: Phase) -> GateDecision:
        """Whether to ask the question about ``items`` (k >= 2 stored items; k = 2: is ``items[0]`` better than
        ``items[1]``?) now."""
        cfg = self.config
        if phase == "init":
            if cfg.criterion == "always" or cfg.during_init == "always":
                return GateDecision(True, "always")
            return self._by_threshold(items)
        if cfg.budget is not None and self.learning_questions >= cfg.budget:
            return GateDecision(False, "budget")
        if cfg.max_rollouts_between is not None and self.since_question >= cfg.max_rollouts_between:
            gain = None if cfg.criterion == "always" else self.information(items)
            return GateDecision(True, "max_gap", gain)
        if self.stable:
            return GateDecision(False, "stable")
        if cfg.min_rollouts_between is not None and self.since_question < cfg.min_rollouts_between:
            return GateDecision(False, "min_gap")
        if cfg.criterion == "always":
            return GateDecision(True, "always")
        return self._by_threshold(items)

    def _by_threshold(self, items: Sequence[int]) -> GateDecision:
        gain = self.information(items)
        if gain > self.config.threshold:
            return GateDecision(True, "threshold", gain)
        return GateDecision(False, "below_threshold", gain)

    def information(self, items: Sequence[int]) -> float:
        """What the gate compares with lambda (Eq. 3.7), in the criterion's units: nats for ``laplace-kl`` and
        ``bald``, bits for ``mutual-information`` (the BALD mutual information / ln 2, at most 1 per comparison).

        A question of k > 2 items counts the comparisons of ``items[0]`` (the newest, for ``best-of-k``) with each
        other item: the sum of their k - 1 pairwise values (at most k - 1 bits), so that lambda keeps its meaning of
        information per comparison and a question asked to gain several comparisons is worth their sum."""
        total = self._pair_information(items[0], items[1])
        for other in items[2:]:
            total += self._pair_information(items[0], other)
        return total

    def _pair_information(self, a: int, b: int) -> float:
        criterion = self.config.criterion
        if criterion == "mutual-information":
            return self._information_gain(a, b, criterion="bald") / math.log(2)
        return self._information_gain(a, b, criterion=criterion)

    # ----------------------------------------------------------------------------------------------- events --
    def rollout_done(self, phase: Phase) -> None:
        """A rollout was executed (or found infeasible), before its question is decided."""
        if phase == "learn":
            self.since_question += 1

    def asked(self, phase: Phase) -> None:
        """A question was asked (answered or not)."""
        if phase == "learn":
            self.learning_questions += 1
            self.since_question = 0

    def model_changed(self, phase: Phase) -> None:
        """An answer changed the outcome model: the stability check (see :class:`~prefgrasp_core.config.StableStop`).

        The items that were the newest ``window`` at the previous check are ranked again by the model now; tau
        between their predicted rewards then and now extends or resets the run of stable checks. The newest
        ``window`` items now, with their predictions, are kept for the next check.
        """
        rule = self.config.stop_when_stable
        if rule is None or phase != "learn":
            return
        if self._window is not None:
            items, before = self._window
            self.last_tau = ranking_agreement(before, self._predicted_reward(items))
            self.stable_checks = self.stable_checks + 1 if self.last_tau >= rule.tau else 0
        n = self._n_items()
        if n >= rule.window:
            items = list(range(n - rule.window, n))
            self._window = (items, np.asarray(self._predicted_reward(items), float).copy())
