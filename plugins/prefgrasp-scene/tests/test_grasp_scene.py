"""The backend-neutral grasp scene: object library, validation, omega and quaternions, protocol, outcome, reward."""

import numpy as np
import pytest
import trimesh

from prefgrasp_core.errors import ConfigError, InvalidData
from prefgrasp_scene.grasp import (
    FINGER_TARGETS,
    GRASP_TYPES,
    GraspProtocol,
    GraspSetup,
    Timings,
    make_local_context,
    parse_omega,
    split_local_context,
)
from prefgrasp_scene.hand import default_hand
from prefgrasp_scene.objects import (
    ObjectSpec,
    box,
    cylinder,
    default_library,
    object_from_mesh,
    revolved,
    superquadric,
    validate_mesh,
)
from prefgrasp_scene.outcome import (
    C1,
    C2,
    MIN_LIFT_LINKS,
    GraspSummary,
    contact_term,
    lift_flag,
    outcome_features,
    true_reward,
)
from prefgrasp_scene.shapes import Shape, quat_angle, quat_from_axis_angle


@pytest.fixture(scope="module")
def library():
    return default_library()


# -- hand -----------------------------------------------------------------------------------------------------------
def test_hand_has_a_palm_and_five_fingers_of_three_joints():
    hand = default_hand()
    assert hand.n_joints == 15 and len(hand.links) == 16 and hand.palm.joint is None
    assert [n[:-3] for n in hand.joint_names[::3]] == ["thumb", "index", "middle", "ring", "little"]
    assert all(s.kind in ("box", "capsule") for link in hand.links for s in link.shapes)
    lim = hand.joint_limits()
    assert np.all(lim[:, 0] < lim[:, 1])
    for pre, closed in FINGER_TARGETS.values():
        assert pre.shape == closed.shape == (15,)
        assert np.all((pre >= lim[:, 0]) & (pre <= lim[:, 1]) & (closed >= lim[:, 0]) & (closed <= lim[:, 1]))


# -- library --------------------------------------------------------------------------------------------------------
def test_library_has_two_known_objects_per_type_and_twenty_familiar(library):
    for t in GRASP_TYPES:
        assert len(library.known(t)) == 2
    familiar = library.familiar()
    assert len(familiar) >= 20 and {o.grasp_type for o in familiar} == set(GRASP_TYPES)
    cats = {o.category for o in library.known() + familiar}
    assert {"cylinder", "bottle", "mug", "bowl", "box", "book", "sphere", "superquadric"} <= cats


def test_every_object_is_valid_convex_pieces(library):
    for name in library.names:
        obj = library.get(name)
        assert obj.mass > 0 and obj.friction > 0
        assert obj.bounds[0, 2] == pytest.approx(0.0, abs=1e-9), name  # base on the origin plane
        assert np.all(obj.bounds[0, :2] < 0) and np.all(obj.bounds[1, :2] > 0), name  # origin under the object
        for s in obj.shapes:
            mesh = s.to_trimesh()
            assert mesh.is_watertight and mesh.volume > 0, name
            if s.kind == "mesh":
                assert mesh.convex_hull.volume == pytest.approx(mesh.volume, rel=1e-6), name
        assert obj.piece_masses().sum() == pytest.approx(obj.mass)


def test_generated_sizes_match_their_parameters():
    c = cylinder("c", "power", 0.03, 0.1, 0.2)
    assert np.allclose(c.extents, [0.06, 0.06, 0.1])
    b = revolved("b", "power", [(0, 0.03), (0.1, 0.03), (0.15, 0.01)], 0.2, sections=64)
    assert b.height == pytest.approx(0.15) and b.extents[0] == pytest.approx(0.06, rel=1e-3)
    vol = sum(s.volume() for s in b.shapes)
    frustum = np.pi * 0.05 / 3 * (0.03**2 + 0.03 * 0.01 + 0.01**2)
    assert vol == pytest.approx(np.pi * 0.03**2 * 0.1 + frustum, rel=0.01)  # polygon of 64 sides: < 0.2% short
    sq = superquadric("s", "pinch", 0.02, 0.02, 0.02, 1.0, 1.0, 0.05)  # e = 1: a sphere
    assert sq.shapes[0].volume() == pytest.approx(4 / 3 * np.pi * 0.02**3, rel=0.03)


