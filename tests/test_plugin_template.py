"""examples/plugin_template installs offline, is found through its entry point, passes its checks and its tests."""

import importlib.util
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

TEMPLATE = Path(__file__).resolve().parents[1] / "examples" / "plugin_template"

FIND_AND_CHECK = textwrap.dedent("""
    from prefgrasp_core.cli import main
    from prefgrasp_core.plugins import get_plugin_manager, get_registry

    entry = get_registry()["query_schemes"].get("worst")
    assert (entry.distribution, entry.version) == ("prefgrasp-worst-scheme", "0.1.0"), entry
    assert get_plugin_manager().distributions["worst-scheme"][0] == "prefgrasp-worst-scheme"
    assert get_registry()["tasks"].names() == [], "PREFGRASP_LOAD_PLUGINS must keep other plugins out"
    raise SystemExit(main(["check", "worst-scheme"]))
""")


def _run(args, cwd, env):
    proc = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"{' '.join(map(str, args))} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def test_template_installs_and_works(tmp_path):
    if importlib.util.find_spec("pip") is None:
        pytest.skip("pip is not available in this environment")
    source, target = tmp_path / "template", tmp_path / "site"
    shutil.copytree(TEMPLATE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    env = {**os.environ, "PIP_NO_INDEX": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(source),
        ],
        tmp_path,
        env,
    )
    assert (target / "prefgrasp_worst_scheme" / "plugin.py").exists()

    env = {
        **env,
        "PYTHONPATH": os.pathsep.join([str(target), env.get("PYTHONPATH", "")]).rstrip(os.pathsep),
        "PREFGRASP_LOAD_PLUGINS": "worst-scheme",
    }
    shutil.rmtree(source / "src")  # from here on the plugin can only come from the installed copy
    out = _run([sys.executable, "-c", FIND_AND_CHECK], source, env)
    assert "query_schemes:worst" in out and "passed   test_partner_is_a_candidate" in out and "failed" not in out
    out = _run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"], source, env)
    assert "7 passed" in out and "failed" not in out  # the template runs the new question check unchanged
