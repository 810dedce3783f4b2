"""Layout of a run directory and the files written into it.

A *trial directory* holds one learner run::

    events.jsonl      append-only event log (rollouts, queries, answers, model and policy updates, evaluations)
    metrics.csv       one row per evaluation
    metrics_per_context.csv  one row per evaluation and context key (tasks with a finite set of global contexts, e.g.
                      the objects of a grasping task): rollouts, context, tests, success / correct-option rates,
                      mean reward, regret
    summary.json      task, rollouts, queries, final and curve (see :func:`summary`)
    timing.json       wall-clock costs (kept out of summary.json so that summaries compare exactly)
    checkpoints/      rollout-NNNNNN.json + .npz: learner state (policies, models, data); never pickle

An *experiment directory* holds ``config.toml`` (the resolved config), ``summary.json`` (aggregated over trials per
variant), ``figures/`` and, per variant and trial, ``variants/<variant>/trial-<i>/``. With one variant and one trial
the trial files sit directly in the experiment directory.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..evaluation import PER_CONTEXT_FIELDS
from ..interfaces import EvaluationResult
from .serialize import to_jsonable

__all__ = [
    "write_json",
    "replace_durably",
    "fsync_directory",
    "write_metrics",
    "summary",
    "write_checkpoint",
    "trial_dir",
    "run_root",
    "METRIC_FIELDS",
    "PER_CONTEXT_FILE",
]

PER_CONTEXT_FILE = "metrics_per_context.csv"

METRIC_FIELDS = (
    "rollouts",
    "queries",
    "learning_queries",
    "mean_reward",
    "regret",
    "correct_option_rate",
    "success_rate",
    "reward_model_concordance",
    "recent_reward_model_concordance",
)


def fsync_directory(directory: Path) -> None:
    """Make a rename into ``directory`` durable: without it a power loss can undo the rename."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def replace_durably(tmp: str | Path, path: str | Path) -> None:
    """Rename the written ``tmp`` (fsynced first) to ``path``, then fsync the directory: after a crash ``path`` is
    the old file or the new one, whole."""
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    fsync_directory(Path(path).parent)


def write_json(path: Path, data: Any) -> None:
    """Atomic, durable JSON write (tmp file + fsync + rename + directory fsync)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n")
    replace_durably(tmp, path)


def _write_csv(path: Path, header: Sequence[str], rows) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow(["" if v is None else v for v in row])
    replace_durably(tmp, path)


def write_metrics(path: Path, evaluations: Sequence[EvaluationResult]) -> None:
    """``metrics.csv`` at ``path``; and, if the evaluations report per context key, ``metrics_per_context.csv``
    beside it (long format: one row per evaluation and key)."""
    _write_csv(path, METRIC_FIELDS, ([getattr(e, f) for f in METRIC_FIELDS] for e in evaluations))
    if any(e.per_context is not None for e in evaluations):
        rows = (
            [e.rollouts, key, *(m[f] for f in PER_CONTEXT_FIELDS)]
            for e in evaluations
            for key, m in (e.per_context or {}).items()
        )
        _write_csv(path.with_name(PER_CONTEXT_FILE), ("rollouts", "context", *PER_CONTEXT_FIELDS), rows)


def summary(task: str, evaluations: Sequence[EvaluationResult], rollouts: int, queries: int, extra=None) -> dict:
    """``{"task", "rollouts", "queries", "final": {...}, "curve": [...]}`` of one trial."""
    curve = [{f: getattr(e, f) for f in METRIC_FIELDS} for e in evaluations]
    final = {k: v for k, v in curve[-1].items() if k not in ("rollouts",)} if curve else {}
    if evaluations and evaluations[-1].per_context is not None:
        final["per_context"] = evaluations[-1].per_context
    out = {"task": task, "rollouts": rollouts, "queries": queries, "final": final, "curve": curve}
    if extra:
        out.update(extra)
    return out


def write_checkpoint(directory: Path, rollouts: int, meta: dict, arrays: dict[str, np.ndarray]) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    stem = directory / f"rollout-{rollouts:06d}"
    np.savez(str(stem) + ".npz.tmp.npz", **arrays)  # type: ignore[arg-type]  # numpy's stub: a key may be allow_pickle
    replace_durably(str(stem) + ".npz.tmp.npz", str(stem) + ".npz")
    write_json(Path(str(stem) + ".json"), meta)
    return stem


def trial_dir(root: Path, variant: str, trial: int, flat: bool) -> Path:
    return root if flat else root / "variants" / variant / f"trial-{trial}"


def run_root(directory: Path) -> Path:
    """The run directory that holds ``directory``: ``root`` for ``root/variants/<variant>/trial-<i>``, else itself."""
    directory = Path(directory)
    if directory.name.startswith("trial-") and directory.parent.parent.name == "variants":
        return directory.parents[2]
    return directory
