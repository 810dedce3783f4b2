"""Grasping one's own objects: the shipped example (examples/own_objects) through `prefgrasp run` on every backend,
evaluation-only objects, several correct grasp types, and config paths relative to the config file."""

from __future__ import annotations

import csv
import ctypes.util
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from grasping_test_helpers import REGISTRY
from prefgrasp_core.cli import main
from prefgrasp_core.component_spec import resolve_component
from prefgrasp_core.config import load_config, resolve_components
from prefgrasp_core.errors import ConfigError
from prefgrasp_grasping.task import KNOWN_OBJECTS, GraspingTask
from prefgrasp_scene.grasp import GRASP_TYPES

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "own_objects"
OWN = ["cube", "peg", "cup", "canister", "beam", "grip"]


def own_task(**cfg) -> GraspingTask:
    """The example's task (its files, its demonstration objects) on MuJoCo, built from the example's directory."""
    _, raw = load_config(EXAMPLE / "own_objects.toml")
    spec = resolve_component(
        "tasks", {**raw["task"], **cfg}, registry=REGISTRY, path="task", config_dir=raw["config_dir"]
    )
    return GraspingTask(spec.config, REGISTRY)


@pytest.fixture(scope="module")
def task():
    return own_task()


def _read_csv(path: Path) -> list[dict]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_the_example_presents_its_set_and_tests_the_held_out_cup_only_in_evaluations(task):
    assert [o.name for o in task.objects] == OWN and [o.name for o in task.evaluation_objects] == ["big_cup"]
    rng = np.random.default_rng(0)
    learned = {task.sample_global_context(rng).key for _ in range(200)}
    learned |= {c.key for k in range(3) for c in task.initial_contexts(k, 20, rng, [0, 1, 2])}
    assert learned == set(OWN)
    tests = task.evaluation_contexts(14, np.random.default_rng(1))
    assert sorted(c.key for c in tests) == sorted(2 * (OWN + ["big_cup"]))
    assert [c.key for c in task.global_contexts()] == OWN + ["big_cup"]
    assert task.object_for(tests[0]).source == "user"


def test_several_grasp_types_are_correct_for_one_object(task):
    ctx = task.context_for(task.library.get("canister"))
    assert task.correct_options(ctx) == {GRASP_TYPES.index("power"), GRASP_TYPES.index("medium_wrap")}
    assert task.correct_options(task.context_for(task.library.get("cup"))) == {GRASP_TYPES.index("power")}


def test_the_non_convex_cup_is_decomposed_and_the_urdf_grip_takes_its_collision_mesh(task):
    cup, grip = task.library.get("cup"), task.library.get("grip")
    assert len(cup.shapes) > 2 and cup.category == "mesh"
    assert (
        grip.category == "urdf" and grip.mass == 0.15 and grip.extents == pytest.approx([0.032, 0.032, 0.16], abs=1e-3)
    )


def test_the_known_objects_stay_the_default_unless_object_sets_are_given():
    plain = GraspingTask({"include_extras": False}, REGISTRY)
    assert [o.name for o in plain.objects] == KNOWN_OBJECTS
    mixed = own_task(objects=["can"])
    assert [o.name for o in mixed.objects] == ["can", *OWN]


def test_names_given_twice_are_refused_by_the_config(tmp_path):
    with pytest.raises(ConfigError, match=r"'cup' is given twice: in objects/objects.toml \[cup\] and in "):
        own_task(
            evaluation_objects=[
                {"name": "cup", "mesh": str(EXAMPLE / "objects/cup.obj"), "grasp_type": "power", "mass": 0.2}
            ]
        )
    with pytest.raises(ConfigError, match=r"'can' is given twice"):
        GraspingTask({"objects": ["can", "can"]}, REGISTRY)


def test_relative_paths_follow_the_config_file_wherever_it_is_run_from(tmp_path, monkeypatch):
    home = tmp_path / "project"
    shutil.copytree(EXAMPLE, home)
    monkeypatch.chdir(tmp_path)  # not the config's directory
    cfg, raw = load_config(home / "own_objects.toml")
    assert raw["config_dir"] == str(home.resolve())
    task_config = resolve_components(cfg, REGISTRY)["task"][1]
    assert task_config.object_sets[0].objects[0].mesh == str((home / "objects" / "cube.obj").resolve())
    assert task_config.evaluation_objects[0].mesh == str((home / "objects" / "cup.obj").resolve())


@pytest.mark.parametrize(
    "backend",
    ["mujoco", pytest.param("pybullet", marks=pytest.mark.slow), pytest.param("sapien", marks=pytest.mark.slow)],
)
def test_the_example_runs_through_prefgrasp_run_with_two_workers(tmp_path, backend, monkeypatch):
    monkeypatch.setenv("PREFGRASP_CACHE_DIR", os.environ.get("PREFGRASP_CACHE_DIR", str(tmp_path / "cache")))
    out = tmp_path / "run"
    overrides = ["rollouts=2", "evaluation.every=2", f"task.simulator.type={backend}", "workers=2", "trials=2"]
    argv = ["run", str(EXAMPLE / "own_objects.toml"), "--out", str(out), "--quiet"]
    assert main(argv + [x for o in overrides for x in ("--set", o)]) == 0
    for trial in (0, 1):
        trial_dir = out / "variants" / "default" / f"trial-{trial}"
        events = [json.loads(line) for line in (trial_dir / "events.jsonl").read_text().splitlines() if line.strip()]
        demos = [e for e in events if e["type"] == "rollout" and e["phase"] == "init"]
        lifted: dict[str, list[bool]] = {}
        for e in demos:
            lifted.setdefault(e["context"], []).append(bool(e["success"]))
        assert sorted(lifted) == sorted(OWN) and all(all(v) for v in lifted.values()), lifted
        rows = _read_csv(trial_dir / "metrics_per_context.csv")
        assert {r["context"] for r in rows} == set(OWN) | {"big_cup"}
        assert {r["rollouts"] for r in rows} == {"0", "2"}


@pytest.mark.skipif(
    ctypes.util.find_library("OSMesa") is None, reason="libOSMesa not installed (apt-get install libosmesa6)"
)
def test_a_rollout_on_an_own_object_gets_its_picture(task, tmp_path):
    from matplotlib import image

    from prefgrasp_grasping.picture import VIEW_SIZE, render_picture

    power = GRASP_TYPES.index("power")
    context, local, omega = next(d for d in task.demonstrations(power) if d[0].key == "cup")
    rollout = task.execute(0, context, local, power, omega, phase="init")
    path, why = render_picture(task, rollout, tmp_path / "cup.png")
    assert why == "" and path == tmp_path / "cup.png", why  # the cup is in no built-in library
    img = image.imread(path)
    assert img.shape[:2] == (VIEW_SIZE[1], 3 * VIEW_SIZE[0]) and np.std(img[..., :3]) > 0.05
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cup.png"]  # the setup handed over is cleaned up
