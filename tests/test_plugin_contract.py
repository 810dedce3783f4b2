"""The plugin contract, checked from the registry: every hook is documented and called through pluggy, every
registered component runs through its kind's conformance class, and registry.toml names real conformance classes."""

from __future__ import annotations

import ast
import inspect
import io
import re
from importlib import metadata
from pathlib import Path

import pytest

from prefgrasp_core import hookimpl, hookspecs
from prefgrasp_core.components.executors import LocalExecutor
from prefgrasp_core.components.terminal_oracle import TerminalOracle
from prefgrasp_core.errors import ConformanceUnavailable, PrefGraspError
from prefgrasp_core.known_plugins import PACKAGED_REGISTRY, load_known_plugins, resolve_conformance_class
from prefgrasp_core.plugins import PluginManager
from prefgrasp_core.testing import CONFORMANCE_BY_KIND, ExecutorChecks, OracleChecks, conformance_class
from prefgrasp_core.testing.conformance import ConformanceBase
from prefgrasp_core.testing.kind_checks import UNCHECKED_CORE, kind_conformance
from prefgrasp_core.testing.registries import isolated_registry
from prefgrasp_core.testing.toy import ToyTask, toy_query

ROOT = Path(__file__).resolve().parents[1]
HOOKS = [f"prefgrasp_register_{kind}" for kind in hookspecs.KINDS]


# -- the hooks ---------------------------------------------------------------------------------------------------
def _probe_plugin(kind: str, name: str = "probe"):
    def impl(register):
        register(name, "prefgrasp_core.testing.toy:ToyTask", summary="a probe")

    return type(f"Probe_{kind}", (), {f"prefgrasp_register_{kind}": hookimpl(impl)})


def _factory_signature(kind: str) -> str:
    doc = inspect.getdoc(getattr(hookspecs, f"prefgrasp_register_{kind}")) or ""
    match = re.search(r"Factory: ``(.+?)``", doc)
    assert match, f"prefgrasp_register_{kind}'s docstring does not say 'Factory: ``factory(...) -> Interface``'"
    return match.group(1)


def test_kinds_and_hooks_agree():
    specs = sorted(name for name in vars(hookspecs) if name.startswith("prefgrasp_register_"))
    assert specs == sorted(HOOKS)


@pytest.mark.parametrize("kind", hookspecs.KINDS)
def test_hook_documents_its_contract(kind):
    doc = inspect.getdoc(getattr(hookspecs, f"prefgrasp_register_{kind}"))
    assert "-> " in _factory_signature(kind) and "called" in doc, "say what the factory returns and when it is called"
    for checks in kind_conformance(kind).checks:
        assert checks in doc, f"name the conformance class {checks} in the hook's docstring"


@pytest.mark.parametrize("kind", hookspecs.KINDS)
def test_hook_is_documented_in_docs_plugins_md(kind):
    text = (ROOT / "docs" / "plugins.md").read_text()
    sections = dict(re.findall(r"^## `?(\w+)`?\n(.*?)(?=^## |\Z)", text, flags=re.M | re.S))
    assert kind in sections, f"docs/plugins.md has no '## {kind}' section"
    section = sections[kind]
    assert f"prefgrasp_register_{kind}" in section
    assert _factory_signature(kind) in section, "the factory signature must match the hookspec's docstring"
    for checks in kind_conformance(kind).checks:
        assert checks in section
    assert "```python" in section, "give an example"


@pytest.mark.parametrize("kind", hookspecs.KINDS)
def test_hook_is_called_through_pluggy(kind):
    """A hookwrapper and pluggy's call monitoring see every register call, each bound to its plugin's distribution."""
    hook_name = f"prefgrasp_register_{kind}"
    wrapped, monitored = [], []

    def wrap(register):
        wrapped.append(register.distribution)
        return (yield)

    tracer = type("Tracer", (), {hook_name: hookimpl(wrapper=True)(wrap)})
    manager = PluginManager(load_entrypoints=False, extra_plugins=[_probe_plugin(kind), tracer])
    manager.pm.add_hookcall_monitoring(
        lambda name, impls, kwargs: (
            monitored.append((name, kwargs["register"].distribution)) if name == hook_name else None
        ),
        lambda outcome, name, impls, kwargs: None,
    )
    registry = manager.build_registry()
    entry = registry[kind].get("probe")
    assert entry.distribution == "(in-process)" and entry.summary == "a probe"
    core = ["prefgrasp-core"] if any(e.distribution == "prefgrasp-core" for e in registry[kind].entries()) else []
    assert wrapped == core + ["(in-process)"]
    assert monitored == [(hook_name, d) for d in core + ["(in-process)"]]


