"""``prefgrasp`` command line: run | resume | status | plot | plugins | check | schema.

Every error ends the command with one line saying what went wrong and what to do, and an exit status that tells
the kinds apart (:data:`EXIT_CODES`, listed in the README); only an error that is a bug in prefgrasp or a plugin
shows its traceback.
"""

from __future__ import annotations

import argparse
import errno
import json
import shlex
import sys
from pathlib import Path

from .errors import DependencyNotInstalled, PrefGraspError

#: exit status -> meaning (the README's table)
EXIT_CODES = {
    0: "success",
    1: "an unexpected error (a bug: the traceback is shown) or a failed check",
    2: "invalid config or input (also wrong command-line arguments)",
    3: "the run directory is in use by another live process",
    4: "the run directory cannot be used as asked (missing, not empty, or its log does not fit the config)",
    5: "the event log was changed after it was written, or the config changed since the run started",
    6: "disk full (or quota exceeded)",
    7: "permission denied or read-only file system",
    8: "a path is a file where a directory is needed, or a directory where a file is",
    9: "another operating-system error",
    130: "interrupted (Ctrl-C)",
}

_OS_ERRORS = {
    errno.ENOSPC: (6, "disk full", "free some space"),
    errno.EDQUOT: (6, "disk quota exceeded", "free some space"),
    errno.EACCES: (7, "permission denied", "choose a directory you may write to, or fix its permissions"),
    errno.EPERM: (7, "operation not permitted", "choose a directory you may write to, or fix its permissions"),
    errno.EROFS: (7, "read-only file system", "choose a directory on a writable file system"),
    errno.ENOTDIR: (8, "a path is a file, not a directory", "give a directory path (--out or RUN_DIR)"),
    errno.EEXIST: (8, "a file is in the way of a directory", "give a directory path (--out or RUN_DIR)"),
    errno.EISDIR: (8, "a path is a directory, not a file", "give the path of a file"),
}


def os_error_line(exc: OSError, resume_hint: str | None = None) -> tuple[int, str]:
    """(exit status, one-line message) of an operating-system error."""
    code, what, todo = _OS_ERRORS.get(exc.errno or 0, (9, exc.strerror or type(exc).__name__, "check the path"))
    where = f" ({exc.filename})" if exc.filename else ""
    then = f"; then `{resume_hint}`" if resume_hint else ""
    return code, f"error: {what}{where}: {exc.strerror or exc}; {todo}{then}"


__all__ = ["main"]


def _cmd_run(args) -> int:
    from .experiment import run_experiment

    agg = run_experiment(
        args.config,
        out=args.out,
        overrides=args.set,
        workers=args.workers,
        progress=not args.quiet,
        variants=args.variant or None,
    )
    _print_result(agg)
    return 0


def _cmd_resume(args) -> int:
    from .runs.lock import refuse_if_locked

    refuse_if_locked(args.run_dir)  # at once, before the imports of a run
    from .experiment import resume_experiment

    agg = resume_experiment(args.run_dir, workers=args.workers, progress=not args.quiet, allow_change=args.allow_change)
    _print_result(agg)
    return 0


def _cmd_status(args) -> int:
    from .runs.status import describe_run, read_status

    if args.json:
        print(json.dumps(read_status(args.run_dir), indent=2))
        return 0
    _state, lines = describe_run(args.run_dir)
    print("\n".join(lines))
    return 0


def _print_result(agg: dict) -> None:
    for name, a in agg.items():
        f = a["final"]
        learning = a.get("learning_queries")
        asked = f"{a['queries']:.0f} queries" + ("" if learning is None else f" ({learning:.0f} while learning)")
        parts = [f"{name}: {a['rollouts']} rollouts, {asked}"]
        if f.get("mean_reward") is not None:
            parts.append(f"mean reward {f['mean_reward']:.3f}")
        if f.get("regret") is not None:
            parts.append(f"regret {f['regret']:.3f}")
        if f.get("correct_option_rate") is not None:
            parts.append(f"correct option {f['correct_option_rate']:.0%}")
        if f.get("success_rate") is not None:
            parts.append(f"success {f['success_rate']:.0%}")
        print(", ".join(parts))


def _cmd_plot(args) -> int:
    from .plots import plot_run

    for path in plot_run(Path(args.run_dir)):
        print(path)
    return 0


def _requirement_status(entry) -> str:
    """The DependencyNotInstalled message of a component whose requirements are missing, else "ok"."""
    try:
        entry.check_requirements()
    except DependencyNotInstalled as exc:
        return str(exc)
    return "ok"


