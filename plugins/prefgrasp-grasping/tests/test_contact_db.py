"""Contacts recorded by grasping rollouts and the per-type contact databases they seed (thesis §3.3.1)."""

import json

import numpy as np
import pytest

from grasping_test_helpers import make_task, point_triangle_distance
from prefgrasp_core.errors import InvalidData
from prefgrasp_scene.contact_db import (
    ContactDatabase,
    databases_from_rollouts,
    load_databases,
    save_databases,
    seed_from_demonstrations,
)
from prefgrasp_scene.contacts import MAX_POINTS, GraspContacts
from prefgrasp_scene.grasp import GRASP_TYPES

PINCH, POWER = GRASP_TYPES.index("pinch"), GRASP_TYPES.index("power")


def _surface_distance(obj, points):
    return point_triangle_distance(points, obj.mesh().triangles)


def _check_pinch_contacts(task, rollout):
    obj = task.object_for(rollout.context)
    rec = rollout.info["contacts"]
    c = GraspContacts.from_json(rec)
    assert rollout.success and set(c.links) == {"thumb_distal", "index_distal"}
    assert rec["thumb"]["link"] == "thumb_distal" and rec["index"]["link"] == "index_distal"
    assert np.max(_surface_distance(obj, c.points)) < 0.002
    # the tips oppose each other across the object: the normals point apart, away from each other's tip
    thumb, index = np.array(rec["thumb"]["point"]), np.array(rec["index"]["point"])
    n_thumb, n_index = np.array(rec["thumb"]["normal"]), np.array(rec["index"]["normal"])
    assert np.dot(n_thumb, n_index) < -0.95
    assert np.dot(n_thumb, index - thumb) < 0 < np.dot(n_index, index - thumb)
    return c


def test_successful_pinch_contacts_are_the_tips_on_the_object_surface(task, demo_rollouts):
    for r in demo_rollouts[PINCH]:
        _check_pinch_contacts(task, r)


def test_contacts_are_in_the_object_frame_wherever_it_stands():
    """The same pinch on a box moved and turned on the table: contacts still lie on the box in its own frame."""
    moved = make_task(object_pos=(0.05, -0.04, 0.0), object_yaw=0.6)
    ctx, local, w = moved.demonstrations(PINCH)[0]
    r = moved.execute(0, ctx, local, PINCH, w)
    c = _check_pinch_contacts(moved, r)
    assert ctx.key == "small_box" and np.all(np.abs(c.points[:, :2]) < 0.0175 + 0.002)  # the box's own footprint
    assert np.all(np.max(np.abs(c.normals[:, :2]), axis=1) > 0.99)  # side-face normals, axis-aligned in its frame


def test_every_demonstration_records_compact_contacts_on_the_surface(task, demo_rollouts):
    for k, rollouts in demo_rollouts.items():
        for r in rollouts:
            rec = r.info["contacts"]
            assert len(rec["points"]) <= MAX_POINTS and len(json.dumps(rec)) < 4000
            d = _surface_distance(task.object_for(r.context), np.array(rec["points"]))
            assert np.max(d) < 0.002, (GRASP_TYPES[k], r.context.key, d.max())


@pytest.fixture(scope="module")
def databases(task, demo_rollouts):
    rollouts = [r for k in sorted(demo_rollouts) for r in demo_rollouts[k]]
    return databases_from_rollouts(rollouts, task.object_for)


def test_demonstrations_fill_one_database_per_type(task, databases):
    for gtype, db in databases.items():
        assert db.grasp_type == gtype and len(db) == 12  # every demonstration lifts its object
        assert {e.object for e in db} == {o.name for o in task.library.known(gtype)}


def test_contact_part_is_the_surface_near_the_finger_contacts(task, databases):
    for db in databases.values():
        for e in db:
            obj = task.library.get(e.object)
            fingers = np.flatnonzero(e.contacts.finger_mask())
            d = np.linalg.norm(e.part_points[:, None] - e.contacts.points[fingers][None], axis=2)
            assert len(e.part_points) > 20 and np.all(d.min(axis=1) <= db.radius)
            assert np.array_equal(e.part_contact, fingers[np.argmin(d, axis=1)])  # labelled by the nearest contact
            assert np.max(_surface_distance(obj, e.part_points)) < 1e-6
            assert np.allclose(np.linalg.norm(e.part_normals, axis=1), 1.0)
            cloud = db.object_cloud(obj)[0]
            near = np.linalg.norm(cloud[:, None] - e.contacts.points[fingers][None], axis=2).min(axis=1)
            assert np.sum(near <= db.radius) == len(e.part_points)  # all of the cloud's points in reach, no more
    pinch = databases["pinch"].entries[0]
    assert len(pinch.finger_part("thumb")) > 10 and len(pinch.finger_part("index")) > 10