def test_bound_register_implements_the_register_protocol():
    from prefgrasp_core.hookspecs import Register
    from prefgrasp_core.plugins import BoundRegister

    assert inspect.signature(BoundRegister.__call__) == inspect.signature(Register.__call__)


@pytest.mark.parametrize("kind", hookspecs.KINDS)
def test_contributing_guide_gives_the_factory_convention(kind):
    text = (ROOT / "CONTRIBUTING.md").read_text()
    assert f"| `{kind}`" in text and _factory_signature(kind) in text


def test_duplicate_names_report_the_first_registration_first():
    with pytest.raises(PrefGraspError, match="by prefgrasp-core and by \\(in-process\\)"):
        isolated_registry([_probe_plugin("query_schemes", name="best")])


# -- every registered component through its kind's conformance class -------------------------------------------------
@pytest.mark.parametrize("kind", hookspecs.KINDS)
def test_every_kind_has_a_conformance_class(kind):
    contract = kind_conformance(kind)  # raises ConformanceUnavailable naming the table to extend
    for name in contract.checks:
        assert issubclass(resolve_conformance_class(name), ConformanceBase)


def test_a_kind_without_conformance_class_fails_clearly():
    with pytest.raises(ConformanceUnavailable, match="add a row for it to CONFORMANCE_BY_KIND"):
        kind_conformance("teleporters")


_CORE = isolated_registry()
_CORE_ENTRIES = [e for e in _CORE.all_entries() if e.distribution == "prefgrasp-core"]
_CORE_UNAVAILABLE: dict[str, str] = {}
for _entry in _CORE_ENTRIES:
    try:
        _cls = conformance_class(_entry, _CORE)
    except ConformanceUnavailable as _exc:
        _CORE_UNAVAILABLE[f"{_entry.kind}:{_entry.name}"] = str(_exc)
    else:
        globals()[_cls.__name__] = _cls


def test_core_components_are_all_checked():
    assert _CORE_ENTRIES and set(UNCHECKED_CORE) <= {f"{e.kind}:{e.name}" for e in _CORE_ENTRIES}
    undeclared = {k: why for k, why in _CORE_UNAVAILABLE.items() if k not in UNCHECKED_CORE}
    assert not undeclared, f"core components that no conformance class checks: {undeclared}"
    generated = {name for name in globals() if name.startswith("Test_")}
    assert len(generated) == len(_CORE_ENTRIES) - len(_CORE_UNAVAILABLE) + len(_PLUGIN_CLASSES)


class TestTerminalOracleConformance(OracleChecks):
    """The terminal oracle (UNCHECKED_CORE: it needs a person) with scripted keys instead of a terminal."""

    def make_oracle(self):
        keys = iter("1e2s1e2s1e2s")
        return TerminalOracle(ToyTask(), stdout=io.StringIO(), read_key=lambda: next(keys))

    def make_query(self, query_id):
        return toy_query(query_id)


class TestExecutorChecksCatchAWrongExecutor:
    """ExecutorChecks fails an executor that breaks the contract."""

    class Reversed(LocalExecutor):
        def map(self, fn, jobs, workers, on_done=None):
            return super().map(fn, jobs, workers, on_done)[::-1]

    class Swallowing(LocalExecutor):
        def map(self, fn, jobs, workers, on_done=None):
            try:
                return super().map(fn, jobs, workers, on_done)
            except Exception:
                return []

    def _checks(self, executor):
        return type("Checks", (ExecutorChecks,), {"make_executor": lambda self: executor, "parallel_workers": 1})()

    def test_order(self):
        with pytest.raises(AssertionError):
            self._checks(self.Reversed()).test_results_in_job_order_whatever_the_workers()

    def test_exceptions(self):
        with pytest.raises(pytest.fail.Exception):
            self._checks(self.Swallowing()).test_a_failing_job_raises(1)


# -- first-party plugins, where installed --------------------------------------------------------------------------
def _installed_first_party():
    eps = {ep.name: ep for ep in metadata.entry_points(group="prefgrasp")}
    return [p for p in load_known_plugins() if p.entry_point in eps]


_PLUGIN_REGISTRY = PluginManager().build_registry()


