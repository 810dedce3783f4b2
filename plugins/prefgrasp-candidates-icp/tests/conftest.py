"""Shared fixtures: the grasping task (no simulator) and a synthetic power contact database."""

import pytest

from icp_fixtures import POS, YAW, side_grasp
from prefgrasp_scene.contact_db import ContactDatabase

pytest.importorskip("prefgrasp_grasping")
from prefgrasp_grasping.task import GraspingConfig, GraspingTask


@pytest.fixture(scope="session")
def task():
    return GraspingTask(GraspingConfig(include_extras=False), simulator=object())


@pytest.fixture(scope="session")
def moved_task():
    return GraspingTask(GraspingConfig(include_extras=False, object_pos=POS, object_yaw=YAW), simulator=object())


@pytest.fixture(scope="session")
def power_db(task):
    db = ContactDatabase("power")
    can, bottle = task.library.get("can"), task.library.get("bottle")
    db.add(can, side_grasp(can, 0.06))
    db.add(can, side_grasp(can, 0.08, 0.7))
    db.add(bottle, side_grasp(bottle, 0.07))
    return db
