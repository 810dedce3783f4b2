"""Executor ``ray``: every job (an experiment's trial of a variant) as one Ray task of one CPU.

Results are those of the local executor: a trial is a pure function of its config and seed, runs with one BLAS thread
wherever it runs, and the results come back in job order. At most ``workers`` tasks are in flight (the experiment's
``workers``, or ``--workers``), so ``workers`` bounds how much of a shared cluster a run takes.

Connection: no ``address`` starts a local cluster for this run (token authentication, which ``ray.init`` turns on
for the clusters it starts; no dashboard; a small object store) and stops it afterwards. Ray 2.60 cannot bind a
cluster to the loopback interface: its servers listen on every interface and a 127.0.0.1 node address is replaced
by the machine's (``ray._private.services.resolve_ip_for_localhost``), so the token is what keeps others out.
``"auto"`` and ``"ray://host:port"`` connect to a running cluster and disconnect afterwards. If this process has
already called ``ray.init`` itself, that connection is used as it is (and kept).

Jobs run in the calling process's working directory, so a relative run directory means the same files on every
node: on a cluster of several machines the run directory must be on a file system the nodes share at the same path.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Sequence
from typing import Any

from prefgrasp_core.errors import ExecutorUnavailable
from prefgrasp_core.interfaces import Executor

from .config import RayExecutorConfig
from .plugin import RAY_REQUIREMENT

__all__ = ["RayExecutor", "run_job"]


def run_job(fn: Callable[..., Any], job: tuple[Any, ...], cwd: str) -> Any:
    """``fn(*job)`` in the directory ``cwd`` (the caller's): what one Ray task runs."""
    if not os.path.isdir(cwd):
        raise ExecutorUnavailable(
            f"the experiment's working directory {cwd} does not exist on node {socket.gethostname()}: run the "
            "experiment from a directory that every node of the cluster shares at the same path"
        )
    before = os.getcwd()
    os.chdir(cwd)
    try:
        return fn(*job)
    finally:
        os.chdir(before)


def describe_job(index: int, job: tuple[Any, ...]) -> str:
    """``job 3 (1, 'runs/x/variants/ours/trial_1')``: its index and its short arguments (a trial's number, its
    directory), leaving out configs."""
    short = [
        repr(a) for a in job if isinstance(a, (int, float, str)) and not isinstance(a, bool) and len(repr(a)) < 200
    ]
    return f"job {index} ({', '.join(short)})" if short else f"job {index}"


class RayExecutor(Executor):
    """Runs jobs as Ray tasks (see the module docstring); ``config`` is a :class:`RayExecutorConfig` or its dict."""

    def __init__(self, config: RayExecutorConfig | dict[str, Any] | None = None):
        if isinstance(config, RayExecutorConfig):
            self.config = config
        else:
            self.config = RayExecutorConfig.model_validate(config or {})

    def map(
        self,
        fn: Callable[..., Any],
        jobs: Sequence[tuple[Any, ...]],
        workers: int,
        on_done: Callable[[Any], None] | None = None,
    ) -> list[Any]:
        if not jobs:
            return []
        ray = _import_ray()
        connected_here = self._connect(ray)
        try:
            return self._run(ray, fn, list(jobs), max(workers, 1), on_done)
        finally:
            if connected_here:
                ray.shutdown()

    # ------------------------------------------------------------------------------------------ connection --
    def _connect(self, ray) -> bool:
        """Connect (or start the local cluster); True if this call did, so that :meth:`map` undoes it."""
        cfg = self.config
        if ray.is_initialized():
            if cfg.address is None:
                return False
            raise ExecutorUnavailable(
                f"executor.address = {cfg.address!r}, but this process is already connected to Ray (ray.init was "
                "called before the experiment): leave executor.address unset to use that connection, or call "
                "ray.shutdown() first"
            )
        quiet = {"log_to_driver": False, "logging_level": "warning"}
        if cfg.address is None:
            ray.init(
                address="local",
                num_cpus=cfg.num_cpus,
                object_store_memory=cfg.object_store_mb * 2**20,
                include_dashboard=False,
                **quiet,
            )
            return True
        host_port = cfg.client_host_port()
        if host_port is not None:
            _check_reachable(cfg.address, *host_port, cfg.connect_timeout_s)
        t0 = time.monotonic()
        try:
            ray.init(address=cfg.address, **quiet)
        except (ConnectionError, TimeoutError, RuntimeError) as exc:
            raise ExecutorUnavailable(
                f"cannot connect to the Ray cluster at executor.address = {cfg.address!r} "
                f"({type(exc).__name__}: {exc}; after {time.monotonic() - t0:.1f} s). " + _START_HINT
            ) from exc
        return True

    # ---------------------------------------------------------------------------------------------- tasks --
    def _run(self, ray, fn, jobs: list[tuple[Any, ...]], workers: int, on_done) -> list[Any]:
        task = ray.remote(num_cpus=1, max_retries=self.config.max_retries, retry_exceptions=False)(run_job)
        fn_ref = ray.put(fn)
        cwd = os.getcwd()
        results: list[Any] = [None] * len(jobs)
        pending: dict[Any, int] = {}
        next_job = 0
        try:
            while next_job < len(jobs) or pending:
                while next_job < len(jobs) and len(pending) < workers:
                    pending[task.remote(fn_ref, jobs[next_job], cwd)] = next_job
                    next_job += 1
                ready, _ = ray.wait(list(pending), num_returns=1)
                index = pending.pop(ready[0])
                results[index] = self._result(ray, ready[0], index, jobs[index])
                if on_done:
                    on_done(results[index])
        finally:
            for ref in pending:  # a failed job: the others are not left running on the cluster
                ray.cancel(ref, force=True)
        return results

    def _result(self, ray, ref, index: int, job: tuple[Any, ...]) -> Any:
        """The job's result; its own exception re-raised with a note naming the job; a lost worker or node reported."""
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as exc:
            cause = exc.cause if isinstance(exc.cause, BaseException) else exc
            cause.add_note(f"raised by {describe_job(index, job)}, run as a Ray task")
            raise cause from None
        except ray.exceptions.RayError as exc:  # the worker process or its node died, also on every retry
            raise ExecutorUnavailable(
                f"{describe_job(index, job)} was lost after {self.config.max_retries} retries "
                f"({type(exc).__name__}: {exc}); rerun with `prefgrasp resume RUN_DIR` once the cluster is healthy: "
                "finished trials are not run again"
            ) from exc


_START_HINT = (
    "Start a cluster with `ray start --head` (its Ray Client server listens on port 10001), or leave "
    "executor.address unset to start a local one for the run."
)


def _check_reachable(address: str, host: str, port: int, timeout_s: float) -> None:
    """Fail within about ``timeout_s`` unless a gRPC server answers at ``host:port`` (Ray Client itself retries
    for up to a minute): a TCP connection, then the HTTP/2 handshake (skipped for TLS, ``RAY_USE_TLS``)."""
    t0 = time.monotonic()
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ExecutorUnavailable(
            f"no Ray cluster answers at executor.address = {address!r} ({host}:{port}: {exc}). " + _START_HINT
        ) from None
    if os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
        return
    import grpc

    channel = grpc.insecure_channel(f"{host}:{port}")
    try:
        grpc.channel_ready_future(channel).result(timeout=max(timeout_s - (time.monotonic() - t0), 0.1))
    except grpc.FutureTimeoutError:
        raise ExecutorUnavailable(
            f"executor.address = {address!r}: {host}:{port} accepts connections but no Ray Client server answered "
            f"within {timeout_s:g} s (is it the head node's Ray Client port, 10001 by default?). " + _START_HINT
        ) from None
    finally:
        channel.close()


def _import_ray():
    try:
        import ray
    except ImportError as exc:
        from prefgrasp_core.errors import DependencyNotInstalled

        raise DependencyNotInstalled(
            f"the ray executor needs Ray, which cannot be imported ({exc}). "
            f"Install it with: pip install '{RAY_REQUIREMENT}'"
        ) from None
    return ray
