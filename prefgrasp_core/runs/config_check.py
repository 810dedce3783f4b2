"""The config a trial is resumed with, checked against the resolved config its log's first event recorded.

Every trial's first event (``start``) stores ``resolved``: the validated config with every default filled in. At
resume the run directory's ``config.toml`` is resolved again and compared field by field; a changed field refuses
the resume by its dotted name, unless it is named with ``--allow-change FIELD`` — meant for safe extensions such as
``rollouts`` (a longer run continues where the finished or killed one stopped; the replay still checks every logged
rollout and answer against the re-run). An accepted change is recorded in the trial's ``config-changes.json`` so
that a later resume of the same, changed run is not refused again.

Fields that never change a trial's events (how many trials or workers, the executor, the report's table, the run's
name) are not compared. A field that the recorded config does not have (added to prefgrasp since) is reported on
screen and resumed with its default.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..config import parse_config, resolve_components
from ..errors import RunLogDamaged
from .checksums import LogScan, scan_log
from .directory import write_json

__all__ = ["resolved_config", "check_resume_config", "CHANGES_FILE", "NOT_COMPARED"]

CHANGES_FILE = "config-changes.json"
# "config_dir" (where relative file paths are resolved) is a machine path: the run's config.toml keeps the first one,
# and a config given as a table at the start has none, whereas the resume reads it from a file.
NOT_COMPARED = ("trials", "workers", "executor", "report", "name", "variants", "config_dir")


def resolved_config(raw: dict[str, Any], registry: Any = None) -> dict[str, Any]:
    """The validated config with its defaults, as JSON (what the ``start`` event stores); with the ``registry``,
    every component's params validated by its plugin's model, with the plugin's defaults too (so that setting a
    component's parameter that was left at its default is a change)."""
    cfg = parse_config(raw)
    out = cfg.model_dump(mode="json")
    if registry is not None:
        for field, (_entry, params) in resolve_components(cfg, registry).items():
            if hasattr(params, "model_dump"):
                out[field] = {"type": out[field]["type"], **params.model_dump(mode="json")}
    return out


def _flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(tree, dict) and tree:
        out: dict[str, Any] = {}
        for key, value in tree.items():
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: tree}


def _differences(old: dict[str, Any], new: dict[str, Any]) -> tuple[dict[str, tuple[Any, Any]], list[str]]:
    """({field: (recorded, now)} of the changed fields, [fields the recorded config lacks])."""
    a, b = _flatten(old), _flatten(new)
    skip = tuple(NOT_COMPARED)

    def compared(field: str) -> bool:
        return not any(field == s or field.startswith(s + ".") for s in skip)

    changed = {f: (a.get(f), b.get(f)) for f in sorted(set(a) | set(b)) if compared(f) and f in a and a[f] != b.get(f)}
    added = sorted(f for f in b if f not in a and compared(f))
    return changed, added


def _parent_covered(field: str, names: Iterable[str]) -> bool:
    return any(field == n or field.startswith(n + ".") for n in names)


def _recorded_changes(trial_dir: Path) -> dict[str, Any]:
    try:
        return dict(json.loads((trial_dir / CHANGES_FILE).read_text()))
    except (OSError, ValueError, TypeError):
        return {}


def check_resume_config(
    trial_dir: Path,
    raw: dict[str, Any],
    allow_change: Iterable[str] = (),
    scan: LogScan | None = None,
    registry: Any = None,
) -> dict[str, tuple[Any, Any]]:
    """Refuse (:class:`~prefgrasp_core.errors.RunLogDamaged`) a resume of ``trial_dir`` with config ``raw`` whose
    resolved fields differ from the recorded ones, except those named in ``allow_change`` (or accepted before);
    returns the accepted changes {field: (recorded, now)}. The whole log is checked on the way (``scan``).
    ``registry``: resolve the components' params with their plugins' models, as the ``start`` event did."""
    scan = scan if scan is not None else scan_log(trial_dir / "events.jsonl")
    if not scan.events:
        return {}
    start = scan.events[0]
    log = trial_dir / "events.jsonl"
    if start.get("type") != "start":
        raise RunLogDamaged(f"{log}: the first event is {start.get('type')!r}, not 'start'; it is not a trial's log")
    recorded = start.get("resolved")
    if recorded is None:  # a log of an older prefgrasp: resolve its raw config with this code
        recorded = resolved_config(start.get("config") or {}, registry)
    changed, added = _differences(recorded, resolved_config(raw, registry))
    allowed = list(allow_change)
    before = _recorded_changes(trial_dir)
    refused = {f: v for f, v in changed.items() if not _parent_covered(f, allowed) and before.get(f) != _jsonish(v[1])}
    if refused:
        listed = "; ".join(f"{f}: {old!r} when the run started, {new!r} now" for f, (old, new) in refused.items())
        fields = " ".join(f"--allow-change {f}" for f in refused)
        raise RunLogDamaged(
            f"{trial_dir}: the config changed since the run started ({listed}); the run cannot be resumed with this "
            f"config. Restore config.toml, or, if the change is a safe extension (more rollouts), resume with "
            f"`prefgrasp resume {_run_root(trial_dir)} {fields}`"
        )
    for field in added:
        print(
            f"warning: {trial_dir}: config field {field} did not exist when the run started; resumed with its default",
            file=sys.stderr,
        )
    accepted = {f: v for f, v in changed.items() if f not in refused}
    if accepted:
        write_json(trial_dir / CHANGES_FILE, {**before, **{f: new for f, (_old, new) in accepted.items()}})
    return accepted


def _jsonish(value: Any) -> Any:
    return json.loads(json.dumps(value))


def _run_root(trial_dir: Path) -> Path:
    """The experiment directory of a trial directory (``.../variants/<v>/trial-<i>`` or the directory itself)."""
    if trial_dir.parent.parent.name == "variants":
        return trial_dir.parent.parent.parent
    return trial_dir
