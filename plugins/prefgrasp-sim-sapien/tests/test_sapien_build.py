"""The scene as PhysX bodies: shape axes, mass properties, hand kinematics, drives, filtering, contact convention."""

import numpy as np
import pytest
import sapien
from sapien import physx

from prefgrasp_scene.grasp import FINGER_TARGETS
from prefgrasp_scene.hand import default_hand, forward_kinematics
from prefgrasp_scene.objects import ObjectSpec, Table, box, cylinder
from prefgrasp_scene.shapes import Shape, quat_from_axis_angle, quat_to_matrix
from prefgrasp_sim_sapien import build
from prefgrasp_sim_sapien.contacts import max_penetration, touching_contacts

MAT = physx.PhysxMaterial(0.7, 0.7, 0.0)
CONTACT = build.ContactModel(0.002)


def _static(scene, shapes, at=(0.0, 0.0, 0.0)):
    body = physx.PhysxRigidStaticComponent()
    for s in shapes:
        body.attach(build.physx_shape(s, MAT, CONTACT, build.WORLD_GROUPS))
    entity = sapien.Entity()
    entity.add_component(body)
    entity.pose = build.pose(at)
    scene.add_entity(entity)
    return body


@pytest.mark.parametrize(
    "shape",
    [
        Shape("box", (0.01, 0.02, 0.03), pos=(0.1, 0.0, 0.0), quat=tuple(quat_from_axis_angle((1, 1, 0), 0.7))),
        Shape("capsule", (0.01, 0.04), pos=(0.0, 0.02, 0.0)),
        Shape("capsule", (0.01, 0.04), quat=tuple(quat_from_axis_angle((0, 1, 0), np.pi / 2))),
        Shape("cylinder", (0.02, 0.05), pos=(0.0, 0.0, 0.05)),
        Shape("sphere", (0.03,), pos=(0.01, 0.02, 0.03)),
    ],
    ids=["box", "capsule_z", "capsule_x", "cylinder", "sphere"],
)
def test_shapes_are_placed_like_the_scene_description(shape):
    """PhysX capsules and cylinders lie along x; the scene's along z: their bounds must still agree."""
    scene, _ = build.make_system(0.002, 9.81)
    aabb = _static(scene, [shape]).compute_global_aabb_tight()
    assert np.allclose(aabb, shape.to_trimesh(sections=64).bounds, atol=2e-4)


def test_convex_mesh_pieces_keep_their_geometry(library):
    scene, _ = build.make_system(0.002, 9.81)
    bottle = library.get("bottle")
    for piece in bottle.shapes:
        aabb = _static(scene, [piece]).compute_global_aabb_tight()
        assert np.allclose(aabb, piece.to_trimesh().bounds, atol=1e-6)


def test_mass_properties_of_primitives_match_closed_forms():
    b = box("b", "pinch", (0.02, 0.04, 0.06), 0.3)
    m, com, moments, _ = build.object_mass_properties(b)
    ex = np.array([0.02, 0.04, 0.06])
    expected = 0.3 / 12 * np.array([ex[1] ** 2 + ex[2] ** 2, ex[0] ** 2 + ex[2] ** 2, ex[0] ** 2 + ex[1] ** 2])
    assert m == pytest.approx(0.3) and np.allclose(com, [0, 0, 0.03])
    assert np.allclose(np.sort(moments), np.sort(expected), rtol=1e-9)
    c = cylinder("c", "power", 0.03, 0.1, 0.5)
    _, com, moments, _ = build.object_mass_properties(c)
    expected = [0.5 / 12 * (3 * 0.03**2 + 0.1**2)] * 2 + [0.5 * 0.5 * 0.03**2]
    assert np.allclose(com, [0, 0, 0.05], atol=1e-9) and np.allclose(np.sort(moments), np.sort(expected), rtol=5e-3)


def test_mass_properties_combine_pieces_by_the_parallel_axis_theorem():
    """Two equal cubes side by side along x (uniform density): one 2a x a x a box, principal axes along xyz."""
    a = 0.02
    cubes = tuple(Shape("box", (a / 2,) * 3, pos=(sx * a / 2, 0.0, a / 2)) for sx in (-1, 1))
    _, com, moments, quat = build.object_mass_properties(ObjectSpec("pair", "pinch", cubes, 0.2))
    expected = 0.2 / 12 * np.array([2 * a**2, 5 * a**2, 5 * a**2])
    R = quat_to_matrix(quat)
    assert np.allclose(com, [0, 0, a / 2], atol=1e-12)
    assert np.allclose(R @ np.diag(moments) @ R.T, np.diag(expected), atol=1e-12)


