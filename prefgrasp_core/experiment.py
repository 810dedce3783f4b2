"""Experiments: variants x seeded trials, run locally in a process pool, written to a run directory.

Trial ``i`` of every variant is seeded with ``SeedSequence([seed, i])``: trials are independent streams, and variants
share them (common random numbers make variant comparisons less noisy). Results do not depend on the number of
workers: every trial is a pure function of its config and seed.
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from .components.executors import LocalExecutor  # re-export: its old import path
from .config import ExperimentConfig, apply_overrides, dump_toml, load_config, parse_config, resolve_components
from .errors import ConfigError, RunDirectoryError, RunLogDamaged
from .runs.checksums import scan_log
from .runs.config_check import check_resume_config, resolved_config
from .runs.directory import fsync_directory, summary, trial_dir, write_checkpoint, write_json, write_metrics
from .runs.events import EventLog, read_events
from .runs.lock import RUN_LOCK, TRIAL_LOCK, DirectoryLock
from .runs.provenance import provenance
from .runs.sizes import check_run_size
from .runs.status import write_status

__all__ = [
    "run_experiment",
    "resume_experiment",
    "RunInterrupted",
    "run_trial",
    "expand_variants",
    "LocalExecutor",
    "aggregate",
]


def _deep_merge(base: dict, update: Mapping[str, Any]) -> dict:
    out = copy.deepcopy(base)
    for key, value in update.items():
        if "." in key:
            out = apply_overrides(out, {key: value})
        elif isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def expand_variants(raw: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """{variant name: raw config} — the base config with each variant's tables merged in ("default" if none)."""
    base = {k: v for k, v in raw.items() if k != "variants"}
    variants = raw.get("variants") or {}
    if not variants:
        return {"default": base}
    out = {}
    for name, update in variants.items():
        merged = _deep_merge(base, update)
        parse_config(merged, source=f"variant {name!r}")
        out[name] = merged
    return out


def run_trial(
    raw: dict[str, Any],
    trial: int,
    out: str,
    resume: bool = False,
    progress: bool = False,
    plugins: tuple[str, ...] = (),
) -> dict:
    """Run (or resume) one trial into directory ``out``; returns its summary.

    ``plugins``: names of importable modules with hookimpls, registered on top of this process's plugins (how
    in-process plugins reach trials that run in worker processes).

    BLAS runs on one thread inside a trial, whatever the process: a trial's floating-point results then do not
    depend on how many workers share the machine, and parallel trials do not oversubscribe the cores.
    """
    import scipy.linalg  # load every BLAS before limiting it: threadpoolctl limits loaded libraries only
    import scipy.optimize
    import scipy.sparse.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _run_trial(raw, trial, out, resume, progress, plugins)


def _registry(plugins: tuple[str, ...] = ()):
    """The process-wide registry, or (``plugins`` named) a new one with those modules registered in-process too."""
    import importlib

    from .plugins import PluginManager, get_registry

    if not plugins:
        return get_registry()
    return PluginManager(extra_plugins=[importlib.import_module(name) for name in plugins]).build_registry()


def _run_trial(
    raw: dict[str, Any], trial: int, out: str, resume: bool, progress: bool, plugins: tuple[str, ...] = ()
) -> dict:
    out_dir = Path(out)
    with DirectoryLock(out_dir, TRIAL_LOCK, what="trial"):  # one writer per trial, whichever process runs it
        if resume and (out_dir / "summary.json").exists():
            return _finished_summary(out_dir)
        return _run_locked_trial(raw, trial, out_dir, resume, progress, plugins)


def _finished_summary(out_dir: Path) -> dict:
    """The summary of a finished trial, after checking that its log is whole and ends with the ``end`` event."""
    events = read_events(out_dir / "events.jsonl")
    if not events or events[-1].get("type") != "end":
        raise RunLogDamaged(
            f"{out_dir} has a summary.json but its event log does not end with the trial's 'end' event (it has "
            f"{len(events)} events); the log was changed after the trial finished. Restore it from a backup, or "
            f"delete {out_dir / 'summary.json'} to resume the trial from its log"
        )
    return json.loads((out_dir / "summary.json").read_text())


