"""Contact points reported at the end of closing: on the touching links' surfaces and on the object's."""

import numpy as np
import pytest
from prefgrasp_core.testing.grasps import grasp, side_omega, top_omega

from prefgrasp_core.errors import InvalidRollout
from prefgrasp_core.scene.contacts import CONTACT_KEYS, MAX_PER_LINK, MAX_POINTS, contacts_from_trajectory
from prefgrasp_core.scene.grasp import GraspSetup, Timings
from prefgrasp_core.scene.shapes import quat_to_matrix


def _capsule_distance(point, pose, shape):
    """Distance of a world point to the axis segment of a capsule owned by a body at ``pose`` (pos 3, quat 4)."""
    R, t = quat_to_matrix(pose[3:]), pose[:3]
    centre = R @ np.asarray(shape.pos) + t
    axis = R @ quat_to_matrix(shape.quat)[:, 2]
    h = shape.size[1]
    s = np.clip(np.dot(point - centre, axis), -h, h)
    return float(np.linalg.norm(point - (centre + s * axis)))


def test_pinch_contacts_lie_on_both_fingertips_and_the_box(sim, library):
    box = library.get("small_box")
    s, lifted, traj = grasp(sim, box, "pinch", top_omega(box))
    assert lifted and all(k in traj for k in CONTACT_KEYS)
    names = [sim.hand.link_names[i] for i in traj["contact_links_grasp"]]
    assert set(names) == {"thumb_distal", "index_distal"}
    # against the fingertip capsules, posed as recorded at the end of the squeeze
    rec = sim.execute(GraspSetup(box, "pinch"), top_omega(box), record=True)
    frame = int(round(Timings().phase_ends()["squeeze"] / sim.config.timestep)) // sim.config.record_every
    bodies = rec.frames["bodies"]
    for name, p in zip(names, rec["contact_points_grasp"]):
        shape = sim.hand.link(name).shapes[0]
        d = _capsule_distance(p, rec.frames["poses"][frame, bodies.index(name)], shape)
        assert shape.size[0] - 0.002 < d < shape.size[0] + 0.0005, (name, d)
    # on the box's side faces, normals out of them (box: half-width 17.5 mm, 40 mm tall, in its own frame)
    c = contacts_from_trajectory(traj, sim.hand.link_names)
    assert np.allclose(np.abs(c.points[:, 0]), 0.0175, atol=0.002) and np.all(np.abs(c.points[:, 1]) < 0.0175)
    assert np.all((c.points[:, 2] > 0) & (c.points[:, 2] < 0.04))
    assert np.allclose(c.normals[:, 0], np.sign(c.points[:, 0]), atol=0.02)
    thumb = c.finger_contact("thumb")
    assert thumb.point[0] < 0 < c.finger_contact("index").point[0]  # thumb on the -x face (top_omega's layout)


def test_power_contacts_are_on_the_bottle_with_outward_normals(sim, library):
    bottle = library.get("bottle")
    _, lifted, traj = grasp(sim, bottle, "power", side_omega(bottle))
    c = contacts_from_trajectory(traj, sim.hand.link_names)
    assert lifted and len(c) >= 4
    side = c.points[:, 2] < 0.13  # the cylindrical part (radius 33 mm)
    r = np.hypot(c.points[side, 0], c.points[side, 1])
    assert np.allclose(r, 0.033, atol=0.002)
    radial = c.points[side, :2] / r[:, None]
    assert np.all(np.einsum("ij,ij->i", c.normals[side, :2], radial) > 0.95)
    counts = np.bincount(traj["contact_links_grasp"])
    assert counts.max() <= MAX_PER_LINK and len(c) <= MAX_POINTS
    assert set(c.links) == {sim.hand.link_names[i] for i in np.unique(traj["contact_links_grasp"])}


def test_no_contacts_reported_when_the_hand_misses(sim, library):
    bottle = library.get("bottle")
    _, lifted, traj = grasp(sim, bottle, "power", side_omega(bottle, shift=(-0.1, 0.0, 0.0)))
    assert not lifted and traj["contact_points_grasp"].shape == (0, 3) and traj["contact_links_grasp"].size == 0
    assert len(contacts_from_trajectory(traj, sim.hand.link_names)) == 0


def test_a_start_inside_the_object_is_refused(sim, library):
    bottle = library.get("bottle")
    w = side_omega(bottle)
    w[0:3] = [0.0, 0.0, 0.1]  # pre-grasp palm centre on the bottle's axis
    with pytest.raises(InvalidRollout, match="inside the object"):
        sim.execute(GraspSetup(bottle, "power"), w)
