"""Renderers: lookup by task name through the web UI's hook (and the plugin switches), the generic fallback, the
JSON conversion of what a renderer returns."""

import json

import numpy as np
import pytest

from prefgrasp_ballthrow.task import BallThrowTask
from prefgrasp_core import hookimpl
from prefgrasp_core.errors import PrefGraspError
from prefgrasp_core.interfaces import GlobalContext, LocalContext, Rollout
from prefgrasp_core.plugins import PluginManager
from prefgrasp_webui.renderers import (
    GenericRenderer,
    check_drawer_name,
    get_renderer,
    registered_renderers,
    to_json_frames,
)


def rollout(task, option=0, goal=4.0, seed=0):
    rng = np.random.default_rng(seed)
    ctx = task._context(goal)
    mean, cov = task.initial_policy(option)
    return task.execute(3, ctx, task.candidates(ctx, option, 1, rng)[0], option, rng.multivariate_normal(mean, cov))


def test_lookup_by_task_name():
    renderer = get_renderer("ballthrow")
    assert type(renderer).__module__ == "prefgrasp_ballthrow.webui" and renderer.drawer == "ballthrow"
    assert registered_renderers()["ballthrow"][1] == "ballthrow"  # registered by the ball-throw plugin
    generic = get_renderer("no-such-task")
    assert type(generic) is GenericRenderer and 'registerDrawer("generic"' in generic.drawer_source()
    with pytest.raises(PrefGraspError):
        check_drawer_name("../app")


@pytest.mark.parametrize(
    "switch, value",
    [("PREFGRASP_DISABLE_PLUGINS", "ballthrow"), ("PREFGRASP_LOAD_PLUGINS", "webui"), ("PREFGRASP_LOAD_PLUGINS", "")],
)
def test_disabling_the_plugin_that_provides_a_renderer_removes_it(monkeypatch, switch, value):
    monkeypatch.setenv(switch, value)
    pm = PluginManager()
    assert "ballthrow" not in registered_renderers(pm)
    assert type(get_renderer("ballthrow", pm)) is GenericRenderer
    monkeypatch.delenv(switch)
    assert get_renderer("ballthrow", PluginManager()).drawer == "ballthrow"


def test_in_process_plugins_register_renderers_and_a_task_name_is_taken_once():
    class Toy:
        drawer, question = "toy", "?"

    class A:
        @hookimpl(optionalhook=True)
        def prefgrasp_webui_register_renderers(self, register):
            register("toy", Toy)

    class B(A):
        pass

    pm = PluginManager(load_entrypoints=False, extra_plugins=[A()])
    assert isinstance(get_renderer("toy", pm), Toy)
    assert isinstance(get_renderer("toy", pm), Toy)  # the hook is added once
    with pytest.raises(PrefGraspError, match="both register a web renderer for task 'toy'"):
        get_renderer("toy", PluginManager(load_entrypoints=False, extra_plugins=[A(), B()]))


def test_scene_and_frames_become_strict_json():
    task = BallThrowTask()
    renderer = get_renderer("ballthrow")
    payload = to_json_frames({"scene": renderer.scene(task), "frames": renderer.rollout(task, rollout(task, seed=5))})
    json.dumps(payload, allow_nan=False)
    assert payload["scene"]["ground"][0] == [round(float(v), 4) for v in np.asarray(renderer.scene(task)["ground"])[0]]
    assert to_json_frames(payload) == payload  # idempotent: renderers may return JSON already


def test_generic_renderer_bars_and_optional_path():
    class Toy:
        name, option_names, outcome_names = "toy", ("a", "b"), ("lift", "slip")

    ctx = GlobalContext(key="mug", features=np.zeros(1))
    base = dict(
        index=0,
        option=1,
        context=ctx,
        local=LocalContext(s=np.zeros(1)),
        omega=np.zeros(2),
        outcome=np.array([0.5, 2.0]),
    )
    out = GenericRenderer().rollout(Toy(), Rollout(**base, frames=np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.5]])))
    assert out["outcome"] == [0.5, 2.0] and out["outcome_names"] == ["lift", "slip"]
    assert out["path"] == [[0.0, 0.0], [1.0, 2.0], [2.0, 0.5]] and out["duration"] > 0
    nopath = GenericRenderer().rollout(Toy(), Rollout(**base, frames={"video": "x"}))
    assert nopath["path"] is None and nopath["duration"] == 0
    caption = GenericRenderer().describe(Toy(), Rollout(**base))
    assert caption[0].startswith("b ") and "context mug" in caption[1] and "slip 2" in caption[2]


def test_to_json_frames_rounds_and_drops_non_finite():
    assert to_json_frames({"a": np.array([1.23456789, np.nan]), "b": np.int64(3), "c": (np.float32(2.5),)}) == {
        "a": [1.2346, None],
        "b": 3,
        "c": [2.5],
    }


def test_the_wheel_ships_every_static_file_the_page_loads():
    """pyproject's package-data patterns cover every file under static/ (three.js and its licence included)."""
    import fnmatch
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    patterns = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    package = root / "src" / "prefgrasp_webui"
    files = [p.relative_to(package).as_posix() for p in (package / "static").rglob("*") if p.is_file()]
    assert {"static/vendor/three/LICENSE", "static/vendor/three/build/three.module.js"} <= set(files)

    def matches(path: str, pattern: str) -> bool:  # setuptools' glob: "*" stays within one directory
        a, b = path.split("/"), pattern.split("/")
        return len(a) == len(b) and all(fnmatch.fnmatchcase(x, y) for x, y in zip(a, b))

    missed = [f for f in files if not any(matches(f, pat) for pat in patterns["prefgrasp_webui"])]
    assert not missed, f"not in the wheel: {missed}"
    version = (package / "static" / "vendor" / "three" / "VERSION").read_text()
    assert "three 0.187.0" in version and "MIT" in version