def _run_locked_trial(
    raw: dict[str, Any], trial: int, out_dir: Path, resume: bool, progress: bool, plugins: tuple[str, ...]
) -> dict:
    from .learner import HierarchicalLearner

    provenance()  # the commit this process's code was loaded from, taken now: a trial can end commits later
    cfg = parse_config(raw)
    registry = _registry(plugins)
    components = resolve_components(cfg, registry)
    log = EventLog(out_dir / "events.jsonl", resume=resume)
    bar = None
    learner = None
    try:
        seed_seq = np.random.SeedSequence([cfg.seed, trial])
        learner = HierarchicalLearner(cfg, components, registry, log, seed_seq, run_dir=out_dir)
        log.append("start", trial=trial, seed=cfg.seed, config=raw, resolved=resolved_config(raw, registry))
        bar = _bar(cfg.rollouts, f"trial {trial}", progress, unit="rollout")
        t0 = time.perf_counter()
        _learn(learner, cfg, out_dir, bar)
        learner.guards.check_answers(learner.answers)
        summ = _trial_summary(learner, cfg, trial)
        log.append("end", summary=summ)
        write_json(out_dir / "summary.json", summ)
        write_json(out_dir / "timing.json", {"wall_s": time.perf_counter() - t0, "per_rollout": learner.timing})
        return summ
    except Exception as exc:
        log.record_failure(exc)
        raise
    finally:
        log.close()
        if bar is not None:
            bar.close()
        if learner is not None and hasattr(learner.oracle, "close"):
            learner.oracle.close()


def _learn(learner, cfg: ExperimentConfig, out_dir: Path, bar) -> None:
    """Initialisation, the first evaluation and ``cfg.rollouts`` learning rollouts, with metrics and checkpoints."""
    learner.initialise()
    learner.evaluate()
    write_metrics(out_dir / "metrics.csv", learner.evaluations)
    for _ in range(cfg.rollouts):
        learner.step()
        t = learner.learning_rollouts
        if learner.evaluations[-1].rollouts == t:
            write_metrics(out_dir / "metrics.csv", learner.evaluations)
        if t % cfg.checkpoint_every == 0 or t == cfg.rollouts:
            meta, arrays = learner.state()
            write_checkpoint(out_dir / "checkpoints", t, meta, arrays)
        if bar is not None:
            e = learner.evaluations[-1]
            bar.set_postfix(
                queries=learner.n_queries,
                learn=learner.answered["learn"],
                reward=f"{e.mean_reward:.2f}",
                correct="-" if e.correct_option_rate is None else f"{e.correct_option_rate:.0%}",
            )
            bar.update(1)
    learner.apply_retractions()  # an answer withdrawn after the last question is asked again, not lost


def _trial_summary(learner, cfg: ExperimentConfig, trial: int) -> dict:
    extra = {
        "seed": cfg.seed,
        "trial": trial,
        "init_rollouts": sum(1 for r in learner.rollouts if r.phase == "init"),
        "init_queries": learner.answered["init"],
        "learning_queries": learner.answered["learn"],
        "skipped": learner.n_skipped,
        "ties": len(learner.ties),
        "invalid_rollouts": sum(1 for r in learner.rollouts if not r.valid),
        "provenance": provenance(),
    }
    return summary(
        learner.task.name,
        learner.evaluations,
        learner.learning_rollouts,
        learner.n_queries - learner.n_skipped - learner.n_withdrawn,
        extra=extra,
    )


def _bar(total: int, desc: str, enabled: bool, unit: str = "trial"):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True)


def aggregate(summaries: list[dict]) -> dict:
    """Mean and std over trials of every curve metric, on the shared evaluation schedule."""
    from .runs.directory import METRIC_FIELDS

    n = min(len(s["curve"]) for s in summaries)
    curve = []
    for i in range(n):
        row: dict[str, Any] = {"rollouts": summaries[0]["curve"][i]["rollouts"]}
        for f in METRIC_FIELDS[1:]:
            vals = [s["curve"][i][f] for s in summaries if s["curve"][i][f] is not None]
            vals = [v for v in vals if isinstance(v, (int, float)) and math.isfinite(v)]
            row[f] = float(np.mean(vals)) if vals else None
            row[f + "_std"] = float(np.std(vals)) if vals else None
        curve.append(row)
    final = {k: v for k, v in curve[-1].items() if k != "rollouts"} if curve else {}
    per_context = _aggregate_per_context([s["final"].get("per_context") for s in summaries])
    if per_context is not None:
        final["per_context"] = per_context
    return {
        "task": summaries[0]["task"],
        "trials": len(summaries),
        "rollouts": summaries[0]["rollouts"],
        "queries": float(np.mean([s["queries"] for s in summaries])),
        "learning_queries": float(np.mean([s.get("learning_queries", 0) for s in summaries])),
        "final": final,
        "curve": curve,
    }


