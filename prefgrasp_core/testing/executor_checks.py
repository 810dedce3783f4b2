"""Conformance checks of the :class:`~prefgrasp_core.interfaces.Executor` contract."""

from __future__ import annotations

import pytest

from ..interfaces import Executor
from .conformance import ConformanceBase

__all__ = ["ExecutorChecks"]


class JobFailed(RuntimeError):
    """What :func:`fail_on` raises: a check that a job's own exception reaches the caller."""


def scaled_sum(a: int, b: int) -> int:
    """A job: top-level, hence picklable for process pools."""
    return 10 * a + b


def fail_on(a: int, bad: int) -> int:
    if a == bad:
        raise JobFailed(f"job {a} failed on purpose")
    return a


class ExecutorChecks(ConformanceBase):
    """Needs ``make_executor()``. ``parallel_workers`` (default 2) is the worker count of the parallel checks."""

    parallel_workers = 2

    def make_executor(self) -> Executor:
        raise NotImplementedError

    JOBS = [(3, 1), (1, 4), (1, 5), (9, 2), (6, 5)]

    def test_is_an_executor(self):
        assert isinstance(self.make_executor(), Executor)

    def test_results_in_job_order_whatever_the_workers(self):
        expected = [scaled_sum(*job) for job in self.JOBS]
        executor = self.make_executor()
        assert executor.map(scaled_sum, self.JOBS, 1) == expected
        done = []
        assert executor.map(scaled_sum, self.JOBS, self.parallel_workers, on_done=done.append) == expected
        assert sorted(done) == sorted(expected), "on_done must be called once per finished job"

    def test_on_done_once_per_finished_job(self):
        done = []
        results = self.make_executor().map(scaled_sum, self.JOBS, 1, on_done=done.append)
        assert done == results and len(done) == len(self.JOBS)

    def test_no_jobs(self):
        done = []
        assert list(self.make_executor().map(scaled_sum, [], self.parallel_workers, on_done=done.append)) == []
        assert done == []

    @pytest.mark.parametrize("workers", [1, "parallel"])
    def test_a_failing_job_raises(self, workers):
        workers = self.parallel_workers if workers == "parallel" else workers
        jobs = [(i, 2) for i in range(4)]
        with pytest.raises(JobFailed, match="job 2 failed"):
            self.make_executor().map(fail_on, jobs, workers)
