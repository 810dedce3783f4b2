"""Executor ``local``: the trials of an experiment in a process pool on this machine."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from ..interfaces.executor import Executor

__all__ = ["LocalExecutor"]


class LocalExecutor(Executor):
    """Runs trials in a local process pool (``spawn`` start method: safe with BLAS threads).

    One worker, or a single job, runs in this process without a pool.
    """

    def __init__(self, config=None):
        self.config = config

    def map(
        self,
        fn: Callable[..., Any],
        jobs: Sequence[tuple[Any, ...]],
        workers: int,
        on_done: Callable[[Any], None] | None = None,
    ) -> list[Any]:
        if workers <= 1 or len(jobs) <= 1:
            return _collect((fn(*job) for job in jobs), on_done)
        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
            futures = [pool.submit(fn, *job) for job in jobs]
            return _collect((fut.result() for fut in futures), on_done)


def _collect(results: Iterable[Any], on_done: Callable[[Any], None] | None) -> list[Any]:
    """The results in job order, calling ``on_done`` after each as it arrives."""
    out = []
    for result in results:
        out.append(result)
        if on_done:
            on_done(result)
    return out