def _aggregate_per_context(blocks: list[dict[str, dict[str, Any]] | None]) -> dict[str, dict[str, Any]] | None:
    """Mean and std over trials of each context key's final metrics (None unless every trial reports them)."""
    present = [b for b in blocks if b is not None]
    if not present or len(present) != len(blocks):
        return None
    out: dict[str, dict[str, Any]] = {}
    for key, first in present[0].items():
        row: dict[str, Any] = {"tests": first.get("tests")}
        for f in first:
            if f == "tests":
                continue
            vals = [b[key][f] for b in present if key in b and isinstance(b[key].get(f), (int, float))]
            vals = [v for v in vals if math.isfinite(v)]
            row[f] = float(np.mean(vals)) if vals else None
            row[f + "_std"] = float(np.std(vals)) if vals else None
        out[key] = row
    return out


def _prepare(raw: dict[str, Any], out: Path, resume: bool):
    variants = expand_variants(raw)
    cfg0 = parse_config(next(iter(variants.values())))
    trials = cfg0.trials
    flat = len(variants) == 1 and trials == 1 and not raw.get("variants")
    jobs = []
    for name, vraw in variants.items():
        vcfg = parse_config(vraw)
        for i in range(vcfg.trials):
            jobs.append((vraw, i, str(trial_dir(out, name, i, flat)), resume, False))
    return variants, cfg0, flat, jobs


def select_variants(raw: dict[str, Any], names: list[str]) -> dict[str, Any]:
    """The config with only the named ``[variants.*]`` tables (in the given order)."""
    have = list(raw.get("variants") or {})
    unknown = [n for n in names if n not in have]
    if unknown:
        raise ConfigError(f"variants {unknown} are not in the config; it has {have or 'no variants'}")
    return {**raw, "variants": {n: raw["variants"][n] for n in names}}


def run_experiment(
    config: str | Path | dict,
    out: str | Path | None = None,
    overrides: list[str] | None = None,
    workers: int | None = None,
    progress: bool = True,
    resume: bool = False,
    variants: list[str] | None = None,
    plugins: Sequence[str | ModuleType] = (),
    allow_change: Sequence[str] = (),
) -> dict:
    """Run every variant (or the named ``variants``) and trial of a config; returns {variant: aggregated summary}.

    ``plugins``: modules with hookimpls (or their importable names) to register in-process on top of the installed
    plugins, in this process and in every worker process. ``resume``: continue the run in ``out`` (see
    :func:`resume_experiment`; ``allow_change`` names the config fields that may differ from the recorded ones).

    The run directory is locked (:mod:`prefgrasp_core.runs.lock`) for as long as this runs, and its
    ``status.json`` says whether it is running, finished, failed or was killed (:mod:`prefgrasp_core.runs.status`).
    """
    lock = None
    if resume:  # refused at once while the run is live, before anything is loaded
        lock = DirectoryLock(Path(out or "."), RUN_LOCK).acquire()
    try:
        if isinstance(config, dict):
            raw = apply_overrides(config, overrides or [])
        else:
            _, raw = load_config(config, overrides)
        if variants:
            raw = select_variants(raw, variants)
        cfg = parse_config(raw)
        out = Path(out) if out is not None else Path("runs") / f"{cfg.name}-{time.strftime('%Y%m%d-%H%M%S')}"
        plugin_names = tuple(p if isinstance(p, str) else p.__name__ for p in plugins)
        registry = _registry(plugin_names)
        expanded, cfg0, flat, jobs = _prepare(raw, out, resume)
        for vraw in expanded.values():  # fail before anything is written or any trial starts
            vcfg = parse_config(vraw)
            resolve_components(vcfg, registry)
            check_run_size(vcfg)
        if resume:
            for vraw, _i, directory, *_ in jobs:
                prepare_resumed_trial(Path(directory), vraw, allow_change, registry)
        else:
            lock = _start_new_run(out, raw)
        return _execute(out, raw, registry, expanded, cfg0, flat, jobs, workers, progress, plugin_names)
    except KeyboardInterrupt as exc:  # the caller learns which directory to resume
        raise RunInterrupted(Path(out if out is not None else ".")) from exc
    finally:
        if lock is not None:
            lock.release()


def _start_new_run(out: Path, raw: dict[str, Any]) -> DirectoryLock:
    """Lock the new run's directory (created if need be), which must hold nothing but the lock, and write its
    config. Locking first, then looking: two runs started into one directory at once cannot both find it empty."""
    lock = DirectoryLock(out, RUN_LOCK).acquire()
    try:
        if any(p.name != RUN_LOCK for p in out.iterdir()):
            raise RunDirectoryError(
                f"run directory {out} is not empty; choose another --out or `prefgrasp resume {out}`"
            )
        (out / "config.toml").write_text(dump_toml(raw))
    except BaseException:
        lock.release()
        raise
    return lock


