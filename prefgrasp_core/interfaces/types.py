"""Plain data types exchanged between the core and its components.

Arrays are float64 numpy arrays; shapes are given per field. Everything here can be written to JSON with
:func:`prefgrasp_core.runs.serialize.to_jsonable` and read back bit-exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..errors import InvalidData

__all__ = [
    "GlobalContext",
    "LocalContext",
    "Rollout",
    "Query",
    "Answer",
    "ANSWERS",
    "Phase",
    "EvaluationResult",
    "finite_vector",
]

ANSWERS = ("first", "second", "equal", "skip")
Answer = Literal["first", "second", "equal", "skip"]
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


@dataclass(frozen=True)
class Query:
    """A preference question: is rollout ``first`` better than rollout ``second``?"""

    id: int
    first: Rollout
    second: Rollout
    info_gain: float | None = None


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