def test_mass_properties_match_mujoco(library):
    mujoco = pytest.importorskip("mujoco")
    from prefgrasp_scene.mjcf import scene_mjcf

    for name in ("bottle", "mug", "pebble"):
        obj = library.get(name)
        model = mujoco.MjModel.from_xml_string(scene_mjcf(obj))
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
        m, com, moments, _ = build.object_mass_properties(obj)
        assert m == pytest.approx(model.body_mass[body], rel=1e-6)
        assert np.allclose(com, model.body_ipos[body], atol=2e-4), name
        assert np.allclose(np.sort(moments), np.sort(model.body_inertia[body]), rtol=0.02), name


def _hand_scene(q, palm_pos=(0.1, -0.2, 0.3), palm_quat=(1.0, 0.0, 0.0, 0.0), gravity=9.81):
    hand = default_hand()
    scene, system = build.make_system(0.002, gravity)
    art = build.add_hand(scene, hand, palm_pos, palm_quat, q, MAT, CONTACT, (20, 1))
    return hand, scene, system, art


def test_hand_kinematics_match_the_scene_description():
    rng = np.random.default_rng(0)
    hand = default_hand()
    limits = hand.joint_limits()
    q = rng.uniform(limits[:, 0], limits[:, 1])
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    _, scene, _, art = _hand_scene(q, palm_quat=quat)  # the scene owns the bodies: keep it alive
    T = forward_kinematics(hand, q, (0.1, -0.2, 0.3), quat)
    links = {link.name: link for link in art.links}
    for name in hand.link_names:
        p = links[name].entity_pose
        assert np.allclose(p.p, T[name][:3, 3], atol=2e-6), name
        assert np.allclose(quat_to_matrix(np.asarray(p.q, float)), T[name][:3, :3], atol=2e-6), name
    by_name = {j.name: j for j in art.active_joints}
    assert np.allclose([float(by_name[j].drive_target[0]) for j in hand.joint_names], q, atol=1e-6)


def test_joint_drives_limits_and_links_carry_the_hand_spec():
    hand = default_hand()
    g = hand.gains
    _, scene, _, art = _hand_scene(np.zeros(hand.n_joints))
    by_name = {j.name: j for j in art.active_joints}
    for spec in hand.joints:
        j = by_name[spec.name]
        assert j.stiffness == pytest.approx(g.kp) and j.damping == pytest.approx(g.kv)
        assert j.force_limit == pytest.approx(g.max_torque) and j.drive_mode == "force"
        assert np.allclose(j.limit, [[spec.lower, spec.upper]], atol=1e-7)
        assert np.allclose(j.armature, [g.armature])
    links = {link.name: link for link in art.links}
    for spec in hand.links:
        link = links[spec.name]
        assert link.mass == pytest.approx(spec.mass, rel=1e-6) and link.disable_gravity
        assert np.allclose(link.inertia, spec.inertia_diagonal(), rtol=1e-6)


def test_hand_links_do_not_collide_with_each_other_but_with_the_table():
    """Medium-wrap targets curl the fingers into the palm; the palm box rests 5 mm into the table."""
    closed = FINGER_TARGETS["medium_wrap"][1]
    _, scene, system, art = _hand_scene(closed, palm_pos=(0.0, 0.0, 0.01), gravity=0.0)
    table = build.add_static(scene, Table(), -0.75, MAT, CONTACT)[0]
    scene.step()
    links = set(art.links)
    pairs = [c.bodies for c in system.get_contacts()]
    assert not [p for p in pairs if p[0] in links and p[1] in links]
    index = {link: i for i, link in enumerate(art.links)}
    assert max_penetration(system.get_contacts(), index, table) == pytest.approx(0.005, abs=2e-4)


def test_make_system_leaves_sapiens_default_scene_config_alone():
    before = physx.get_scene_config()
    physx.set_scene_config(gravity=np.array([0.0, 0.0, -1.0], np.float32), enable_enhanced_determinism=False)
    try:
        build.make_system(0.002, 9.81)
        after = physx.get_scene_config()
        assert np.allclose(after.gravity, [0.0, 0.0, -1.0]) and not after.enable_enhanced_determinism
    finally:
        physx.set_scene_config(before)