def _cmd_plugins(args) -> int:
    from .known_plugins import load_known_plugins
    from .plugins import get_plugin_manager, get_registry

    registry = get_registry()
    entries = registry.all_entries()
    status = [_requirement_status(e) for e in entries]
    header = ("kind", "name", "distribution", "version", "status")
    rows = [
        (e.kind, e.name, e.distribution, e.version or "-", "ok" if st == "ok" else "missing dependency")
        for e, st in zip(entries, status)
    ]
    installed = {e.distribution for e in entries}
    missing = [p for p in load_known_plugins() if p.distribution not in installed]
    if args.json:
        out = [dict(zip(header, r), error=None if st == "ok" else st) for r, st in zip(rows, status)]
        out += [
            {
                "kind": k,
                "name": n,
                "distribution": p.distribution,
                "version": None,
                "status": "not installed",
                "error": f"{p.distribution} is not installed. Install it with: {p.install}",
            }
            for p in missing
            for k, names in p.provides.items()
            for n in names
        ]
        print(json.dumps(out, indent=2))
        return 0
    width = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    print("Installed components:")
    for r in [header] + rows:
        print("  " + "  ".join(c.ljust(w) for c, w in zip(r, width)).rstrip())
    broken = [(e, st) for e, st in zip(entries, status) if st != "ok"]
    if broken:
        print("\nInstalled but not usable (DependencyNotInstalled):")
        for e, st in broken:
            print(f"  {e.kind}/{e.name}: {st}")
    failed = get_plugin_manager().failed
    for name, why in failed.items():
        print(f"  plugin {name!r} failed to load: {why}")
    if missing:
        print("\nKnown but not installed (registry.toml):")
        for p in missing:
            provides = ", ".join(f"{k}: {', '.join(v)}" for k, v in p.provides.items())
            print(f"  {p.distribution}  ({provides})  install: {p.install}")
    return 0


def _cmd_check(args) -> int:
    from .plugins import get_plugin_manager, get_registry
    from .testing.run_checks import find_components, run_conformance

    registry = get_registry()
    plugins = {
        name: dist
        for name, (dist, _) in get_plugin_manager().distributions.items()
        if dist not in ("prefgrasp-core", "(in-process)")
    }
    entries = [e for spec in args.names for e in find_components(spec, registry, plugins)]
    results = run_conformance(entries, registry)
    current = None
    for r in results:
        if r.component != current:
            current = r.component
            print(current)
        if r.outcome == "unavailable":
            print(f"  not checked: {r.message}")
            continue
        print(f"  {r.outcome:8} {r.check}")
        if r.message and r.outcome == "failed":
            print("\n".join("           " + line for line in r.message.splitlines()))
    counts = {o: sum(r.outcome == o for r in results) for o in ("passed", "failed", "xfailed", "unavailable")}
    print(", ".join(f"{n} {o}" for o, n in counts.items() if n) or "nothing to check")
    ran = counts["passed"] + counts["failed"] + counts["xfailed"]
    if counts["failed"] or not ran:
        if not ran:
            print("error: no conformance check could run for " + ", ".join(args.names), file=sys.stderr)
        return 1
    return 0


def _cmd_schema(args) -> int:
    from .config import ExperimentConfig

    print(json.dumps(ExperimentConfig.model_json_schema(), indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="prefgrasp", description="Learn grasps from human preferences.")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run an experiment config")
    r.add_argument("config")
    r.add_argument("--out", help="run directory (default runs/<name>-<time>)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config value")
    r.add_argument("--workers", type=int, help="parallel trial processes")
    r.add_argument(
        "--variant", action="append", default=[], metavar="NAME", help="run only this [variants.NAME] (repeatable)"
    )
    r.add_argument("--quiet", action="store_true")
    r.set_defaults(func=_cmd_run)
    s = sub.add_parser("resume", help="continue a run that was interrupted")
    s.add_argument("run_dir")
    s.add_argument("--workers", type=int)
    s.add_argument("--quiet", action="store_true")
    s.add_argument(
        "--allow-change",
        action="append",
        default=[],
        metavar="FIELD",
        help="accept a config field that differs from the one the run started with (a safe extension, e.g. "
        "rollouts); repeatable",
    )
    s.set_defaults(func=_cmd_resume)
    st = sub.add_parser("status", help="whether a run is running, finished, failed or was killed")
    st.add_argument("run_dir")
    st.add_argument("--json", action="store_true")
    st.set_defaults(func=_cmd_status)
    pl = sub.add_parser("plot", help="draw the figures of a run directory")
    pl.add_argument("run_dir")
    pl.set_defaults(func=_cmd_plot)
    pg = sub.add_parser("plugins", help="list installed components and installable plugins")
    pg.add_argument("--available", action="store_true", help="also list known plugins that are not installed")
    pg.add_argument("--json", action="store_true")
    pg.set_defaults(func=_cmd_plugins)
    ck = sub.add_parser(
        "check",
        help="run the conformance checks of installed components or plugins",
        description="NAME is kind:name (e.g. query_schemes:best), a component name, or an installed "
        "plugin (entry-point or distribution name: all its components).",
    )
    ck.add_argument("names", nargs="+", metavar="NAME")
    ck.set_defaults(func=_cmd_check)
    sc = sub.add_parser("schema", help="print the JSON schema of experiment configs")
    sc.set_defaults(func=_cmd_schema)
    return p


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except OSError:
        return False


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except PrefGraspError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:
        run_dir = getattr(args, "run_dir", None) or getattr(args, "out", None)
        started = args.command in ("run", "resume") and run_dir and _is_file(Path(run_dir) / "config.toml")
        hint = f"prefgrasp resume {run_dir}" if started else None
        code, line = os_error_line(exc, hint)
        print(line, file=sys.stderr)
        return code
    except KeyboardInterrupt as exc:
        run_dir = getattr(exc, "run_dir", None)
        where = shlex.quote(str(run_dir)) if run_dir is not None else "RUN_DIR"
        print(f"\ninterrupted; continue with `prefgrasp resume {where}`", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
