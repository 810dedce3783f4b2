"""Replay of an event log on resume: logged rollouts and answers are taken instead of executed and asked.

The resumed learner re-runs from the start with the same seed (see :mod:`prefgrasp_core.runs.events`); wherever the
log already holds the outcome of rollout ``index`` or the answer to query ``q``, that is used. A logged rollout must
be the one the resumed run plans (same option, omega and phase), else the run cannot be continued and
:class:`~prefgrasp_core.errors.RunDirectoryError` is raised.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidPreference, RunDirectoryError
from ..interfaces import Answer, GlobalContext, LocalContext, Rollout, checked_answer
from ..interfaces.types import Phase
from .events import EventLog
from .serialize import from_json_floats

__all__ = ["logged_rollout", "logged_answer", "check_logged_query"]


def logged_rollout(
    log: EventLog, index: int, context: GlobalContext, local: LocalContext, option: int, omega: np.ndarray, phase: Phase
) -> Rollout | None:
    """Rollout ``index`` as logged (None if the log does not hold it), checked against what the run plans now."""
    ev = log.rollouts.get(index)
    if ev is None:
        return None
    same = ev["option"] == option and np.array_equal(from_json_floats(ev["omega"]), omega) and ev["phase"] == phase
    if not same:
        raise RunDirectoryError(
            f"rollout {index} in the event log (option {ev['option']}) differs from the resumed run's "
            f"(option {option}); the run cannot be resumed with this code, config or seed"
        )
    return Rollout(
        index=index,
        option=option,
        context=context,
        local=local,
        omega=omega,
        outcome=from_json_floats(ev["outcome"]),
        valid=bool(ev["valid"]),
        phase=phase,
        true_reward=ev.get("true_reward"),
        success=ev.get("success"),
        info=dict(ev.get("info") or {}),
    )


def logged_answer(log: EventLog, query: int, k: int = 2) -> Answer | None:
    """The logged answer to query ``query`` about ``k`` items, or None if it was not answered before.

    An answer that is no valid answer to a question of ``k`` items (the run is resumed with another query scheme or
    ``k``) raises :class:`~prefgrasp_core.errors.RunDirectoryError`."""
    ev = log.answers.get(query)
    if ev is None:
        return None
    try:
        return checked_answer(ev["answer"], k, f"query {query} in the event log")
    except InvalidPreference as exc:
        raise RunDirectoryError(f"{exc}; the run cannot be resumed with this config (query scheme changed?)") from exc


def check_logged_query(event: dict, rollouts: list[int]) -> None:
    """A ``query`` event (as logged, or as replayed from the log) must show the rollouts the run asks about now,
    in the same order; else :class:`~prefgrasp_core.errors.RunDirectoryError`."""
    logged = event.get("items") or [event.get("first"), event.get("second")]
    if [int(i) for i in logged] != list(rollouts):
        raise RunDirectoryError(
            f"query {event.get('query')} in the event log shows rollouts {list(logged)} but the resumed run asks "
            f"about {list(rollouts)}; the run cannot be resumed with this code, config or seed"
        )
