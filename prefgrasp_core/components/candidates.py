"""Built-in candidate generator ``task``: the task's own local contexts (ball throwing: the goal itself)."""

from __future__ import annotations

from ..interfaces import CandidateGenerator

__all__ = ["TaskCandidates"]


class TaskCandidates(CandidateGenerator):
    def __init__(self, config=None):
        self.config = config

    def _generate(self, task, context, option, n, rng):
        return task.candidates(context, option, n, rng)