def _execute(out: Path, raw, registry, expanded, cfg0, flat, jobs, workers, progress, plugin_names) -> dict:
    """Run the trial jobs with ``status.json`` kept up to date; aggregate, write summaries and figures."""
    write_status(out, "running")
    try:
        executor = registry["executors"].get(cfg0.executor.type).load()(cfg0.executor.params or None)
        results = _run_jobs(executor, jobs, workers or cfg0.workers, progress, plugin_names)
        by_variant: dict[str, list[dict]] = {}
        for (vraw, _i, *_), summ in zip(jobs, results):
            name = next(n for n, v in expanded.items() if v is vraw)
            by_variant.setdefault(name, []).append(summ)
        agg = {name: aggregate(s) for name, s in by_variant.items()}
        if not flat:
            for name, a in agg.items():
                write_json(out / "variants" / name / "summary.json", a)
            write_json(out / "summary.json", {"variants": agg, "provenance": provenance()})
    except KeyboardInterrupt:
        write_status(out, "killed", how="interrupted (Ctrl-C or SIGINT)")
        raise
    except BaseException as exc:
        write_status(out, "failed", error=type(exc).__name__, message=str(exc))
        raise
    write_status(out, "finished")
    try:
        from .plots import plot_run

        plot_run(out)
    except Exception as exc:  # a figure must never lose a finished run
        print(f"warning: could not draw figures: {exc}")
    return agg


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run; ``run_dir`` is the directory that ``prefgrasp resume`` continues."""

    def __init__(self, run_dir: Path):
        super().__init__(str(run_dir))
        self.run_dir = Path(run_dir)


def prepare_resumed_trial(
    directory: Path, raw: dict[str, Any], allow_change: Sequence[str] = (), registry: Any = None
) -> None:
    """Before a trial is resumed: its whole log checked, its config compared with the recorded one (a changed
    field refused by name unless allowed), and — when ``rollouts`` was allowed to grow — its ``end`` event and
    summary cut off, so that the replay continues the finished trial."""
    log = directory / "events.jsonl"
    with DirectoryLock(directory, TRIAL_LOCK, what="trial"):  # a worker of a killed run may still be writing
        scan = scan_log(log)
        accepted = check_resume_config(directory, raw, allow_change, scan, registry)
        if "rollouts" not in accepted or not scan.events or scan.events[-1].get("type") != "end":
            return
        new = accepted["rollouts"][1]
        old = int(scan.events[-1].get("summary", {}).get("rollouts", accepted["rollouts"][0]))  # where it ended
        every = parse_config(raw).evaluation.every
        if new < old or old % every:
            raise RunDirectoryError(
                f"{directory}: rollouts can only grow from a multiple of evaluation.every ({every}): the finished "
                f"trial of {old} rollouts evaluated at {old}, which a run of {new} does not; start a new run instead"
            )
        with log.open("r+b") as fh:
            fh.truncate(scan.starts[-1])
            os.fsync(fh.fileno())
        (directory / "summary.json").unlink(missing_ok=True)
        fsync_directory(directory)


def _run_jobs(executor, jobs: list[tuple], workers: int, progress: bool, plugins: tuple[str, ...]) -> list[dict]:
    """Every trial job, by the configured executor (one trial: here, with its own progress bar)."""
    fn = partial(run_trial, plugins=plugins) if plugins else run_trial
    if len(jobs) == 1:
        job = list(jobs[0])
        job[4] = progress
        return [fn(*job)]
    bar = _bar(len(jobs), "trials", progress)
    results = executor.map(fn, jobs, workers, on_done=(lambda _: bar.update(1)) if bar else None)
    if bar:
        bar.close()
    return results


def resume_experiment(
    run_dir: str | Path,
    workers: int | None = None,
    progress: bool = True,
    plugins: Sequence[str | ModuleType] = (),
    allow_change: Sequence[str] = (),
) -> dict:
    """Continue the run in ``run_dir`` (see :mod:`prefgrasp_core.runs.replay`); ``plugins`` as for
    :func:`run_experiment`; ``allow_change``: config fields allowed to differ from the ones the log recorded (a
    safe extension such as ``rollouts``, see :mod:`prefgrasp_core.runs.config_check`)."""
    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.toml"
    if not run_dir.is_dir():
        raise RunDirectoryError(f"{run_dir} is not a directory; give the directory of a run to resume")
    if not cfg_path.exists():
        raise RunDirectoryError(f"{run_dir} has no config.toml; it is not a prefgrasp run directory")
    return run_experiment(
        cfg_path,
        out=run_dir,
        workers=workers,
        progress=progress,
        resume=True,
        plugins=plugins,
        allow_change=allow_change,
    )