def test_contact_points_are_moved_onto_either_body_with_its_outward_normal():
    """A sphere (r = 1 cm) pressed 3 mm into a static box top (z = 0): PhysX reports the pair once; read for the
    box, the points lie on z = 0 with normal +z; read for the sphere, on its surface with normal -z."""
    scene, system = build.make_system(0.002, 0.0)
    table = _static(scene, [Shape("box", (0.1, 0.1, 0.05), pos=(0.0, 0.0, -0.05))])
    ball = physx.PhysxRigidDynamicComponent()
    ball.attach(build.physx_shape(Shape("sphere", (0.01,)), MAT, CONTACT, build.WORLD_GROUPS))
    entity = sapien.Entity()
    entity.add_component(ball)
    entity.pose = build.pose((0.02, 0.0, 0.007))
    scene.add_entity(entity)
    scene.step()
    contacts = system.get_contacts()
    links, points, normals = touching_contacts(contacts, {ball: 0}, table, 0.0005)
    assert links.tolist() == [0] and np.allclose(points, [[0.02, 0.0, 0.0]], atol=1e-6)
    assert np.allclose(normals, [[0.0, 0.0, 1.0]], atol=1e-6)
    links, points, normals = touching_contacts(contacts, {table: 3}, ball, 0.0005)
    assert links.tolist() == [3] and np.allclose(points, [[0.02, 0.0, -0.003]], atol=1e-6)
    assert np.allclose(normals, [[0.0, 0.0, -1.0]], atol=1e-6)
    assert max_penetration(contacts, {ball: 0}, table) == pytest.approx(0.003, abs=1e-6)
    assert touching_contacts(contacts, {ball: 0}, table, -0.004)[0].size == 0  # not that deep


@pytest.mark.parametrize("friction", [1.0, 0.4])
def test_torsional_friction_limit_is_mujocos_whatever_the_friction(friction):
    """A 1 kg ball (one contact point) on the table, twisted about z: it holds below 0.005 m * m g and spins
    above, at the rate the excess torque gives."""
    limit = 0.005 * 9.81
    rates = []
    for torque in (0.9 * limit, 1.2 * limit):
        scene, _ = build.make_system(0.002, 9.81)
        mat = physx.PhysxMaterial(friction, friction, 0.0)
        build.add_static(scene, Table(), -0.75, mat, CONTACT)
        ball = physx.PhysxRigidDynamicComponent()
        ball.attach(
            build.physx_shape(
                Shape("sphere", (0.02,)), mat, build.object_contact_model(0.002, friction), build.WORLD_GROUPS
            )
        )
        ball.mass, ball.inertia = 1.0, np.full(3, 1.6e-4, np.float32)
        entity = sapien.Entity()
        entity.add_component(ball)
        entity.pose = build.pose((0.0, 0.0, 0.02))
        scene.add_entity(entity)
        for _ in range(100):
            ball.add_force_torque(np.zeros(3, np.float32), np.array([0.0, 0.0, torque], np.float32))
            scene.step()
        rates.append(float(ball.angular_velocity[2]))
    assert abs(rates[0]) < 1e-3
    assert rates[1] == pytest.approx(0.2 * limit / 1.6e-4 * 0.2, rel=0.05)  # (tau - limit) / I * t


def test_palm_drive_is_a_critically_damped_spring_of_the_weld_time_constant():
    """Following a target that rises at v = 0.25 m/s, the palm settles ``b v / k = 2 tau v`` behind it."""
    hand, scene, _, art = _hand_scene(np.zeros(15), palm_pos=(0.0, 0.0, 0.5))
    palm = art.links[0]
    tau, v = 0.01, 0.25
    drive = build.add_palm_drive(palm, (0.0, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0), tau)
    lags = []
    for i in range(1, 151):
        z = 0.5 + v * i * 0.002
        drive.set_drive_target(build.pose((0.0, 0.0, z)))
        scene.step()
        lags.append(z - float(palm.entity_pose.p[2]))
    assert lags[-1] == pytest.approx(2 * tau * v, rel=0.05) and abs(lags[-1] - lags[-50]) < 1e-5
    assert np.allclose(palm.entity_pose.p[:2], 0.0, atol=1e-6)  # the fingers' reaction tilts the palm by ~2e-5 rad
    assert np.allclose(palm.entity_pose.q, [1.0, 0.0, 0.0, 0.0], atol=1e-4)
