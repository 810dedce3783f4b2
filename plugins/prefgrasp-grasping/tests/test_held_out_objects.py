"""Held-out objects (``evaluation_objects``, ``evaluate_presented = false``) and the shape families they come from."""

import numpy as np
import pytest

from prefgrasp_core.errors import ConfigError
from prefgrasp_grasping.task import GraspingTask
from prefgrasp_scene.families import FAMILIES, MEMBERS, family_members, members_of
from prefgrasp_scene.objects import default_library


def test_every_family_has_its_members_in_the_library_with_one_grasp_type_each():
    lib = default_library()
    assert len(family_members()) == len(FAMILIES) * MEMBERS
    for family in FAMILIES:
        members = members_of(family)
        assert [o.name for o in members] == [f"{family}_{i}" for i in range(MEMBERS)]
        assert len({o.grasp_type for o in members}) == 1
        assert all(o.name in lib and 0.02 <= o.mass <= 0.6 for o in members)
        assert len({tuple(np.round(o.extents, 6)) for o in members}) == MEMBERS  # all of different dimensions


def test_family_members_stay_out_of_the_familiar_objects():
    assert not {o.name for o in family_members()} & {o.name for o in default_library().familiar()}


def test_evaluations_present_only_the_test_objects():
    task = GraspingTask(
        {
            "objects": ["can_power_0", "rod_wrap_0"],
            "evaluation_objects": ["can_power_6", "rod_wrap_7"],
            "evaluate_presented": False,
        }
    )
    rng = np.random.default_rng(0)
    assert {c.key for c in task.evaluation_contexts(8, rng)} == {"can_power_6", "rod_wrap_7"}
    assert [c.key for c in task.global_contexts()] == ["can_power_0", "rod_wrap_0", "can_power_6", "rod_wrap_7"]
    assert {task.sample_global_context(rng).key for _ in range(30)} == {"can_power_0", "rod_wrap_0"}
    assert task.correct_options(task.global_contexts()[3]) == {2}


def test_by_default_evaluations_present_the_learning_objects_as_well():
    task = GraspingTask({"objects": ["can", "rod"], "evaluation_objects": ["bar"]})
    assert {c.key for c in task.evaluation_contexts(6, np.random.default_rng(0))} == {"can", "rod", "bar"}


def test_a_held_out_object_that_is_also_learnt_on_is_refused_by_name():
    with pytest.raises(ConfigError, match="can_power_0.*twice"):
        GraspingTask({"objects": ["can_power_0"], "evaluation_objects": ["can_power_0"]})


def test_evaluating_only_held_out_objects_needs_some():
    with pytest.raises(ConfigError, match="evaluation_objects"):
        GraspingTask({"objects": ["can"], "evaluate_presented": False})


def test_an_unknown_held_out_object_is_refused_with_the_nearest_names():
    with pytest.raises(ConfigError, match="can_power_1"):
        GraspingTask({"objects": ["can"], "evaluation_objects": ["can_power_l"]})
