"""URDFs are checked before PyBullet sees them: each problem is named instead of "Cannot load URDF file"."""

import os

import pytest

from prefgrasp_core.errors import BackendError
from prefgrasp_scene.urdf import hand_urdf, object_urdf
from prefgrasp_sim_pybullet.backend import validate_urdf


def _write(tmp_path, text, name="x.urdf"):
    path = os.path.join(tmp_path, name)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return path


def test_the_scene_urdfs_pass(tmp_path, library):
    validate_urdf(_write(tmp_path, hand_urdf()))
    validate_urdf(_write(tmp_path, object_urdf(library.get("bottle"), str(tmp_path)), "bottle.urdf"))


@pytest.mark.parametrize(
    "edit,match",
    [
        (lambda t: t.replace("</robot>", ""), "well-formed"),
        (lambda t: t.replace('<mass value="', '<mass value="-'), "positive"),
        (lambda t: t.replace('<mass value="', '<mass value="nan '), "not finite"),
        (lambda t: t.replace('rpy="0 0 0"', 'rpy="0 zero 0"', 1), "not a number"),
        (lambda t: t.replace('<parent link="palm"/>', '<parent link="wrist"/>', 1), "does not connect"),
    ],
)
def test_broken_hand_urdf_named(tmp_path, edit, match):
    with pytest.raises(BackendError, match=match):
        validate_urdf(_write(tmp_path, edit(hand_urdf())))


def test_missing_mesh_file_named(tmp_path, library):
    path = _write(tmp_path, object_urdf(library.get("bottle"), str(tmp_path)), "bottle.urdf")
    os.remove(os.path.join(tmp_path, "bottle_0.obj"))
    with pytest.raises(BackendError, match="bottle_0.obj"):
        validate_urdf(path)


def test_missing_file_and_wrong_root(tmp_path):
    with pytest.raises(BackendError, match="does not exist"):
        validate_urdf(os.path.join(tmp_path, "none.urdf"))
    with pytest.raises(BackendError, match="root element"):
        validate_urdf(_write(tmp_path, "<sdf><link name='a'/></sdf>"))
