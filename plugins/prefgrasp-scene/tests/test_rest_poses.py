"""Stable lying poses from trimesh: which objects lie, along +x, on the table."""

import numpy as np
import pytest

from prefgrasp_core.errors import InvalidData
from prefgrasp_scene.grasp import GraspSetup
from prefgrasp_scene.objects import default_library
from prefgrasp_scene.rest_poses import STANDING, lying_pose, placement, rest_pose
from prefgrasp_scene.shapes import quat_to_matrix


@pytest.fixture(scope="module")
def library():
    return default_library(False)


@pytest.mark.parametrize("name", ["rod", "bar", "can", "bottle", "small_box", "book"])
def test_long_objects_and_boxes_lie_along_x_on_the_table(library, name):
    obj = library.get(name)
    rest = lying_pose(obj)
    assert rest is not None and not rest.standing
    R = quat_to_matrix(rest.quat)
    assert np.allclose(R[:, 2], [1.0, 0.0, 0.0], atol=np.sin(np.deg2rad(6.0)))  # its own axis along the world's x
    pos, quat = placement(rest, (0.03, -0.02, 0.0), 0.4)
    verts = np.asarray(obj.mesh().vertices) @ quat_to_matrix(quat).T + pos
    assert verts[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # resting on the table top
    assert rest.height == pytest.approx(verts[:, 2].max(), abs=1e-9)
    centre = (verts.min(axis=0) + verts.max(axis=0)) / 2
    turned = quat_to_matrix(quat)[:, 2]
    assert np.arctan2(turned[1], turned[0]) == pytest.approx(0.4, abs=0.11)
    assert np.linalg.norm(centre[:2] - [0.03, -0.02]) < 0.01  # the base centre: the bounding box's, up to the yaw


def test_a_ball_has_no_lying_pose(library):
    assert lying_pose(library.get("small_ball")) is None


def test_standing_is_the_identity_and_the_yaw_alone(library):
    assert rest_pose(library.get("rod"), [2.0, 0.0, 0.0, 0.0]) is STANDING
    pos, quat = placement(STANDING, (0.1, 0.0, 0.0), 0.3)
    assert np.array_equal(pos, [0.1, 0.0, 0.0]) and np.allclose(quat, [np.cos(0.15), 0, 0, np.sin(0.15)])


def test_a_setup_normalises_its_orientation_and_refuses_one_that_names_none(library):
    rod = library.get("rod")
    setup = GraspSetup(rod, "pinch", object_yaw=0.3, object_orientation=(2.0, 0.0, 0.0, 0.0))
    assert setup.object_quat().tolist() == [1.0, 0.0, 0.0, 0.0]  # the orientation, not the yaw
    assert np.allclose(GraspSetup(rod, "pinch", object_yaw=0.3).object_quat(), [np.cos(0.15), 0, 0, np.sin(0.15)])
    with pytest.raises(InvalidData, match="object_orientation"):
        GraspSetup(rod, "pinch", object_orientation=(0.0, 0.0, 0.0, 0.0))
