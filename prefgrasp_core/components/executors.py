"""Executor ``local``: the trials of an experiment in a process pool on this machine."""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from ..interfaces.executor import Executor

__all__ = ["LocalExecutor", "end_with_parent"]

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def end_with_parent(parent_pid: int) -> None:
    """Make this (worker) process end when process ``parent_pid`` does.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` — the kernel kills the worker the moment its parent dies, even by
    kill -9, with no thread or polling in the worker. (It fires when the parent *thread* that started the worker
    ends; the pool starts its workers from the thread that submits the jobs, which lives as long as the run.)
    Elsewhere, and if prctl is unavailable: a daemon thread that checks every 0.2 s whether the parent is gone (the
    worker is re-parented) and ends the worker. Either way a parent that died before this call is caught at once.
    """
    armed = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="watch-parent").start()


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(0.2)
    os._exit(1)


class LocalExecutor(Executor):
    """Runs trials in a local process pool (``spawn`` start method: safe with BLAS threads).

    One worker, or a single job, runs in this process without a pool. Workers end with this process, however it
    ends (:func:`end_with_parent`): a worker left running after its parent is killed would go on writing its trial
    while a resume writes it too (each trial also holds its own lock, which refuses that resume).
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
        with ProcessPoolExecutor(
            max_workers=min(workers, len(jobs)), mp_context=ctx, initializer=end_with_parent, initargs=(os.getpid(),)
        ) as pool:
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
