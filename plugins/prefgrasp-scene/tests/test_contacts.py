"""Backend-neutral contacts: object-frame conversion, thinning, finger contacts, JSON records, outer-surface clouds."""

import numpy as np
import pytest

from prefgrasp_core.errors import InvalidData
from prefgrasp_scene.contacts import (
    CONTACT_KEYS,
    GraspContacts,
    compact_contacts,
    contacts_from_trajectory,
    to_object_frame,
)
from prefgrasp_scene.hand import default_hand
from prefgrasp_scene.objects import ObjectSpec, cylinder
from prefgrasp_scene.shapes import Shape, quat_from_axis_angle, quat_to_matrix


def test_object_frame_inverts_the_object_pose():
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    t = np.array([0.1, -0.2, 0.05])
    p_obj, n_obj = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    n_obj /= np.linalg.norm(n_obj, axis=1, keepdims=True)
    R = quat_to_matrix(q)
    c = to_object_frame(["palm"] * 5, p_obj @ R.T + t, n_obj @ R.T, t, q)
    assert np.allclose(c.points, p_obj, atol=1e-12) and np.allclose(c.normals, n_obj, atol=1e-12)


def test_yaw_closed_form():
    """An object turned by +90 deg about z at (1, 0, 0): the world point (1, 1, 0) is its +x direction."""
    c = to_object_frame(
        ["index_distal"],
        [[1.0, 1.0, 0.0]],
        [[0.0, 1.0, 0.0]],
        [1.0, 0.0, 0.0],
        quat_from_axis_angle([0, 0, 1], np.pi / 2),
    )
    assert np.allclose(c.points, [[1.0, 0.0, 0.0]]) and np.allclose(c.normals, [[1.0, 0.0, 0.0]])


def test_compact_keeps_the_spread_of_each_link_and_the_budget():
    pts = np.column_stack([np.linspace(0, 0.09, 10), np.zeros(10), np.zeros(10)])
    links = np.array([3] * 10)
    normals = np.tile([0.0, 0.0, 1.0], (10, 1))
    kl, kp, _ = compact_contacts(links, pts, normals, per_link=3)
    assert len(kp) == 3 and set(kp[:, 0].round(3)) == {0.0, 0.09, 0.04}  # ends first, then the middle
    links2 = np.array([0, 1, 2, 3] * 3)
    kl2, _, _ = compact_contacts(
        links2, np.random.default_rng(1).normal(size=(12, 3)), np.tile([1.0, 0, 0], (12, 1)), per_link=3, max_points=6
    )
    assert len(kl2) == 6 and sorted(np.bincount(kl2)) == [1, 1, 2, 2]  # round robin over the links
    empty = compact_contacts(np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3)))
    assert [len(x) for x in empty] == [0, 0, 0]


def test_finger_contact_prefers_the_distal_phalanx_and_falls_back():
    c = GraspContacts(
        ("thumb_proximal", "thumb_distal", "thumb_distal", "index_middle", "palm"),
        np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [0, 5, 0], [9, 9, 9]], float) * 0.01,
        np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, 2], [1, 0, 0]], float),
    )
    thumb = c.finger_contact("thumb")
    assert thumb.link == "thumb_distal" and np.allclose(thumb.point, [0.02, 0, 0])
    assert np.allclose(thumb.normal, [2**-0.5, 2**-0.5, 0])
    assert c.finger_contact("index").link == "index_middle" and np.allclose(c.finger_contact("index").normal, [0, 0, 1])
    assert c.finger_contact("little") is None
    assert c.finger_mask().tolist() == [True, True, True, True, False]
    with pytest.raises(InvalidData):
        c.finger_contact("toe")


def test_json_record_round_trips_and_is_plain():
    import json

    c = GraspContacts(
        ("thumb_distal", "index_distal"),
        np.array([[0.012345678, 0, 0.02], [-0.01, 0, 0.02]]),
        np.array([[1.0, 0, 0], [-1.0, 0, 0]]),
    )
    rec = json.loads(json.dumps(c.to_json()))
    back = GraspContacts.from_json(rec)
    assert back.links == c.links and np.allclose(back.points, c.points, atol=1e-5)
    assert rec["thumb"]["link"] == "thumb_distal" and rec["index"]["normal"] == [-1.0, 0.0, 0.0]
    with pytest.raises(InvalidData, match="frame"):
        GraspContacts.from_json({"links": []})


def test_contacts_refuse_bad_input():
    with pytest.raises(InvalidData, match="one of each"):
        GraspContacts(("palm",), np.zeros((2, 3)), np.ones((2, 3)))
    with pytest.raises(InvalidData, match="NaN"):
        GraspContacts(("palm",), [[np.nan, 0, 0]], [[1, 0, 0]])
    with pytest.raises(InvalidData, match="direction"):
        GraspContacts(("palm",), [[0, 0, 0]], [[0, 0, 0]])


def test_trajectory_without_contacts_gives_none_and_bad_indices_are_refused():
    names = default_hand().link_names
    pose = {"object_pos_grasp": np.zeros(3), "object_quat_grasp": np.array([1.0, 0, 0, 0])}
    assert contacts_from_trajectory(pose, names) is None
    traj = {
        **pose,
        CONTACT_KEYS[0]: np.array([16]),
        CONTACT_KEYS[1]: np.zeros((1, 3)),
        CONTACT_KEYS[2]: np.array([[0, 0, 1.0]]),
    }
    with pytest.raises(InvalidData, match="16 links"):
        contacts_from_trajectory(traj, names)
    traj[CONTACT_KEYS[0]] = np.array([15])
    assert contacts_from_trajectory(traj, names).links == ("little_distal",)


def test_outer_surface_samples_skip_faces_shared_by_pieces():
    """Two stacked cylinders share the disc at z = 0.05: no outer-surface sample lies inside that disc."""
    two = ObjectSpec(
        "stack",
        "power",
        (Shape("cylinder", (0.03, 0.025), pos=(0, 0, 0.025)), Shape("cylinder", (0.03, 0.025), pos=(0, 0, 0.075))),
        0.2,
    )
    pts, normals = two.sample_outer_surface(3000, np.random.default_rng(0))
    r = np.hypot(pts[:, 0], pts[:, 1])
    assert pts.shape == normals.shape == (3000, 3)
    assert not np.any(np.isclose(pts[:, 2], 0.05, atol=1e-9) & (r < 0.029))
    inner = two.sample_surface(3000, np.random.default_rng(0))[0]
    assert np.any(np.isclose(inner[:, 2], 0.05, atol=1e-9))  # the plain piece samples do contain the shared discs
    side = r > 0.0295
    assert np.allclose(np.abs(normals[~side, 2]), 1.0) and np.mean(side) == pytest.approx(
        0.1 / (0.1 + 0.03), abs=0.05
    )  # by area: side 2 pi r h, caps 2 pi r^2
    one = cylinder("c", "power", 0.03, 0.1, 0.2)
    a = one.sample_outer_surface(50, np.random.default_rng(4))[0]
    b = one.sample_outer_surface(50, np.random.default_rng(4))[0]
    assert np.array_equal(a, b)
