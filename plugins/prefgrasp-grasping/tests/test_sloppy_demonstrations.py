"""Sloppy demonstrations (``task.demo_offset``), demonstrations that lift nothing, and objects without candidates."""

import numpy as np
import pytest
from pydantic import ValidationError

import prefgrasp_grasping.plugin as grasping_plugin
import prefgrasp_sim_mujoco.plugin as mujoco_plugin
from grasping_test_helpers import make_task
from prefgrasp_candidates_antipodal.generator import AntipodalCandidates
from prefgrasp_core.errors import InvalidData, NoCandidates
from prefgrasp_core.experiment import run_experiment
from prefgrasp_core.interfaces import Rollout
from prefgrasp_core.runs.events import read_events
from prefgrasp_grasping.task import GraspingConfig
from prefgrasp_scene.grasp import GRASP_TYPES
from prefgrasp_scene.objects import ObjectLibrary, box

OFFSET = {"pinch": (0.0, 0.02, 0.0), "power": (-0.01, 0.0, 0.02)}


def test_offsets_shift_the_demonstrations_positions_only(task):
    sloppy = make_task(demo_offset=OFFSET)
    for k, gtype in enumerate(GRASP_TYPES):
        off = np.asarray(OFFSET.get(gtype, (0.0, 0.0, 0.0)))
        for (c0, l0, w0), (c1, l1, w1) in zip(task.demonstrations(k), sloppy.demonstrations(k), strict=True):
            assert c0.key == c1.key
            np.testing.assert_array_equal(l0.s, l1.s)  # the local contexts stay what the planners aim at
            np.testing.assert_allclose(w1[0:3] - w0[0:3], off, atol=1e-15)
            np.testing.assert_allclose(w1[3:6] - w0[3:6], off, atol=1e-15)
            np.testing.assert_array_equal(w1[6:], w0[6:])
        if gtype not in OFFSET:  # no offset: bit for bit the default demonstrations
            assert all(np.array_equal(a[2], b[2]) for a, b in zip(task.demonstrations(k), sloppy.demonstrations(k)))


@pytest.mark.parametrize(
    "offset, field",
    [
        ({"pinch": (0.0, 0.0, 2.5)}, "metres"),
        ({"wrap": (0.0, 0.0, 0.01)}, "demo_offset"),
        ({"power": (0.0, 0.01)}, "power"),
    ],
)
def test_bad_offsets_are_refused(offset, field):
    with pytest.raises(ValidationError, match=field):
        GraspingConfig(demo_offset=offset)


def _demo(task, k, name, success, valid=True):
    ctx = task.context_for(task.library.get(name))
    local = task.candidates(ctx, k, 1, np.random.default_rng(0))[0]
    return Rollout(0, k, ctx, local, np.zeros(10), np.zeros(3), valid=valid, phase="init", success=success)


def test_demonstrations_that_lift_nothing_on_an_object_are_refused(task):
    ok = [_demo(task, 0, "small_box", s) for s in (False, True)] + [_demo(task, 1, "can", True)]
    task.check_demonstrations(ok)
    bad = ok + [_demo(task, 0, "small_cylinder", False), _demo(task, 0, "small_cylinder", False, valid=False)]
    with pytest.raises(InvalidData, match=r"'small_cylinder' \(pinch, 0 of 2\)") as info:
        task.check_demonstrations(bad)
    assert "small_box" not in str(info.value) and "demo_offset" in str(info.value)


def _run(tmp_path, prefgrasp_use_registry, *overrides, plugins=(grasping_plugin, mujoco_plugin)):
    prefgrasp_use_registry(*plugins)
    cfg = {
        "name": "t",
        "rollouts": 2,
        "candidates_per_option": 2,
        "task": {"type": "grasping"},
        "init": {"type": "demonstrations"},
        "schedule": {"policy_update_every": 12, "model_update_every": 36},
        "evaluation": {"every": 2, "contexts": 2},
    }
    return run_experiment(cfg, out=tmp_path / "run", overrides=list(overrides), progress=False)


@pytest.mark.slow
def test_a_run_whose_demonstrations_lift_nothing_stops_before_learning(tmp_path, prefgrasp_use_registry):
    # 8 cm above where the scripted pinches aim: the fingers close over the small objects
    with pytest.raises(InvalidData, match=r"'small_box' \(pinch, 0 of 6\).*'small_cylinder' \(pinch, 0 of 6\)"):
        _run(tmp_path, prefgrasp_use_registry, "task.demo_offset.pinch=[0.0, 0.0, 0.08]")
    events = read_events(tmp_path / "run" / "events.jsonl")
    assert len([e for e in events if e["type"] == "rollout"]) == 36  # the demonstrations, executed once
    assert not [e for e in events if e["type"] in ("model_update", "policy_update", "evaluation")]
    assert not [e for e in events if e["type"] == "query"]  # nobody was asked about refused demonstrations


THIN = box("coin_box", "pinch", (0.05, 0.05, 0.008), 0.02)  # 8 mm: below the fingertips' table clearance


def _with_thin_object(task):
    """A fresh task (the shared one stays unchanged) presenting the small box and the thin object."""
    fresh = type(task)(GraspingConfig(objects=["small_box"]), simulator=task.simulator)
    fresh.library = ObjectLibrary([*(task.library.get(n) for n in task.library.names), THIN])
    fresh.objects = [fresh.library.get("small_box"), THIN]
    return fresh


def test_antipodal_finds_nothing_on_a_thin_object_and_the_planner_refuses_it(task):
    from prefgrasp_core.learner.planning import Planner

    thin = _with_thin_object(task)
    generator = AntipodalCandidates()
    ctx = thin.context_for(THIN)
    for k in range(3):
        with pytest.raises(NoCandidates, match="coin_box"):
            generator.generate(thin, ctx, k, 3, np.random.default_rng(0))

    class Log:
        events: list = []

        def append(self, type, **fields):
            self.events.append((type, fields))

    log = Log()
    planner = Planner(thin, [0, 1, 2], generator, None, 3, None, {}, None, {}, log)
    with pytest.raises(NoCandidates, match=r"any option .* at 'coin_box'.*leave 'coin_box' out"):
        planner.check_contexts(thin.global_contexts(), np.random.default_rng(0))
    assert [(f["context"], f["option"]) for t, f in log.events if t == "no_candidates"] == [
        ("coin_box", 0),
        ("coin_box", 1),
        ("coin_box", 2),
    ]
