import tomllib
from importlib import metadata
from pathlib import Path

import pytest

from prefgrasp_core import hookimpl
from prefgrasp_core.errors import DependencyNotInstalled, PluginNotFound, PluginNotInstalled, PrefGraspError
from prefgrasp_core.known_plugins import load_known_plugins
from prefgrasp_core.plugins import PluginManager
from prefgrasp_core.testing import isolated_registry

ROOT = Path(__file__).resolve().parents[1]


class _Plugin:
    @hookimpl
    def prefgrasp_register_oracles(register):
        register("always-first", "prefgrasp_core.components.oracles:SyntheticOracle", summary="test")

    @hookimpl
    def prefgrasp_register_tasks(register):
        register(
            "needs-missing",
            "no_such_module:Thing",
            requires=["definitely-not-installed-dist>=1"],
            install_hint="pip install definitely-not-installed-dist",
        )


def test_builtins_registered_through_hooks(prefgrasp_registry):
    assert "gp-preference" in prefgrasp_registry["reward_models"]
    assert "creps" in prefgrasp_registry["lower_policies"]
    assert prefgrasp_registry["tasks"].names() == []  # the core suite loads no installed plugin


def test_unknown_name_lists_installed_and_suggests(prefgrasp_registry):
    with pytest.raises(PluginNotFound) as exc:
        prefgrasp_registry["reward_models"].get("gp-preferance")
    msg = str(exc.value)
    assert "gp-preference" in msg and "Did you mean 'gp-preference'" in msg and "gp-regression" in msg


def test_known_but_uninstalled_plugin_says_how_to_install(prefgrasp_registry):
    with pytest.raises(PluginNotInstalled) as exc:
        prefgrasp_registry["tasks"].get("ballthrow")
    assert isinstance(exc.value, DependencyNotInstalled) and isinstance(exc.value, PluginNotFound)
    assert "pip install plugins/prefgrasp-ballthrow" in str(exc.value)


def test_uninstalled_backend_from_an_experiment_config(prefgrasp_use_registry, tmp_path):
    """A config naming a backend whose plugin is known but not installed fails before anything runs."""
    from prefgrasp_core.experiment import run_experiment

    prefgrasp_use_registry()
    cfg = {"name": "x", "rollouts": 1, "task": {"type": "grasping", "simulator": {"type": "sapien"}}}
    hint = "pip install plugins/prefgrasp-scene plugins/prefgrasp-grasping"
    with pytest.raises(DependencyNotInstalled, match=f"task.type: .*{hint}"):
        run_experiment(cfg, out=tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "events.jsonl").exists()


def test_plugins_command_reports_missing_dependencies_with_the_pip_command(prefgrasp_use_registry, capsys):
    from prefgrasp_core.cli import main

    prefgrasp_use_registry(_Plugin)
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if "needs-missing" in line and "(in-process)" in line)
    assert "missing dependency" in row
    assert (
        "tasks/needs-missing: task 'needs-missing' (from (in-process)) needs 'definitely-not-installed-dist>=1'" in out
    )
    assert "Install it with: pip install definitely-not-installed-dist" in out
    assert "always-first" in out and "ok" in next(line for line in out.splitlines() if "always-first" in line)


def test_missing_dependency_gives_pip_command(prefgrasp_plugin_registry):
    reg = prefgrasp_plugin_registry(_Plugin)
    entry = reg["tasks"].get("needs-missing")
    with pytest.raises(DependencyNotInstalled) as exc:
        entry.load()
    assert "pip install definitely-not-installed-dist" in str(exc.value)


def test_lazy_registration_imports_nothing(prefgrasp_plugin_registry):
    reg = prefgrasp_plugin_registry(_Plugin)
    assert "always-first" in reg["oracles"]  # registered although nothing was imported for it
    assert reg["oracles"].get("always-first").distribution == "(in-process)"


def test_duplicate_names_are_an_error():
    class Twice:
        @hookimpl
        def prefgrasp_register_oracles(register):
            register("synthetic", "x:y")

    with pytest.raises(PrefGraspError, match="registered twice"):
        isolated_registry([Twice])


def test_misspelled_hook_fails_loudly():
    class Typo:
        @hookimpl
        def prefgrasp_register_oracle(register):  # missing "s"
            pass

    with pytest.raises(Exception, match="prefgrasp_register_oracle"):
        PluginManager(load_entrypoints=False, extra_plugins=[Typo])


def test_allow_list_empty_loads_no_entry_point(monkeypatch):
    monkeypatch.setenv("PREFGRASP_LOAD_PLUGINS", "")
    reg = PluginManager().build_registry()
    assert reg["tasks"].names() == []


def test_deny_list(monkeypatch):
    monkeypatch.setenv("PREFGRASP_DISABLE_PLUGINS", "ballthrow")
    reg = PluginManager().build_registry()
    assert "ballthrow" not in reg["tasks"]


def test_registry_toml_matches_installed_entry_points():
    """Every first-party plugin in registry.toml that is installed exposes the entry point and components it lists."""
    data = tomllib.loads((ROOT / "registry.toml").read_text())
    known = load_known_plugins()
    assert len(known) == len(data["plugin"]) and known
    eps = {ep.name: ep for ep in metadata.entry_points(group="prefgrasp")}
    installed = [p for p in known if p.entry_point in eps]
    assert installed, "no first-party plugin is installed; install them as the README says"
    for p in known:
        if p.path:
            assert (ROOT / p.path / "pyproject.toml").exists(), p.path
    for p in installed:
        ep = eps[p.entry_point]
        assert ep.dist.name == p.distribution
        reg = PluginManager(load_entrypoints=False, extra_plugins=[ep.load()]).build_registry()
        for kind, names in p.provides.items():
            in_process = sorted(e.name for e in reg[kind].entries() if e.distribution == "(in-process)")
            assert sorted(names) == in_process, kind
    # and every installed prefgrasp entry point is indexed
    assert set(eps) <= {p.entry_point for p in known}


def test_install_hints_bring_the_first_party_libraries_a_plugin_depends_on():
    """`pip install plugins/X` fails where X depends on a first-party library that no index has (the grasp scene):
    the hint must install it in the same call."""
    import re
    import tomllib

    from prefgrasp_core.known_plugins import SOURCE_REGISTRY, load_known_plugins

    root = SOURCE_REGISTRY.parent
    libraries = {p.parent.name: f"plugins/{p.parent.name}" for p in (root / "plugins").glob("*/pyproject.toml")}
    for plugin in load_known_plugins():
        if not plugin.path:
            continue
        deps = tomllib.loads((root / plugin.path / "pyproject.toml").read_text())["project"]["dependencies"]
        names = {re.match(r"[A-Za-z0-9._-]+", d).group(0) for d in deps}
        needed = sorted(libraries[n] for n in names if n in libraries)
        assert sorted(plugin.needs) == needed, plugin.distribution
        assert plugin.install == "pip install " + " ".join([*needed, plugin.path])
