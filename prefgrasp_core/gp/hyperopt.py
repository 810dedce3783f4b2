"""Hyperparameter search of the preference GP: evidence maximisation from several starts, coarse to fine.

The optimiser's vector is the kernel's log-space ``theta`` (plus ``log sigma_n`` with ``fit_noise``);
its objective is ``-log Z`` (minus the log hyperprior, if any; :class:`prefgrasp_core.gp.evidence._Evidence`),
minimised by the bounded quasi-Newton method of :mod:`prefgrasp_core.gp.quasi_newton`. For more than
``2 * _SUBSET_PAIRS`` (256) preferences the search goes coarse to fine over nested quarter-size pair
subsets, seeding each level with the optimum, the MAP and a finite-difference Hessian of the level
below, so that few evaluations on all pairs are needed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from prefgrasp_core.errors import ConfigError, ModelFittingError
from prefgrasp_core.gp.evidence import _Evidence
from prefgrasp_core.gp.kernels import Kernel
from prefgrasp_core.gp.linalg import evenly_spread
from prefgrasp_core.gp.quasi_newton import _bounded_quasi_newton, _hessian_fd, _minimise

if TYPE_CHECKING:
    from prefgrasp_core.gp.preference import GPPreference

__all__ = ["optimise_hyperparameters"]

_SUBSET_PAIRS = 128  # smallest pair subset of the coarse-to-fine hyperparameter search


def _subset_levels(pairs: np.ndarray, n: int, tie: np.ndarray | None = None) -> list:
    """Nested pair subsets for the coarse-to-fine search: ``[(pairs_l, points_l, tie_l)]``, level 0
    being all pairs on all ``n`` points; each further level holds an evenly spread quarter (at
    least ``_SUBSET_PAIRS``) of the previous level's pairs, until at most ``2 * _SUBSET_PAIRS``
    remain. ``points_l`` are the sorted indices of the points level ``l`` compares, and
    ``pairs_l`` index into them; ``tie_l`` is the tie mask of its rows (None: all strict)."""
    levels = [(pairs, np.arange(n), tie)]
    current = pairs  # in the original point indices
    while current.shape[0] > 2 * _SUBSET_PAIRS:
        size = max(current.shape[0] // 4, _SUBSET_PAIRS)
        rows = evenly_spread(current.shape[0], size)
        current = current[rows]
        tie = None if tie is None else tie[rows]
        points = np.unique(current.ravel())
        levels.append((np.searchsorted(points, current), points, tie))
    return levels


class _LevelObjectives:
    """Creates the evidence objective of each subset level and remembers them, so that evaluations
    are counted once the search is over."""

    def __init__(self, model: GPPreference, kernel: Kernel, Z: np.ndarray, levels, banded: bool = False) -> None:
        self.model, self.kernel, self.Z, self.levels, self.banded = model, kernel, Z, levels, banded
        self.created: list[tuple[int, _Evidence]] = []

    def at(self, level: int, f_warm=None, a_warm=None) -> _Evidence:
        level_pairs, points, tie = self.levels[level]
        Z = self.Z if level == 0 else self.Z[points]
        objective = _Evidence(self.model, self.kernel, Z, level_pairs, f_warm, a_warm, tie, self.banded)
        self.created.append((level, objective))
        return objective

    def count_into(self, info: dict) -> None:
        for level, objective in self.created:
            if level == 0:
                info["n_evals"] += objective.n_evals
                info["n_newton"] += objective.n_newton
            else:
                info["n_evals_subset"] += objective.n_evals


def optimise_hyperparameters(
    model: GPPreference, kernel, Z, pairs, x0, bounds, rng, f_init, info, refit, tie=None, banded=False
):
    """Maximise the evidence from each start; returns the best ``x`` and, when available, the
    ``(state, K)`` already computed there. ``pairs`` are the rows, ``tie`` their tie mask (None: all
    strict), ``banded`` whether the likelihood carries a tie band (:class:`~prefgrasp_core.gp.evidence._Evidence`).

    Up to ``2 * _SUBSET_PAIRS`` preferences: the bounded quasi-Newton search
    (:func:`_minimise`) on ``-log Z`` from every start. Beyond, coarse to fine, because each
    evaluation costs ``O(m^3)``: nested, evenly spread subsets of the pairs, each a quarter of
    the next (at least ``_SUBSET_PAIRS``), down to one of at most ``2 * _SUBSET_PAIRS``
    (:func:`_coarse_to_fine`). A refit starts the deterministic run on all pairs from the current
    hyperparameters instead. Fills ``info`` (n_starts, n_evals, n_evals_subset, n_newton,
    optimizer_message).
    """
    starts = _optimiser_starts(model.n_restarts, rng, x0, bounds)
    info["n_starts"] = len(starts)
    cap = model.max_evidence_pairs
    capped = cap is not None and pairs.shape[0] > cap
    if cap is not None and capped:
        Z, pairs, tie, f_init = _capped(Z, pairs, tie, f_init, cap)
        info["evidence_pairs"] = int(pairs.shape[0])
    levels = _subset_levels(pairs, Z.shape[0], tie)
    objectives = _LevelObjectives(model, kernel, Z, levels, banded)
    if len(levels) == 1:
        results = []  # (result, objective on all pairs)
        for start in starts:
            objective = objectives.at(0, f_init)
            results.append((_minimise(objective, start, bounds), objective))
    else:
        results = _coarse_to_fine(objectives, starts, x0, bounds, f_init, refit)
    objectives.count_into(info)
    best_x, best_solved, messages = _best_result(results)
    info["optimizer_message"] = "; ".join(messages)
    return best_x, None if capped else best_solved  # a capped search solved a subset only


def _capped(Z, rows, tie, f_init, cap: int):
    """``(Z, rows, tie, f_init)`` of ``cap`` evenly spread comparison rows and the points they compare, the rows
    indexing into those points."""
    keep = evenly_spread(rows.shape[0], cap)
    sub = rows[keep]
    points = np.unique(sub.ravel())
    f_sub = None if f_init is None else np.asarray(f_init, dtype=float)[points]
    return Z[points], np.searchsorted(points, sub), None if tie is None else tie[keep], f_sub


def _optimiser_starts(n_restarts: int, rng, x0, bounds) -> list:
    """``x0`` and, with an ``rng``, ``n_restarts`` log-uniform draws inside the bounds."""
    starts = [x0]
    if n_restarts > 0 and rng is not None:
        if not np.all(np.isfinite(bounds)):
            raise ConfigError("random restarts need finite hyperparameter bounds.")
        starts += [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(n_restarts)]
    return starts


def _coarse_to_fine(objectives: _LevelObjectives, starts, x0, bounds, f_init, refit) -> list:
    """Every start is optimised on the smallest subset; the deterministic start, and a random one
    whose optimum there was better, then climb the levels (:func:`_climb`). A lone refit start
    skips the screening and runs on all pairs from the current hyperparameters."""
    top = len(objectives.levels) - 1
    screened = []
    if not (refit and len(starts) == 1):  # a lone refit start needs no screening
        for start in starts:
            objective = objectives.at(top)
            screened.append((_minimise(objective, start, bounds), objective))
    best = int(np.argmin([res.fun for res, _ in screened])) if screened else 0
    chosen = [0] if best == 0 or not np.isfinite(screened[best][0].fun) else [0, best]
    results = []
    for i in chosen:
        from_current = i == 0 and refit
        climb: Sequence[int]  # the levels to optimise on, in turn
        if from_current:
            x, below, climb = np.clip(x0, bounds[:, 0], bounds[:, 1]), objectives.at(1), [0]
        else:
            res, below = screened[i]
            x = np.clip(np.asarray(res.x, dtype=float), bounds[:, 0], bounds[:, 1])
            climb = range(top - 1, -1, -1)
        results.append(_climb(objectives, x, below, climb, bounds, f_init, from_current))
    return results


def _climb(objectives: _LevelObjectives, x, below: _Evidence, climb, bounds, f_init, from_current):
    """From the optimum ``x`` of the level below, optimise on each level of ``climb`` in turn.

    At each level the optimum of the level below is the start, its MAP (extended by the prediction
    ``f = K a``) starts Newton, and the Hessian of the level below (forward differences of its
    gradient, ``P`` cheap evaluations) seeds the bounded quasi-Newton search
    (:func:`_bounded_quasi_newton`), which then typically needs 3-5 evaluations. Returns
    ``(result, objective)`` of the last level.
    """
    levels = objectives.levels
    for level in climb:
        a_warm = None
        last = below.last
        if not from_current and last is not None and np.array_equal(last[0], x):
            a_warm = np.zeros(levels[level][1].shape[0])
            a_warm[np.searchsorted(levels[level][1], levels[level + 1][1])] = last[1].a
        # the evidence's curvature grows slowly with m (about m^(1/3) was measured);
        # the quasi-Newton updates correct what this estimate gets wrong
        growth = (levels[level][0].shape[0] / levels[level + 1][0].shape[0]) ** (1.0 / 3.0)
        hessian = _hessian_fd(below, x, bounds) * growth
        below = objectives.at(level, f_init if level == 0 else None, a_warm)
        res = _bounded_quasi_newton(below, x, hessian, bounds)
        x = np.asarray(res.x, dtype=float)
    return res, below


def _best_result(results: list):
    """The best finite optimum ``x``, the ``(state, K)`` its objective computed there (or None), and
    every run's message."""
    best_x, best_val, best_solved, messages = None, np.inf, None, []
    for res, objective in results:
        messages.append(str(res.message))
        if np.isfinite(res.fun) and res.fun < best_val:
            best_x, best_val = np.asarray(res.x, dtype=float), float(res.fun)
            last = objective.last
            same = last is not None and np.array_equal(last[0], best_x)
            best_solved = (last[1], last[2]) if same else None
    if best_x is None:
        raise ModelFittingError(
            "every evaluation of the preference-model evidence failed; check the data and "
            "the kernel bounds (or fit with optimize=False)."
        )
    return best_x, best_solved, messages
