"""The neutral scene's MJCF and URDF load in MuJoCo, PyBullet and SAPIEN (collision-only, no visuals)."""

import mujoco
import numpy as np
import pytest

from prefgrasp_scene.hand import default_hand, forward_kinematics
from prefgrasp_scene.mjcf import scene_mjcf
from prefgrasp_scene.urdf import hand_urdf, write_scene_urdfs

SAMPLE = ["bottle", "mug", "small_bowl", "pebble", "small_box", "rod", "book", "pb_duck"]


def test_every_library_object_compiles_in_mujoco(library):
    for name in library.names:
        model = mujoco.MjModel.from_xml_string(scene_mjcf(library.get(name)))
        assert model.nu == 15 and model.njnt == 17  # 15 finger hinges + palm and object free joints
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
        assert model.body_subtreemass[body] == pytest.approx(library.get(name).mass, rel=1e-6)


def test_object_rests_on_the_table(sim, library):
    """Every sampled generated object settles where it was put: base on the table top, hardly moved (the
    pybullet_data duck rocks on its round belly, so it is left out)."""
    for name in [n for n in SAMPLE if not n.startswith("pb_")]:
        obj = library.get(name)
        model = mujoco.MjModel.from_xml_string(scene_mjcf(obj))
        data = mujoco.MjData(model)
        for _ in range(250):
            mujoco.mj_step(model, data)
        adr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object_free")]
        assert np.linalg.norm(data.qpos[adr : adr + 3]) < 2e-3, name


def test_forward_kinematics_matches_mujoco():
    hand = default_hand()
    model = mujoco.MjModel.from_xml_string(scene_mjcf(None))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    limits = hand.joint_limits()
    q = rng.uniform(limits[:, 0], limits[:, 1])
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    pos = np.array([0.1, -0.2, 0.3])
    data.qpos[0:3], data.qpos[3:7] = pos, quat
    for i, j in enumerate(hand.joint_names):
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]] = q[i]
    mujoco.mj_kinematics(model, data)
    T = forward_kinematics(hand, q, pos, quat)
    for name in hand.link_names:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        assert np.allclose(data.xpos[b], T[name][:3, 3], atol=1e-12)
        assert np.allclose(data.xmat[b].reshape(3, 3), T[name][:3, :3], atol=1e-12)


def test_urdf_has_no_visuals_and_15_revolute_joints():
    text = hand_urdf()
    assert "<visual" not in text and text.count('type="revolute"') == 15


def test_urdf_loads_in_mujoco(tmp_path, library):
    paths = write_scene_urdfs(str(tmp_path), library.get("small_box"))
    model = mujoco.MjModel.from_xml_path(paths["hand"])
    assert model.njnt == 15


def test_urdfs_load_in_pybullet(tmp_path, library):
    p = pytest.importorskip("pybullet", reason="pybullet is not installed (pip install pybullet)")
    client = p.connect(p.DIRECT)
    try:
        for name in SAMPLE:
            obj = library.get(name)
            paths = write_scene_urdfs(str(tmp_path / name), obj)
            hand = p.loadURDF(paths["hand"], useFixedBase=False, physicsClientId=client)
            body = p.loadURDF(paths["object"], physicsClientId=client)
            table = p.loadURDF(paths["table"], useFixedBase=True, physicsClientId=client)
            assert min(hand, body, table) >= 0
            assert p.getNumJoints(hand, physicsClientId=client) == 15
            names = [p.getJointInfo(hand, i, physicsClientId=client)[1].decode() for i in range(15)]
            assert names == list(default_hand().joint_names)
            assert len(p.getCollisionShapeData(body, -1, physicsClientId=client)) == len(obj.shapes)
            assert p.getDynamicsInfo(body, -1, physicsClientId=client)[0] == pytest.approx(obj.mass)
    finally:
        p.disconnect(client)


def test_urdfs_load_in_sapien_without_a_render_device(tmp_path, library):
    sapien = pytest.importorskip("sapien", reason="sapien is not installed (pip install sapien)")
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])  # PhysX only: no render system, no Vulkan
    loader = scene.create_urdf_loader()
    paths = write_scene_urdfs(str(tmp_path), library.get("bottle"))
    hand = loader.load(paths["hand"])
    assert len(hand.get_active_joints()) == 15
    assert sorted(j.name for j in hand.get_active_joints()) == sorted(default_hand().joint_names)
    for name in SAMPLE:
        paths = write_scene_urdfs(str(tmp_path / name), library.get(name))
        arts, actors = loader.load_multiple(paths["object"])
        assert not arts and len(actors) == 1
        comp = actors[0].find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        assert len(comp.get_collision_shapes()) == len(library.get(name).shapes)
        assert comp.mass == pytest.approx(library.get(name).mass, rel=1e-5)
    scene.step()
