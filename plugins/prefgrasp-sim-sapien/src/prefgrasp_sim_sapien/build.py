"""Build the neutral grasp scene as PhysX bodies in a SAPIEN scene: collision shapes only, no render components.

Nothing here goes through SAPIEN's URDF loader or actor builders (both may attach visuals, which need a render
device); shapes, rigid bodies and the hand's articulation are made from the scene description directly.

Axis conventions: PhysX capsules and SAPIEN cylinders lie along their local x axis and a PhysX revolute joint turns
about the x axis of its joint frame; the neutral scene puts capsules and cylinders along z and gives each joint an
axis. Both are met by composing the shape's (joint's) pose with the rotation that maps x onto the wanted axis.

Collision filtering (SAPIEN's groups ``[g0, g1, g2, g3]``: two shapes collide if ``g0_a & g1_b or g0_b & g1_a``),
the MJCF's contype/conaffinity scheme: hand shapes ``[2, 1]``, table, floor and object ``[1, 3]``, so hand links
never collide with each other but touch the table and the object.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import sapien
from sapien import physx

from prefgrasp_core.errors import InvalidData
from prefgrasp_scene.hand import HandSpec, Link
from prefgrasp_scene.mjcf import TORSIONAL
from prefgrasp_scene.objects import ObjectSpec, Table
from prefgrasp_scene.shapes import Shape, matrix_to_quat, quat_multiply

__all__ = [
    "ContactModel",
    "object_contact_model",
    "make_system",
    "physx_shape",
    "object_mass_properties",
    "add_static",
    "add_object",
    "add_hand",
    "add_palm_drive",
    "pose",
]

HAND_GROUPS = [2, 1, 0, 0]
WORLD_GROUPS = [1, 3, 0, 0]
_X_TO_Z = (np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0)  # rotation about y by -90 deg: maps +x onto +z
_PLANE_UP = _X_TO_Z  # a PhysX plane's normal is +x


@dataclass(frozen=True)
class ContactModel:
    """Per-shape contact parameters: ``contact_offset`` (m, contacts are generated this far before touching),
    ``rest_offset`` (m, 0: surfaces rest touching) and ``torsion_radius`` (m), the PhysX minimum torsional patch
    radius: a contact resists spinning about its normal up to ``friction * torsion_radius * normal force``,
    independent of the penetration depth (PhysX's other, depth-proportional patch radius is left at 0)."""

    contact_offset: float
    rest_offset: float = 0.0
    torsion_radius: float = 0.0


def object_contact_model(contact_offset: float, friction: float) -> ContactModel:
    """The object's shapes' contact model: torsion radius ``TORSIONAL / friction``, so that a contact's torsional
    friction limit ``friction * radius * N`` is MuJoCo's ``TORSIONAL * N`` (0.005 m) whatever the friction."""
    return ContactModel(contact_offset, torsion_radius=TORSIONAL / float(friction))


def pose(pos, quat=(1.0, 0.0, 0.0, 0.0)) -> sapien.Pose:
    """A SAPIEN pose (its quaternion is (w, x, y, z), as the scene's)."""
    return sapien.Pose(np.asarray(pos, dtype=np.float32), np.asarray(quat, dtype=np.float32))


def make_system(timestep: float, gravity: float) -> tuple[sapien.Scene, physx.PhysxCpuSystem]:
    """A fresh PhysX CPU scene (TGS solver, enhanced determinism, no worker threads) with gravity -z.

    SAPIEN takes the scene parameters from a process-wide default when the system is created; the previous default
    is put back afterwards, so other SAPIEN users in the process are not affected (except for the CPU worker count,
    which SAPIEN's config object does not expose: it stays 0)."""
    previous = physx.get_scene_config()
    physx.set_scene_config(
        gravity=np.array([0.0, 0.0, -gravity], np.float32),
        bounce_threshold=2.0,
        enable_pcm=True,
        enable_tgs=True,
        enable_ccd=False,
        enable_enhanced_determinism=True,
        enable_friction_every_iteration=True,
        cpu_workers=0,
    )
    try:
        system = physx.PhysxCpuSystem()
    finally:
        physx.set_scene_config(previous)
    scene = sapien.Scene([system])
    scene.set_timestep(timestep)
    return scene, system


def physx_shape(
    shape: Shape, material: physx.PhysxMaterial, contact: ContactModel, groups
) -> physx.PhysxCollisionShape:
    """The PhysX collision shape of a neutral :class:`~prefgrasp_scene.shapes.Shape`, posed in its owner."""
    quat = np.asarray(shape.quat, float)
    if shape.kind == "box":
        out = physx.PhysxCollisionShapeBox(np.asarray(shape.size, np.float32), material)
    elif shape.kind == "sphere":
        out = physx.PhysxCollisionShapeSphere(float(shape.size[0]), material)
    elif shape.kind == "capsule":
        out = physx.PhysxCollisionShapeCapsule(float(shape.size[0]), float(shape.size[1]), material)
        quat = quat_multiply(quat, _X_TO_Z)
    elif shape.kind == "cylinder":
        out = physx.PhysxCollisionShapeCylinder(float(shape.size[0]), float(shape.size[1]), material)
        quat = quat_multiply(quat, _X_TO_Z)
    elif shape.kind == "mesh":
        vertices = np.ascontiguousarray(shape.vertices, dtype=np.float32)
        out = physx.PhysxCollisionShapeConvexMesh(vertices, np.ones(3, np.float32), material)
    else:  # pragma: no cover - Shape refuses other kinds
        raise InvalidData(f"unknown shape kind {shape.kind!r}")
    out.local_pose = pose(shape.pos, quat)
    out.set_collision_groups(list(groups))
    out.contact_offset = contact.contact_offset
    out.rest_offset = contact.rest_offset
    out.min_patch_radius = contact.torsion_radius
    return out


def object_mass_properties(obj: ObjectSpec) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Mass, centre of mass (3,), principal moments (3,) and principal-axes quaternion (4,) in the object frame.

    The object's mass is spread over its pieces in proportion to volume (:meth:`ObjectSpec.piece_masses`); each
    piece's inertia about its centroid is that of its (finely sectioned) trimesh, and the pieces are combined with
    the parallel-axis theorem, ``I = sum_i [I_i + m_i (|d_i|^2 E - d_i d_i^T)]``, ``d_i = c_i - c``, then
    diagonalised, ``I = R diag(lambda) R^T`` (the exact inertia, as MuJoCo computes it; the URDF backends use a
    bounding-box approximation)."""
    masses = obj.piece_masses()
    meshes = [s.to_trimesh(sections=64) for s in obj.shapes]
    centres = np.array([m.center_mass for m in meshes])
    com = masses @ centres / masses.sum()
    inertia = np.zeros((3, 3))
    for m_i, mesh, c_i in zip(masses, meshes, centres):
        d = c_i - com
        inertia += np.asarray(mesh.moment_inertia) * (m_i / mesh.volume) + m_i * (d @ d * np.eye(3) - np.outer(d, d))
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    if not (np.all(np.isfinite(moments)) and np.all(moments > 0)):
        raise InvalidData(f"object {obj.name!r}: its inertia {moments.tolist()} is not positive definite")
    return float(masses.sum()), com, moments, matrix_to_quat(axes)


def add_static(scene: sapien.Scene, table: Table, floor_z: float, material, contact: ContactModel):
    """The table (a static box) and a floor plane at ``floor_z``; returns the table's and the floor's component."""
    out = []
    for shape in (table.shape(), None):
        body = physx.PhysxRigidStaticComponent()
        if shape is None:
            plane = physx.PhysxCollisionShapePlane(material)
            plane.local_pose = pose((0.0, 0.0, floor_z), _PLANE_UP)
            plane.set_collision_groups(WORLD_GROUPS)
            plane.contact_offset, plane.rest_offset = contact.contact_offset, contact.rest_offset
            body.attach(plane)
        else:
            body.attach(physx_shape(shape, material, contact, WORLD_GROUPS))
        entity = sapien.Entity()
        entity.name = "table" if shape is not None else "floor"
        entity.add_component(body)
        scene.add_entity(entity)
        out.append(body)
    return tuple(out)


def add_object(
    scene: sapien.Scene, obj: ObjectSpec, position, quat, material, contact: ContactModel, iterations: tuple[int, int]
) -> physx.PhysxRigidDynamicComponent:
    """The object as a dynamic rigid body at (position (3,), quat (4,)) of its frame (base centre)."""
    body = physx.PhysxRigidDynamicComponent()
    for shape in obj.shapes:
        body.attach(physx_shape(shape, material, contact, WORLD_GROUPS))
    mass, com, moments, axes = object_mass_properties(obj)
    body.mass = mass
    body.cmass_local_pose = pose(com, axes)
    body.inertia = moments.astype(np.float32)
    body.linear_damping = 0.0
    body.angular_damping = 0.0
    body.sleep_threshold = 0.0
    body.solver_position_iterations, body.solver_velocity_iterations = iterations
    entity = sapien.Entity()
    entity.name = "object"
    entity.add_component(body)
    entity.pose = pose(position, quat)
    scene.add_entity(entity)
    return body


def _joint_frame(axis) -> np.ndarray:
    """Quaternion whose rotation maps +x onto the unit ``axis`` (a PhysX revolute joint turns about frame x)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(helper, a)
    y /= np.linalg.norm(y)
    return matrix_to_quat(np.column_stack([a, y, np.cross(a, y)]))


@functools.lru_cache(maxsize=64)
def _link_inertial(link: Link) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass (3,) and diagonal inertia (3,) of a hand link (meshing its shapes once, not per rollout)."""
    return float(link.mass), np.asarray(link.centre_of_mass(), float), np.asarray(link.inertia_diagonal(), float)


def add_hand(
    scene: sapien.Scene,
    hand: HandSpec,
    palm_pos,
    palm_quat,
    q0,
    material,
    contact: ContactModel,
    iterations: tuple[int, int],
) -> physx.PhysxArticulation:
    """The hand as a floating-base articulation: the palm is the root, each phalanx a revolute link.

    Links carry the neutral hand's masses and solid-box inertias (as in its URDF and MJCF); gravity is disabled on
    every link (the hand is gravity-compensated). Each joint gets its limits, the hand's armature and a PhysX drive
    ``tau = kp (q* - q) - kv qdot`` clipped to +-max_torque (the neutral scene's servo, integrated implicitly);
    joint friction and link damping are zero. Finger angles start at ``q0`` (n_joints,)."""
    g = hand.gains
    links: dict[str, physx.PhysxArticulationLinkComponent] = {}
    entities = []
    for link in hand.links:
        comp = physx.PhysxArticulationLinkComponent(None if link.parent is None else links[link.parent])
        for shape in link.shapes:
            comp.attach(physx_shape(shape, material, contact, HAND_GROUPS))
        mass, com, inertia = _link_inertial(link)
        comp.mass = mass
        comp.cmass_local_pose = pose(com)
        comp.inertia = inertia.astype(np.float32)
        comp.linear_damping = 0.0
        comp.angular_damping = 0.0
        comp.disable_gravity = True
        comp.name = link.name
        joint = comp.joint
        if link.joint is None:
            joint.type = "undefined"  # floating base
        else:
            frame = _joint_frame(link.joint.axis)
            joint.name = link.joint.name
            joint.type = "revolute"
            joint.pose_in_child = pose((0.0, 0.0, 0.0), frame)
            joint.pose_in_parent = pose(link.pos, quat_multiply(link.quat, frame))
            joint.limit = np.array([[link.joint.lower, link.joint.upper]], np.float32)
        entity = sapien.Entity()
        entity.name = link.name
        entity.add_component(comp)
        links[link.name] = comp
        entities.append(entity)
    entities[0].pose = pose(palm_pos, palm_quat)
    for entity in entities:
        scene.add_entity(entity)
    art = links[hand.palm.name].articulation
    art.name = hand.name
    art.set_solver_position_iterations(iterations[0])
    art.set_solver_velocity_iterations(iterations[1])
    art.set_sleep_threshold(0.0)
    for joint in art.active_joints:
        joint.set_armature(np.array([g.armature], np.float32))
        joint.set_friction(0.0)
        joint.set_drive_property(g.kp, g.kv, g.max_torque, "force")
    art.set_root_pose(pose(palm_pos, palm_quat))
    q_by_name = dict(zip(hand.joint_names, np.asarray(q0, float)))
    # PhysX orders the joints breadth-first (all j1, then all j2, ...), not finger by finger as the hand does
    qpos = np.array([q_by_name[j.name] for j in art.active_joints], np.float32)
    art.set_qpos(qpos)
    art.set_qvel(np.zeros(hand.n_joints, np.float32))
    for joint, q in zip(art.active_joints, qpos):
        joint.set_drive_target(float(q))
    return art


def add_palm_drive(
    palm: physx.PhysxArticulationLinkComponent, target_pos, target_quat, time_constant: float
) -> physx.PhysxDriveComponent:
    """A 6-DoF drive between the world and the palm, targeting (target_pos (3,), target_quat (4,)) in the world.

    Linear and angular (slerp) springs in acceleration units, critically damped with time constant ``tau``:
    stiffness ``1 / tau^2``, damping ``2 / tau`` (MuJoCo's weld ``solref = (tau, 1)``); no force limit."""
    drive = physx.PhysxDriveComponent(palm)
    drive.parent = None  # the world
    drive.pose_in_parent = pose((0.0, 0.0, 0.0))
    drive.pose_in_child = pose((0.0, 0.0, 0.0))
    palm.entity.add_component(drive)
    k, d = 1.0 / time_constant**2, 2.0 / time_constant
    drive.set_drive_property_x(k, d, mode="acceleration")
    drive.set_drive_property_y(k, d, mode="acceleration")
    drive.set_drive_property_z(k, d, mode="acceleration")
    drive.set_drive_property_slerp(k, d, mode="acceleration")
    drive.set_drive_target(pose(target_pos, target_quat))
    return drive
