"""Learning-free evaluation on the fixed test contexts: greedy option, policy mean action, no learning.

Per test context the planner chooses greedily (no exploration), the chosen option's policy mean is executed, and
the true reward is recorded; where the task knows them, also the regret against the best reachable reward of any
option, whether the chosen option is a correct one, and success (a diverged or refused rollout is a failure).
Evaluation ``i`` draws from its own stream ``SeedSequence([eval_seed, i])``: it never touches the learner's streams.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .interfaces import EvaluationResult, GlobalContext, LowerPolicy

__all__ = [
    "Evaluator",
    "ContextResult",
    "summarise",
    "per_context_results",
    "PER_CONTEXT_FIELDS",
    "ranking_concordance",
    "RECENT_ITEMS",
]

RECENT_ITEMS = 50  # the newest stored rollouts of the "recent" reward-model concordance
_PAIR_CHUNK = 1024  # rows of the pairwise comparison computed at once (memory ~ chunk x n)

#: the per-context metrics (``tests``: test contexts with that key), the columns of ``metrics_per_context.csv``
PER_CONTEXT_FIELDS = ("tests", "success_rate", "correct_option_rate", "mean_reward", "regret")


@dataclass(frozen=True)
class ContextResult:
    """The evaluation rollout at one test context."""

    option: int
    reward: float
    regret: float | None
    correct: bool | None
    success: bool | None
    key: str = ""


class Evaluator:
    """Evaluates the learner's current planner and policies on ``contexts``."""

    def __init__(
        self,
        task,
        planner,
        policies: Mapping[int, LowerPolicy],
        contexts: Sequence[GlobalContext],
        seed: int,
        per_context: bool = False,
    ):
        self.task = task
        self.planner = planner
        self.policies = policies
        self.contexts = list(contexts)
        self.seed = seed
        self.per_context = per_context

    def evaluate(self, number: int, rollouts: int, queries: int, learning_queries: int) -> EvaluationResult:
        """Evaluation ``number`` after ``rollouts`` learning rollouts and ``queries`` answered queries
        (``learning_queries`` of them about learning rollouts)."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, number]))
        results = [self._test(j, ctx, rng) for j, ctx in enumerate(self.contexts)]
        return summarise(results, rollouts, queries, learning_queries, per_context=self.per_context)

    def _test(self, j: int, ctx: GlobalContext, rng: np.random.Generator) -> ContextResult:
        option, local = self.planner.choose(ctx, rng, explore=False)
        omega = self.policies[option].mean_action(local.s[None])[0]
        r = self.task.execute(-1 - j, ctx, local, option, omega, phase="eval", seed=j)
        reward = float(self.task.true_reward(r)) if r.valid else float("nan")
        best = self.task.best_rewards(ctx)
        ok = self.task.correct_options(ctx)
        success = bool(r.success) and r.valid if (r.success is not None or not r.valid) else None
        return ContextResult(
            option=option,
            reward=reward,
            regret=None if best is None else float(np.max(best)) - reward,
            correct=None if ok is None else option in ok,
            success=success,
            key=ctx.key,
        )


def _means(results: Sequence[ContextResult]) -> dict[str, float | None]:
    """Mean reward (finite rewards only; NaN if none), regret, correct-option and success rates of ``results``."""
    rewards = [r.reward for r in results if np.isfinite(r.reward)]
    regrets = [r.regret for r in results if r.regret is not None]
    correct = [r.correct for r in results if r.correct is not None]
    success = [r.success for r in results if r.success is not None]
    return {
        "mean_reward": float(np.mean(rewards)) if rewards else float("nan"),
        "regret": float(np.nanmean(regrets)) if regrets else None,
        "correct_option_rate": float(np.mean(correct)) if correct else None,
        "success_rate": float(np.mean(success)) if success else None,
    }


def per_context_results(results: Sequence[ContextResult]) -> dict[str, dict[str, float | int | None]]:
    """{context key: {"tests", "success_rate", "correct_option_rate", "mean_reward", "regret"}} in first-seen order."""
    groups: dict[str, list[ContextResult]] = {}
    for r in results:
        groups.setdefault(r.key, []).append(r)
    out: dict[str, dict[str, float | int | None]] = {}
    for key, rs in groups.items():
        m = _means(rs)
        out[key] = {"tests": len(rs), **{f: m[f] for f in PER_CONTEXT_FIELDS[1:]}}
    return out


def summarise(
    results: Sequence[ContextResult],
    rollouts: int,
    queries: int,
    learning_queries: int = 0,
    per_context: bool = False,
) -> EvaluationResult:
    """Means over the test contexts; a metric the task does not define at any context is None. ``per_context``: the
    same means per context key as well (:func:`per_context_results`)."""
    m = _means(results)
    return EvaluationResult(
        rollouts=rollouts,
        queries=queries,
        learning_queries=learning_queries,
        mean_reward=float(m["mean_reward"]),  # type: ignore[arg-type]  # never None: NaN without finite rewards
        regret=m["regret"],
        correct_option_rate=m["correct_option_rate"],
        success_rate=m["success_rate"],
        chosen_options=tuple(r.option for r in results),
        rewards=tuple(r.reward for r in results),
        per_context=per_context_results(results) if per_context else None,
    )


def ranking_concordance(predicted: ArrayLike, truth: ArrayLike) -> float | None:
    """Harrell's concordance of ``predicted`` (n,) with ``truth`` (n,): over the pairs whose true values differ, the
    fraction that ``predicted`` orders alike (a predicted tie counts one half). For a binary truth (success or not) it
    is the area under the ROC curve. None when fewer than two distinct true values exist; non-finite entries refused.
    """
    pred = np.asarray(predicted, dtype=float)
    true = np.asarray(truth, dtype=float)
    if pred.shape != true.shape or pred.ndim != 1:
        raise ValueError(f"predicted {pred.shape} and truth {true.shape} must be vectors of one length")
    if not (np.all(np.isfinite(pred)) and np.all(np.isfinite(true))):
        raise ValueError("ranking_concordance: predicted and true values must be finite")
    concordant = 0.0
    comparable = 0
    for start in range(0, len(true), _PAIR_CHUNK):
        dt = true[start : start + _PAIR_CHUNK, None] - true[None, :]
        dp = pred[start : start + _PAIR_CHUNK, None] - pred[None, :]
        above = dt > 0  # each comparable pair once: the row's truth is the larger
        comparable += int(above.sum())
        concordant += float((dp[above] > 0).sum()) + 0.5 * float((dp[above] == 0).sum())
    return concordant / comparable if comparable else None
