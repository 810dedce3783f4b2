"""Executors: run independent jobs (the trials of an experiment) somewhere and hand back their results."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["Executor"]


class Executor(ABC):
    """Runs ``fn(*job)`` for every job, possibly in parallel, possibly elsewhere.

    Contract (checked by :class:`prefgrasp_core.testing.ExecutorChecks`):

    * the result list is in job order, and does not depend on ``workers`` (each job is a pure function of its
      arguments: an experiment's trials are seeded per trial, never per worker);
    * ``on_done(result)`` is called exactly once per finished job, in the calling process;
    * an exception raised by a job propagates out of :meth:`map` (no partial result list is returned);
    * ``fn`` and the jobs may have to cross a process boundary: they must be picklable top-level objects.

    The factory convention is ``factory(config)`` with the executor's validated parameters (or None).
    """

    @abstractmethod
    def map(
        self,
        fn: Callable[..., Any],
        jobs: Sequence[tuple[Any, ...]],
        workers: int,
        on_done: Callable[[Any], None] | None = None,
    ) -> list[Any]:
        """``[fn(*job) for job in jobs]``, run on up to ``workers`` workers."""