def test_unknown_object_name_is_a_config_error_with_a_suggestion(library):
    with pytest.raises(ConfigError, match="bottle"):
        library.get("botle")


@pytest.mark.parametrize("mass", [0.0, -1.0, np.nan, np.inf])
def test_bad_mass_refused(mass):
    with pytest.raises(InvalidData, match="mass"):
        box("b", "pinch", (0.03, 0.03, 0.03), mass)


def test_bad_friction_and_grasp_type_refused():
    with pytest.raises(InvalidData, match="friction"):
        cylinder("c", "power", 0.03, 0.1, 0.2, friction=0.0)
    with pytest.raises(InvalidData, match="grasp type"):
        cylinder("c", "fist", 0.03, 0.1, 0.2)


def test_non_watertight_mesh_refused():
    mesh = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)  # punch a hole
    with pytest.raises(InvalidData, match="watertight"):
        object_from_mesh("holey", "pinch", mesh, 0.1)


def test_degenerate_mesh_refused():
    flat = trimesh.Trimesh(
        vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]],
        faces=[[0, 1, 2], [1, 3, 2], [2, 1, 0], [2, 3, 1]],
        process=False,
    )
    with pytest.raises(InvalidData):
        validate_mesh(flat, "flat")
    with pytest.raises(InvalidData, match="empty"):
        validate_mesh(trimesh.Trimesh(), "empty")


def test_non_convex_mesh_needs_an_explicit_choice():
    a = trimesh.creation.box(extents=(0.06, 0.02, 0.02))
    b = trimesh.creation.box(extents=(0.02, 0.02, 0.06))
    b.apply_translation([0.02, 0, 0.04])
    ell = trimesh.util.concatenate([a, b])  # two disjoint convex parts: an L without a joint
    with pytest.raises(InvalidData, match="convex"):
        object_from_mesh("ell", "pinch", ell, 0.1)
    split = object_from_mesh("ell", "pinch", ell, 0.1, split=True)
    hull = object_from_mesh("ell", "pinch", ell, 0.1, hull=True)
    assert len(split.shapes) == 2 and len(hull.shapes) == 1
    assert split.bounds[0, 2] == pytest.approx(0.0)


def test_surface_samples_lie_on_the_surface():
    c = cylinder("c", "power", 0.03, 0.1, 0.2)
    pts, normals = c.sample_surface(200, np.random.default_rng(0))
    r = np.hypot(pts[:, 0], pts[:, 1])
    on_side = np.isclose(r, 0.03, atol=2e-3)
    on_caps = np.isclose(pts[:, 2], 0.0, atol=1e-9) | np.isclose(pts[:, 2], 0.1, atol=1e-9)
    assert np.all(on_side | on_caps) and np.allclose(np.linalg.norm(normals, axis=1), 1.0)


# -- omega, quaternions, local context ------------------------------------------------------------------------------
def test_omega_quaternion_is_normalised():
    w = np.r_[0, 0, 0.3, 0, 0, 0.2, 2.0, 0.0, 0.0, 0.0]
    pose = parse_omega(w)
    assert np.allclose(pose.quat, [1, 0, 0, 0]) and np.allclose(pose.grasp, [0, 0, 0.2])


@pytest.mark.parametrize("q", [[0, 0, 0, 0], [1e-12, 0, 0, 0], [np.nan, 0, 0, 1], [np.inf, 0, 0, 0]])
def test_bad_omega_quaternion_refused(q):
    with pytest.raises(InvalidData):
        parse_omega(np.r_[np.zeros(6), q])


def test_omega_of_wrong_length_refused():
    with pytest.raises(InvalidData, match="10"):
        parse_omega(np.zeros(9))


def test_quaternion_angle_closed_form():
    q = quat_from_axis_angle([0, 0, 1], 0.7)
    assert quat_angle([1, 0, 0, 0], q) == pytest.approx(0.7)
    assert quat_angle(q, -q) == pytest.approx(0.0, abs=1e-7)  # sign-invariant


