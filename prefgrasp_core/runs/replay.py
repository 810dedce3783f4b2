"""Replay of an event log on resume: logged rollouts and answers are taken instead of executed and asked.

The resumed learner re-runs from the start with the same seed (see :mod:`prefgrasp_core.runs.events`); wherever the
log already holds the outcome of rollout ``index`` or the answer to query ``q``, that is used. A logged rollout must
be the one the resumed run plans (same option, omega and phase), else the run cannot be continued and
:class:`~prefgrasp_core.errors.RunDirectoryError` is raised.
"""

from __future__ import annotations

import numpy as np

from ..errors import RunDirectoryError
from ..interfaces import Answer, GlobalContext, LocalContext, Rollout
from ..interfaces.types import Phase
from .events import EventLog
from .serialize import from_json_floats

__all__ = ["logged_rollout", "logged_answer"]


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


def logged_answer(log: EventLog, query: int) -> Answer | None:
    """The logged answer to query ``query``, or None if it was not answered before."""
    ev = log.answers.get(query)
    return None if ev is None else ev["answer"]