def _plugin_classes() -> list[type]:
    """Plugin components whose checks need nothing but the registry (tasks, models, ...): run here too."""
    out = []
    for plugin in _installed_first_party():
        for entry in _PLUGIN_REGISTRY.all_entries():
            if entry.distribution != plugin.distribution or f"{entry.kind}:{entry.name}" in plugin.unchecked:
                continue
            contract = CONFORMANCE_BY_KIND.get(entry.kind)  # a kind without a row fails its own test above
            if contract is not None and contract.partner is None:
                out.append(conformance_class(entry, _PLUGIN_REGISTRY))
    return out


_PLUGIN_CLASSES = _plugin_classes()
for _cls in _PLUGIN_CLASSES:
    globals()[_cls.__name__ + "_plugin"] = _cls


def _subclassed_checks(tests_dir: Path) -> set[type]:
    """Conformance classes that some class in ``tests_dir`` derives from (directly or through another check)."""
    import prefgrasp_core.testing as t

    namespaces = [t]
    try:  # the grasp scene's test kit, where the grasp scene library is installed
        import prefgrasp_scene.testing.differential as d
        import prefgrasp_scene.testing.grasp_checks as g

        namespaces += [g, d]
    except ImportError:
        pass
    known = {}
    for namespace in namespaces:
        known.update(
            {k: v for k, v in vars(namespace).items() if isinstance(v, type) and issubclass(v, ConformanceBase)}
        )
    found = set()
    for path in tests_dir.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                for base in node.bases:
                    name = base.attr if isinstance(base, ast.Attribute) else getattr(base, "id", None)
                    if name in known:
                        found.update(c for c in known[name].__mro__ if issubclass(c, ConformanceBase))
    return found


@pytest.mark.parametrize("plugin", _installed_first_party(), ids=lambda p: p.distribution)
def test_first_party_plugin_runs_its_conformance_classes(plugin):
    """registry.toml's ``conformance`` names real classes that the plugin's tests subclass, and every component of
    the plugin is checked: here (kinds needing nothing but the registry), by its own tests, or declared unchecked."""
    classes = plugin.conformance_classes()
    assert all(issubclass(c, ConformanceBase) for c in classes)
    subclassed = _subclassed_checks(ROOT / plugin.path / "tests")
    missing = [c.__name__ for c in classes if c not in subclassed]
    assert not missing, f"{plugin.distribution}'s tests subclass none of {missing} (registry.toml says they do)"
    entries = [e for e in _PLUGIN_REGISTRY.all_entries() if e.distribution == plugin.distribution]
    assert {f"{e.kind}:{e.name}" for e in entries} >= set(plugin.unchecked), "stale `unchecked` keys"
    for entry in entries:
        key = f"{entry.kind}:{entry.name}"
        contract = kind_conformance(entry.kind)
        if key in plugin.unchecked or contract.partner is None:
            continue
        kind_classes = {resolve_conformance_class(n) for n in contract.checks}
        assert kind_classes & set(classes) & subclassed, (
            f"{key}: list {sorted(contract.checks)} in registry.toml's conformance for {plugin.distribution} and "
            "subclass it in the plugin's tests, or explain in `unchecked` why not"
        )


# -- registry.toml -------------------------------------------------------------------------------------------------
def test_packaged_registry_is_byte_equal_to_the_top_level_one():
    assert PACKAGED_REGISTRY.read_bytes() == (ROOT / "registry.toml").read_bytes(), (
        "copy registry.toml to prefgrasp_core/data/registry.toml"
    )


def test_packaged_registry_is_used_without_a_source_tree(monkeypatch, tmp_path):
    from prefgrasp_core import known_plugins

    monkeypatch.delenv("PREFGRASP_REGISTRY", raising=False)
    monkeypatch.setattr(known_plugins, "SOURCE_REGISTRY", tmp_path / "absent.toml")
    assert known_plugins.registry_path() == PACKAGED_REGISTRY
    assert [p.distribution for p in known_plugins.load_known_plugins()] == [
        p.distribution for p in known_plugins._load(str(ROOT / "registry.toml"))
    ]


def test_unknown_conformance_name_is_refused():
    with pytest.raises(PrefGraspError, match="does not exist"):
        resolve_conformance_class("TaskCheks")


def test_packaged_registry_is_package_data():
    import tomllib

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    package_data = data["tool"]["setuptools"]["package-data"]["prefgrasp_core"]
    assert PACKAGED_REGISTRY.relative_to(ROOT / "prefgrasp_core").as_posix() in package_data