def test_database_round_trips_through_json_and_npz(tmp_path, databases):
    paths = save_databases(tmp_path, databases)
    assert sorted(p.name for p in paths) == sorted(
        f"contacts_{t}.{ext}" for t in GRASP_TYPES for ext in ("json", "npz")
    )
    with np.load(tmp_path / "contacts_power.npz", allow_pickle=False) as z:
        assert z["part_contact"].dtype == np.int64
    loaded = load_databases(tmp_path)
    for gtype, db in databases.items():
        back = loaded[gtype]
        assert (back.grasp_type, back.radius, back.density, back.seed, len(back)) == (
            db.grasp_type,
            db.radius,
            db.density,
            db.seed,
            len(db),
        )
        for a, b in zip(db, back):
            assert (a.object, a.rollout, a.contacts.links) == (b.object, b.rollout, b.contacts.links)
            for field in ("part_points", "part_normals", "part_contact"):
                assert np.array_equal(getattr(a, field), getattr(b, field))
            assert np.array_equal(a.contacts.points, b.contacts.points)
            assert np.array_equal(a.contacts.normals, b.contacts.normals)


def test_damaged_database_files_are_refused(tmp_path, databases):
    db = databases["pinch"]
    jpath, npath = db.save(tmp_path / "pinch")
    with np.load(npath) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["part_points"] = arrays["part_points"][:-1]
    np.savez(npath, **arrays)
    with pytest.raises(InvalidData, match="do not match"):
        ContactDatabase.load(jpath)
    npath.unlink()
    with pytest.raises(InvalidData, match="does not exist"):
        ContactDatabase.load(jpath)


def test_failed_or_invalid_rollouts_add_nothing(task, demo_rollouts):
    db = ContactDatabase("power")
    ctx, local, w = task.demonstrations(POWER)[0]
    away = w.copy()
    away[0:6] += [-0.1, 0.0, 0.0, -0.1, 0.0, 0.0]  # the same grasp 10 cm short of the bottle
    missed = task.execute(0, ctx, local, POWER, away)
    assert missed.valid and not missed.success and db.add_from_rollout(missed, task.object_for(ctx)) is None
    inside = w.copy()
    inside[0:3] = [0.0, 0.0, 0.1]
    invalid = task.execute(1, ctx, local, POWER, inside)
    assert not invalid.valid and db.add_from_rollout(invalid, task.object_for(ctx)) is None
    assert len(db) == 0
    good = demo_rollouts[POWER][0]
    assert db.add_from_rollout(good, task.object_for(good.context)) is not None and len(db) == 1


def test_mismatched_rollouts_are_refused(task, demo_rollouts):
    good = demo_rollouts[POWER][0]
    with pytest.raises(InvalidData, match="grasp type"):
        ContactDatabase("pinch").add_from_rollout(good, task.object_for(good.context))
    with pytest.raises(InvalidData, match="not 'can'"):
        ContactDatabase("power").add_from_rollout(good, task.library.get("can"))
    bare = type(good)(**{**vars(good), "info": {k: v for k, v in good.info.items() if k != "contacts"}})
    with pytest.raises(InvalidData, match="no contact record"):
        ContactDatabase("power").add_from_rollout(bare, task.object_for(good.context))


def test_object_clouds_are_the_same_in_every_database(task):
    box = task.library.get("small_box")
    a, b = ContactDatabase("pinch").object_cloud(box), ContactDatabase("power").object_cloud(box)
    assert np.array_equal(a[0], b[0]) and not np.array_equal(
        a[0], ContactDatabase("pinch", seed=1).object_cloud(box)[0]
    )


def test_seeding_from_the_task_runs_each_demonstration_once(task, demo_rollouts):
    class Replay:
        """The task, with rollouts served from the session's demonstration runs (same numbering)."""

        name, option_names = task.name, task.option_names
        demonstrations, object_for = task.demonstrations, task.object_for
        calls = []

        def execute(self, index, ctx, local, k, omega, phase):
            self.calls.append(index)
            r = demo_rollouts[k][index - 12 * k]
            assert np.array_equal(r.omega, omega) and phase == "init"
            return r

    replay = Replay()
    dbs = seed_from_demonstrations(replay, radius=0.01)
    assert replay.calls == list(range(36))
    assert {t: len(db) for t, db in dbs.items()} == {t: 12 for t in GRASP_TYPES}
    assert all(db.radius == 0.01 for db in dbs.values())
    assert [e.rollout for e in dbs["medium_wrap"]] == list(range(24, 36))
