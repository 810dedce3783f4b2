"""Plain data types exchanged between the core and its components.

Arrays are float64 numpy arrays; shapes are given per field. Everything here can be written to JSON with
:func:`prefgrasp_core.runs.serialize.to_jsonable` and read back bit-exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..errors import InvalidData, InvalidPreference

__all__ = [
    "GlobalContext",
    "LocalContext",
    "Rollout",
    "Query",
    "Answer",
    "ANSWERS",
    "checked_answer",
    "winner_index",
    "Phase",
    "EvaluationResult",
    "finite_vector",
]

ANSWERS = ("first", "second", "equal", "skip")  # the answers to a pairwise question (k = 2)
#: a pairwise question is answered with a word; a best-of-k question (k > 2) with the index (0 .. k-1) of the best
#: item in ``Query.items``, or "equal" / "skip"
Answer = Literal["first", "second", "equal", "skip"] | int
Phase = Literal["init", "learn", "eval"]  # of a rollout: initial, learning, or evaluation


def finite_vector(x: Any, name: str, dim: int | None = None) -> np.ndarray:
    """Return ``x`` as a 1-D float64 array, refusing non-finite values and a wrong length."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidData(f"{name} must be a vector of numbers, got {x!r}") from exc
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise InvalidData(f"{name} must be 1-D, got shape {arr.shape}")
    if dim is not None and arr.shape[0] != dim:
        raise InvalidData(f"{name} must have length {dim}, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InvalidData(f"{name} contains NaN or inf: {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class GlobalContext:
    """What the scene presents before a rollout (thesis: s~ ~ mu(s~)).

    ``features`` (d_g,) is a task-defined vector (the goal's x for ball throwing; for grasping, the object's pose);
    ``key`` names it (an object name, or a formatted number) and ``info`` carries anything else the task needs.
    """

    key: str
    features: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LocalContext:
    """A candidate local context s^k_i of one option (grasp location; for ball throwing the goal itself).

    ``s`` (d_s,); ``matching_error`` is d of Eq. 3.17 (0 where a task has none; lower is better).
    """

    s: np.ndarray
    matching_error: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class Rollout:
    """One executed rollout tau and its outcome o = phi(tau).

    ``omega`` (d_omega,) motion parameters; ``outcome`` (d_o,) outcome features, NaN-free when ``valid``; an invalid
    rollout (non-finite outcome, diverged simulation) is logged with ``valid=False`` and kept out of every model.
    ``true_reward`` is filled only for synthetic evaluation and logging; no model ever reads it.
    """

    index: int
    option: int
    context: GlobalContext
    local: LocalContext
    omega: np.ndarray
    outcome: np.ndarray
    valid: bool = True
    phase: Phase = "learn"
    true_reward: float | None = None
    success: bool | None = None
    info: dict[str, Any] = field(default_factory=dict)
    frames: Any = None

    @classmethod
    def without_outcome(
        cls,
        index: int,
        option: int,
        context: GlobalContext,
        local: LocalContext,
        omega: np.ndarray,
        outcome_dim: int,
        phase: Phase,
        error: str,
        success: bool | None = None,
        **info: Any,
    ) -> Rollout:
        """A rollout that produced no outcome (refused before execution, or failed during it): NaN outcome (d_o,),
        ``valid=False``, ``info = {"error": error, **info}``."""
        return cls(
            index=index,
            option=option,
            context=context,
            local=local,
            omega=omega,
            outcome=np.full(outcome_dim, np.nan),
            valid=False,
            phase=phase,
            success=success,
            info={"error": error, **info},
        )


@dataclass(frozen=True)
class Query:
    """A preference question about k >= 2 rollouts ``items``: which is best?

    ``first`` and ``second`` are ``items[0]`` and ``items[1]``; a pairwise question (k = 2, the thesis's) is "is
    ``first`` better than ``second``?" and ``items`` may be left out. ``info_gain`` is the value the query gate
    compared with its threshold (None when every question is asked). ``learned``: for an oracle that shows what the
    learner believes (``PreferenceOracle.wants_learner_view``), its stored rollouts ranked by its own reward estimate,
    best first, as (rollout, estimated reward) pairs — never the task's true reward; empty otherwise.
    ``reask_of``: the id of the question whose answer was withdrawn and that is asked again here, or None.
    """

    id: int
    first: Rollout
    second: Rollout
    info_gain: float | None = None
    items: tuple[Rollout, ...] = ()
    learned: tuple[tuple[Rollout, float], ...] = ()
    reask_of: int | None = None

    def __post_init__(self) -> None:
        if not self.items:
            object.__setattr__(self, "items", (self.first, self.second))
            return
        items = tuple(self.items)
        if len(items) < 2:
            raise InvalidPreference(f"query {self.id}: a question needs at least 2 items, got {len(items)}")
        if items[0] is not self.first or items[1] is not self.second:
            raise InvalidPreference(f"query {self.id}: items[0] and items[1] must be first and second")
        object.__setattr__(self, "items", items)

    @classmethod
    def of(
        cls,
        id: int,
        items: Sequence[Rollout],
        info_gain: float | None = None,
        learned: Sequence[tuple[Rollout, float]] = (),
        reask_of: int | None = None,
    ) -> Query:
        """The question about ``items`` (k >= 2 rollouts, shown in this order)."""
        items = tuple(items)
        if len(items) < 2:
            raise InvalidPreference(f"query {id}: a question needs at least 2 items (k >= 2), got {len(items)}")
        return cls(
            id=id,
            first=items[0],
            second=items[1],
            info_gain=info_gain,
            items=items,
            learned=tuple(learned),
            reask_of=reask_of,
        )

    @property
    def k(self) -> int:
        """The number of rollouts shown."""
        return len(self.items)


def checked_answer(answer: Any, k: int, source: str) -> Answer:
    """``answer`` if it is a valid answer to a question of ``k`` items, else :class:`InvalidPreference`.

    k = 2: one of :data:`ANSWERS`. k > 2: the index 0 .. k-1 of the best item (a numpy integer becomes an int),
    ``"equal"`` (all equally good) or ``"skip"``; ``"first"`` / ``"second"`` are refused there, so that an oracle
    that only knows pairwise questions cannot silently answer one of k > 2 items. ``source`` names who answered.
    """
    if k == 2:
        if isinstance(answer, str) and answer in ANSWERS:
            return answer  # type: ignore[return-value]  # narrowed by the membership test
        raise InvalidPreference(f"{source} answered {answer!r}; valid answers to a pairwise question: {ANSWERS}")
    if isinstance(answer, str) and answer in ("equal", "skip"):
        return answer  # type: ignore[return-value]
    if isinstance(answer, (int, np.integer)) and not isinstance(answer, (bool, np.bool_)) and 0 <= answer < k:
        return int(answer)
    raise InvalidPreference(
        f"{source} answered {answer!r}; a question of {k} items is answered with the index of the best item "
        f"(0 .. {k - 1}), 'equal' or 'skip'"
    )


def winner_index(answer: Answer) -> int | None:
    """The index in ``Query.items`` of the item an answer prefers (``first`` = 0, ``second`` = 1), None for
    ``equal`` and ``skip``."""
    if answer == "first":
        return 0
    if answer == "second":
        return 1
    return answer if isinstance(answer, int) else None


@dataclass(frozen=True)
class EvaluationResult:
    """Learning-free evaluation on the fixed test contexts after ``rollouts`` learning rollouts.

    ``queries``: answered questions so far, ``learning_queries`` of them asked about learning rollouts (the rest are
    the initial questions about the initial rollouts or demonstrations, which the query gate does not decide).
    ``reward_model_concordance``: how well the reward model ranks the rollouts it has seen by their true reward (the
    fraction of pairs with different true rewards that it orders alike, 0.5 for a coin, 1 for a perfect ranking;
    :func:`prefgrasp_core.evaluation.ranking_concordance`); ``recent_reward_model_concordance`` the same over the
    newest :data:`prefgrasp_core.evaluation.RECENT_ITEMS` of them. None where it is undefined (fewer than two
    distinct true rewards).
    ``per_context``: for tasks with a finite set of global contexts (the objects of a grasping task), the metrics per
    context key, ``{key: {"tests", "success_rate", "correct_option_rate", "mean_reward", "regret"}}``; None otherwise.
    """

    rollouts: int
    queries: int
    learning_queries: int
    mean_reward: float
    regret: float | None
    correct_option_rate: float | None
    success_rate: float | None
    chosen_options: tuple[int, ...]
    rewards: tuple[float, ...]
    reward_model_concordance: float | None = None
    recent_reward_model_concordance: float | None = None
    per_context: dict[str, dict[str, Any]] | None = None