def test_local_context_layout_and_normalised_normals():
    s = make_local_context([1, 2, 3], [0, 0, 2], [4, 5, 6], [3, 0, 0])
    parts = split_local_context(s)
    assert (
        s.shape == (12,)
        and np.allclose(parts["thumb_normal"], [0, 0, 1])
        and np.allclose(parts["index_pos"], [4, 5, 6])
    )
    with pytest.raises(InvalidData):
        make_local_context([0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 0, 0])


# -- protocol -------------------------------------------------------------------------------------------------------
def test_protocol_targets_follow_the_phases():
    pose = parse_omega(np.r_[-0.2, 0, 0.1, -0.1, 0, 0.1, 1, 0, 0, 0])
    tm = Timings()
    p = GraspProtocol(pose, "power", tm)
    e = tm.phase_ends()
    assert np.allclose(p.palm(0.0)[0], pose.pre) and np.allclose(p.palm(e["settle"])[0], pose.pre)
    assert np.allclose(p.palm(e["approach"])[0], pose.grasp)
    mid = (e["settle"] + e["approach"]) / 2
    assert np.allclose(p.palm(mid)[0], (pose.pre + pose.grasp) / 2)
    assert np.allclose(p.fingers(e["approach"]), FINGER_TARGETS["power"][0])
    assert np.allclose(p.fingers(e["close"]), FINGER_TARGETS["power"][1])
    assert np.allclose(p.palm(tm.duration)[0], pose.grasp + [0, 0, tm.lift_height])
    assert tm.duration == pytest.approx(2.5)
    still = GraspProtocol(pose, "power", tm, open_fingers=True)
    assert np.allclose(still.fingers(tm.duration), FINGER_TARGETS["power"][0])


def test_setup_refuses_unknown_type_and_bad_pose():
    obj = cylinder("c", "power", 0.03, 0.1, 0.2)
    with pytest.raises(InvalidData):
        GraspSetup(obj, "fist")
    with pytest.raises(InvalidData):
        GraspSetup(obj, "power", object_pos=(0, np.nan, 0))


# -- outcome and reward (Eq. 4.6) -----------------------------------------------------------------------------------
def _summary(rise=0.15, dx=0.0, yaw_grasp=0.0, yaw_lift=0.0, g_grasp=4, g_lift=4):
    qz = lambda a: quat_from_axis_angle([0, 0, 1], a)  # noqa: E731
    return GraspSummary(
        np.zeros(3), qz(0.0), np.zeros(3), qz(yaw_grasp), np.array([dx, 0.0, rise]), qz(yaw_lift), g_grasp, g_lift, 0.15
    )


def test_outcome_features_closed_form():
    o = outcome_features(_summary(rise=0.12, dx=0.03, yaw_lift=0.4))
    assert np.allclose(o, [0.03, 0.12, 0.4])


def test_lift_flag_needs_contacts_and_rise():
    assert lift_flag(_summary())
    assert not lift_flag(_summary(g_lift=MIN_LIFT_LINKS - 1))
    assert not lift_flag(_summary(rise=0.05))  # touched and dragged, not lifted
    assert lift_flag(_summary(g_lift=MIN_LIFT_LINKS))


def test_true_reward_eq_4_6():
    s = _summary(yaw_grasp=0.1, yaw_lift=0.3, g_grasp=3, g_lift=5)
    assert true_reward(s) == pytest.approx(C1 + 0.5 * np.log(15) - C2 * 0.2)
    dropped = _summary(rise=0.0, g_grasp=2, g_lift=0)
    assert true_reward(dropped) == pytest.approx(0.0)  # log(0) := 0
    assert contact_term(0, 7) == 0.0 and contact_term(1, 1) == 0.0


def test_summary_from_trajectory_refuses_missing_and_nan():
    with pytest.raises(InvalidData, match="lacks"):
        GraspSummary.from_trajectory({"contacts_grasp": 1})
    s = _summary()
    traj = {k: getattr(s, k) for k in s.__dataclass_fields__}
    traj["object_pos_lift"] = np.array([0.0, np.nan, 0.1])
    with pytest.raises(InvalidData, match="finite"):
        GraspSummary.from_trajectory(traj)


def test_shape_validation():
    with pytest.raises(InvalidData):
        Shape("box", (0.1, 0.1))
    with pytest.raises(InvalidData):
        Shape("cone", (0.1,))
    with pytest.raises(InvalidData):
        ObjectSpec("x", "pinch", (), 0.1)
