"""Run the conformance checks of installed components outside a test suite (``prefgrasp check NAME``).

The checks are the same pytest classes a plugin's tests subclass (:func:`~prefgrasp_core.testing.conformance_class`),
run by an in-process ``pytest.main`` on a generated module: fixtures, parametrisation and declared expected failures
behave exactly as in a test suite. Components come from the process-wide registry.
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConformanceUnavailable, DependencyNotInstalled, PluginNotFound
from ..registry import ComponentRegistry, Entry

__all__ = ["CheckResult", "find_components", "run_conformance"]

_MODULE = """\
from prefgrasp_core.testing.run_checks import _bound_classes

globals().update(_bound_classes({keys}))
"""


@dataclass
class CheckResult:
    component: str  # "kind:name"
    check: str  # the test's name, or "" for a component that could not be checked
    outcome: str  # "passed", "failed", "xfailed", "skipped", "unavailable"
    message: str = ""


def find_components(spec: str, registry: ComponentRegistry, plugin_distributions: dict[str, str]) -> list[Entry]:
    """``kind:name``, an entry-point plugin (or distribution) name -> its components, or a component name."""
    kind, sep, name = spec.partition(":")
    if sep:
        return [registry[kind].get(name)]
    entries = registry.all_entries()
    dist = plugin_distributions.get(spec, spec)
    by_plugin = [e for e in entries if e.distribution == dist]
    if by_plugin:
        return by_plugin
    by_name = [e for e in entries if e.name == spec]
    if by_name:
        return by_name
    installed = ", ".join(f"{e.kind}:{e.name}" for e in entries) or "none"
    plugins = ", ".join(sorted(plugin_distributions)) or "none"
    raise PluginNotFound(
        f"no installed component or plugin is named {spec!r}. Installed components: {installed}. "
        f"Installed plugins: {plugins}. Name one as kind:name, by name, or by plugin."
    )


def _bound_classes(keys: list[str]) -> dict[str, type]:
    from ..plugins import get_registry
    from .kind_checks import conformance_class

    registry = get_registry()
    classes = {}
    for key in keys:
        kind, _, name = key.partition(":")
        cls = conformance_class(registry[kind].get(name), registry)
        classes[cls.__name__] = cls
    return classes


class _Collector:
    """pytest plugin recording one result per check."""

    def __init__(self, names: dict[str, str]):
        self.names = names  # test class name -> "kind:name"
        self.results: list[CheckResult] = []

    def pytest_runtest_logreport(self, report):
        if report.when != "call" and report.passed:
            return
        if report.when == "teardown" and report.skipped:
            return
        cls, _, check = report.nodeid.split("::", 1)[1].partition("::")
        outcome = "xfailed" if hasattr(report, "wasxfail") else report.outcome
        message = _failure_message(report) if report.failed else getattr(report, "wasxfail", "")
        self.results.append(CheckResult(self.names.get(cls, cls), check, outcome, message))

    def pytest_collectreport(self, report):
        if report.failed:
            self.results.append(CheckResult("(collection)", "", "failed", _failure_message(report)))


def _failure_message(report) -> str:
    """The failing line and pytest's ``E`` lines of the innermost frame (the whole text if there are none)."""
    text = report.longreprtext
    last_block = text.split("\n\n")
    lines = [ln for block in last_block[-3:] for ln in block.splitlines() if ln.startswith((">", "E "))]
    return "\n".join(lines[-8:]) if lines else text.strip().splitlines()[-1] if text.strip() else "failed"


def run_conformance(entries: list[Entry], registry: ComponentRegistry) -> list[CheckResult]:
    """Each entry's kind's conformance checks, one :class:`CheckResult` per check (pytest must be installed)."""
    try:
        import pytest
    except ImportError:
        raise DependencyNotInstalled(
            "running conformance checks needs pytest. Install it with: pip install 'prefgrasp-core[test]'"
        ) from None
    from .kind_checks import conformance_class

    results, names = [], {}
    for entry in entries:
        key = f"{entry.kind}:{entry.name}"
        try:
            names[conformance_class(entry, registry).__name__] = key
        except (ConformanceUnavailable, DependencyNotInstalled) as exc:
            results.append(CheckResult(key, "", "unavailable", str(exc)))
    if not names:
        return results
    collector = _Collector(names)
    with tempfile.TemporaryDirectory(prefix="prefgrasp-check-") as tmp:
        # a unique module name: a second run in the same process must not meet the first one's module
        module = Path(tmp) / f"test_conformance_{Path(tmp).name.replace('-', '_')}.py"
        module.write_text(_MODULE.format(keys=json.dumps(sorted(names.values()))))
        (Path(tmp) / "pytest.ini").write_text("[pytest]\n")
        args = [
            str(module),
            "-q",
            "-p",
            "no:cacheprovider",
            "-c",
            str(Path(tmp) / "pytest.ini"),
            "--rootdir",
            tmp,
            "--capture=sys",
            "--import-mode=importlib",
        ]
        output = io.StringIO()
        with contextlib.redirect_stdout(output):
            code = pytest.main(args, plugins=[collector])
    if code not in (0, 1) and not collector.results:
        results.append(CheckResult("(pytest)", "", "failed", f"pytest exited with {code}:\n{output.getvalue()}"))
    order = {f"{e.kind}:{e.name}": i for i, e in enumerate(entries)}
    return sorted(results + collector.results, key=lambda r: order.get(r.component, -1))
