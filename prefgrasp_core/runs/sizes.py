"""A memory estimate of a run, checked before it starts: a size that cannot fit is refused by its field's name.

Without it ``rollouts = 10**12`` runs until it is killed and ``evaluation.contexts = 10**9`` ends, minutes in, in a
MemoryError. The estimate is a lower bound of what the run must hold at once, so a run it refuses cannot succeed:

- the reward models are Gaussian processes over the stored items, n <= init.rollouts x options + rollouts (options:
  the configured subset, else at least 1, since the task is not built yet); each holds n x n float64 matrices (the
  kernel matrix and its Cholesky factor at least: 2 x 8 n^2 bytes) — counted once, though the outcome, parameter and
  upper-level models each hold their own;
- the fixed evaluation contexts, kept for the whole run: each a context object with its feature array, at least
  256 bytes (measured: 347 bytes per context of the toy and the ball-throwing tasks, with tracemalloc).

Parallel trials (``workers``) hold theirs at the same time. The bound is the machine's physical memory.
"""

from __future__ import annotations

import os

from ..config import ExperimentConfig
from ..errors import ConfigError

__all__ = ["check_run_size", "estimated_bytes", "physical_memory"]

_MATRICES = 2  # kernel matrix and Cholesky factor, float64
_CONTEXT_BYTES = 256


def physical_memory() -> int | None:
    """Bytes of physical memory, or None where the platform does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def estimated_bytes(cfg: ExperimentConfig) -> dict[str, int]:
    """{field: lower bound of the bytes it makes one trial hold}."""
    options = len(cfg.options) if cfg.options else 1
    items = cfg.init.rollouts * options + cfg.rollouts
    return {
        "rollouts": _MATRICES * 8 * items**2,
        "evaluation.contexts": _CONTEXT_BYTES * cfg.evaluation.contexts,
    }


def _human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def check_run_size(cfg: ExperimentConfig, available: int | None = None) -> None:
    """Refuse (:class:`~prefgrasp_core.errors.ConfigError`) a config whose trials cannot fit in memory."""
    available = physical_memory() if available is None else available
    if available is None:
        return
    parallel = max(1, min(cfg.workers, cfg.trials))
    need = estimated_bytes(cfg)
    total = parallel * sum(need.values())
    if total <= available:
        return
    field, biggest = max(need.items(), key=lambda kv: kv[1])
    value = cfg.rollouts if field == "rollouts" else cfg.evaluation.contexts
    detail = (
        f"the reward models' {cfg.init.rollouts * (len(cfg.options) if cfg.options else 1) + cfg.rollouts}-item "
        "kernel matrices"
        if field == "rollouts"
        else "the fixed evaluation contexts"
    )
    raise ConfigError(
        f"{field} = {value} is too large: {detail} alone need at least {_human(biggest)}"
        + (f" per trial, {parallel} trials at once" if parallel > 1 else "")
        + f", and this machine has {_human(available)} of memory; lower {field}"
        + (" or workers" if parallel > 1 else "")
    )
