"""Numerical guards of a trial: what makes the reward models learn nothing, said in the log and on screen.

Checked after every model update (and, for the answers, once more at the end of the trial):

* outcome features so large that their squares overflow float64 (|o| > 1e150): the squared distances of the SE
  kernel become inf and the model learns nothing — refused (:class:`~prefgrasp_core.errors.InvalidData`), since no
  standardisation can recover digits that were never representable in the kernel's sums;
* an outlier: one outcome many robust standard deviations (1.4826 x the median absolute deviation, or the 10-90 %
  spread / 2.563 where larger: a two-mode feature is no outlier) from the median of its feature — standardised by
  the standard deviation, it squashes every other outcome together;
* a kernel hyperparameter of the outcome model at a bound of its search box (log-space, within 1e-6) once it is
  fitted to at least ``MIN_PAIRS`` comparisons (with fewer the evidence is flat and a bound is no news): the
  evidence wanted to go further, so the box, not the data, set it;
* answers that carry no information: all of at least ``MIN_ANSWERS`` answers the same ('equal', 'skip', or
  always the same side) — "nothing is being learned".

A warning is a line on stderr and a line of the trial's ``warnings.jsonl`` (``after_seq``: the number of events
logged when it arose, ``key``, ``message``, ``time``); each key is said once per trial (a resume, which re-derives
the same warnings, adds none the file has). Why not events of ``events.jsonl``: a warning is a diagnosis of the
results, not one of them, and an event would shift every later event's ``seq`` — the golden records would change
with every new guard.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidData
from ..runs.events import EventLog

__all__ = ["Guards", "MIN_ANSWERS", "MIN_PAIRS", "OVERFLOW", "OUTLIER_MADS", "WARNINGS_FILE"]

WARNINGS_FILE = "warnings.jsonl"
MIN_ANSWERS = 10
MIN_PAIRS = 30
OVERFLOW = 1e150  # its square, 1e300, is near float64's largest (1.8e308); sums of squares of more overflow
OUTLIER_MADS = 1e3
_AT_BOUND = 1e-6


class Guards:
    """The guards of one trial, writing into its event log."""

    def __init__(self, log: EventLog, directory: str | Path | None = None):
        self.log = log
        self.path = Path(directory) / WARNINGS_FILE if directory is not None else None
        self._said: set[str] = set()
        if self.path is not None and self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    self._said.add(json.loads(line)["key"])
                except (ValueError, KeyError, TypeError):
                    continue  # a torn line of a killed run: said again

    def warn(self, key: str, message: str) -> None:
        if key in self._said:
            return
        self._said.add(key)
        print(f"warning: {message}", file=sys.stderr)
        if self.path is not None:
            record = {"after_seq": self.log.seq, "key": key, "message": message, "time": time.time()}
            with self.path.open("a", encoding="utf-8") as fh:
                fh.write(json.dumps(record) + "\n")

    def check_outcomes(self, X: np.ndarray, rollouts: Sequence[int], what: str = "outcome feature") -> None:
        """``X`` (n, d): the stored items' features (rows), of rollouts ``rollouts`` (n,)."""
        X = np.asarray(X, float)
        if X.size == 0:
            return
        big = np.abs(X) > OVERFLOW
        if big.any():
            i, j = (int(v) for v in np.argwhere(big)[0])
            raise InvalidData(
                f"{what} {j} of rollout {rollouts[i]} is {X[i, j]:.3g}: beyond ±{OVERFLOW:g} its square overflows "
                "float64 and the kernel learns nothing; rescale the task's outcome features (divide them by their "
                "typical size)"
            )
        if X.shape[0] < 5:
            return
        median = np.median(X, axis=0)
        # the robust scale: 1.4826 x the MAD, or the 10-90 % spread / 2.563 where that is larger — a feature with two
        # modes (a grasp lifts 15 cm or not at all) has a MAD near 0 and would call its whole upper mode outliers
        q10, q90 = np.percentile(X, [10, 90], axis=0)
        mad = np.maximum(1.4826 * np.median(np.abs(X - median), axis=0), (q90 - q10) / 2.563)
        for col in np.flatnonzero(mad > 0):
            j = int(col)
            z = np.abs(X[:, j] - median[j]) / mad[j]
            i = int(np.argmax(z))
            if z[i] > OUTLIER_MADS:
                self.warn(
                    f"outlier:{j}",
                    f"{what} {j} of rollout {rollouts[i]} is {X[i, j]:.3g}, {z[i]:.3g} robust standard deviations "
                    f"from the median {median[j]:.3g}: standardised, it squashes every other outcome together and "
                    "the model tells them apart no more; check the task's outcome (a diverged simulation?)",
                )

    def check_bounds(self, model: Any, pairs: int, name: str = "outcome model") -> None:
        """Warn about kernel hyperparameters of a model fitted to ``pairs`` comparisons (duck-typed:
        ``model.kernel_`` with ``theta``, ``bounds`` in log space and ``hyperparameter_names``) that sit at a bound
        of the search box."""
        if pairs < MIN_PAIRS:
            return
        kernel = getattr(getattr(model, "model", model), "kernel_", None)
        if kernel is None:
            return
        try:
            theta = np.asarray(kernel.theta, float)
            bounds = np.asarray(kernel.bounds, float).reshape(-1, 2)
            names = list(kernel.hyperparameter_names)
        except (AttributeError, TypeError, ValueError):
            return
        for value, (lo, hi), hp in zip(theta, bounds, names):
            for side, bound in (("lower", lo), ("upper", hi)):
                if np.isfinite(bound) and abs(value - bound) < _AT_BOUND:
                    self.warn(
                        f"bound:{name}:{hp}:{side}",
                        f"the {name}'s {hp} = {np.exp(value):.3g} sits at the {side} bound of its search box: the "
                        "evidence wanted to go further, so the box set it, not the data; widen the bound in the "
                        "model's config, or rescale the outcomes",
                    )

    def check_answers(self, answers: Sequence[Any]) -> None:
        """Warn when at least :data:`MIN_ANSWERS` answers are all the same."""
        if len(answers) < MIN_ANSWERS:
            return
        first = answers[0]
        if all(a == first for a in answers):
            label = first if isinstance(first, str) else f"option {first}"
            self.warn(
                "answers",
                f"nothing is being learned: every answer was {label!r} ({len(answers)} answers); the answers do "
                "not depend on the question, so they say nothing about the reward. Check the oracle",
            )
