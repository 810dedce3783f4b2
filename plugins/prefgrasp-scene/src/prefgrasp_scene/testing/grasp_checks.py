"""Conformance checks of a grasp simulator backend: the neutral grasp scene's contract and its physics sanity.

A backend's test module is a few lines::

    from prefgrasp_scene.testing.grasp_checks import GraspSimulatorChecks

    class TestMyBackend(GraspSimulatorChecks):
        surface_margin = 0.001           # m, the engine's collision margin on mesh pieces (0 if it has none)

        def make_simulator(self):
            return MyGraspSimulator()

        def break_the_engine(self, sim, setup, monkeypatch, how):
            ...                          # make sim's next rollout of setup diverge ("workspace" or "non-finite")

Every check runs the shared scripted grasps of :mod:`prefgrasp_scene.testing.grasps` on library objects, so a fake
backend, a broken scene or an engine that does not honour the protocol fails them. A check that cannot hold on a
backend is declared in ``expected_failures = {"check_name": "reason"}`` and reported as a strict xfail.

The contract (:mod:`prefgrasp_scene.grasp`, :mod:`~prefgrasp_scene.outcome`,
:mod:`~prefgrasp_scene.contacts`): ``execute(setup, omega, record=False, seed=None)`` returns a
:class:`~prefgrasp_core.interfaces.Trajectory` with :data:`GRASP_TRAJECTORY_KEYS`; a hand link *touches* the object as
the outcome module defines it, and ``contacts_*`` count touching links (not contact points); contact points lie on the
object's surface with outward normals in the world frame; a start with the hand inside the object or the table, a
non-finite omega, a degenerate quaternion and a diverging simulation raise instead of returning an outcome.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from prefgrasp_core.errors import InvalidData, InvalidRollout
from prefgrasp_core.interfaces import Trajectory
from prefgrasp_core.testing import SimulatorChecks

from ..contacts import CONTACT_KEYS, MAX_PER_LINK, MAX_POINTS, contacts_from_trajectory
from ..grasp import GraspSetup, Timings
from ..objects import default_library
from ..outcome import SUMMARY_KEYS, GraspSummary, outcome_features
from ..rest_poses import lying_pose, placement
from ..shapes import quat_angle, quat_to_matrix
from .grasps import grasp, side_omega, top_omega

__all__ = ["GRASP_TRAJECTORY_KEYS", "GraspSimulatorChecks"]

GRASP_TRAJECTORY_KEYS = SUMMARY_KEYS + CONTACT_KEYS + ("palm_pos_grasp", "palm_pos_lift", "touching_links_lift")
_VECTOR_SHAPES = {
    "object_pos_start": (3,),
    "object_quat_start": (4,),
    "object_pos_grasp": (3,),
    "object_quat_grasp": (4,),
    "object_pos_lift": (3,),
    "object_quat_lift": (4,),
    "palm_pos_grasp": (3,),
    "palm_pos_lift": (3,),
}


def _capsule_distance(point, pose, shape) -> float:
    """Distance of a world point to the axis segment of a capsule owned by a body at ``pose`` (pos 3, quat 4)."""
    R, t = quat_to_matrix(pose[3:]), pose[:3]
    centre = R @ np.asarray(shape.pos) + t
    axis = R @ quat_to_matrix(shape.quat)[:, 2]
    h = shape.size[1]
    s = np.clip(np.dot(point - centre, axis), -h, h)
    return float(np.linalg.norm(point - (centre + s * axis)))


class GraspSimulatorChecks(SimulatorChecks):
    """Needs ``make_simulator()`` (may return a shared instance) and ``break_the_engine(sim, setup, monkeypatch,
    how)`` with ``how`` in {"workspace", "non-finite"}: patch ``sim`` (a fresh instance from
    ``make_other_simulator()``) or its backend module so that its next rollout of ``setup`` throws the object out of
    the workspace, or makes the state non-finite. Optional: ``make_other_simulator()`` (a new, independent
    instance; default: ``make_simulator()``), ``surface_margin`` (m, the engine's collision margin)."""

    surface_margin: ClassVar[float] = 0.0

    def make_setup(self):
        bottle = default_library().get("bottle")
        return GraspSetup(bottle, "power"), side_omega(bottle)

    def make_other_simulator(self):
        return self.make_simulator()

    def break_the_engine(self, sim, setup, monkeypatch, how: str) -> None:
        raise NotImplementedError(
            "give break_the_engine(monkeypatch, how) to check divergence detection, or declare "
            "'test_divergence_raises_instead_of_an_outcome' in expected_failures with the reason"
        )

    @pytest.fixture
    def sim(self):
        return self.make_simulator()

    @pytest.fixture
    def library(self):
        return default_library()

    # -- the contract ------------------------------------------------------------------------------------------
    def test_trajectory_keys_shapes_and_types(self, sim, library):
        bottle = library.get("bottle")
        traj = sim.execute(GraspSetup(bottle, "power"), side_omega(bottle), record=True)
        assert isinstance(traj, Trajectory)
        missing = [k for k in GRASP_TRAJECTORY_KEYS if k not in traj]
        assert not missing, f"the trajectory lacks {missing}"
        for key, shape in _VECTOR_SHAPES.items():
            v = np.asarray(traj[key])
            assert v.shape == shape and v.dtype == np.float64 and np.all(np.isfinite(v)), key
        for key in ("contacts_grasp", "contacts_lift"):
            assert isinstance(traj[key], (int, np.integer)) and traj[key] >= 0, key
        n = len(traj["contact_links_grasp"])
        assert np.asarray(traj["contact_links_grasp"]).dtype.kind == "i"
        assert np.shape(traj["contact_points_grasp"]) == (n, 3) == np.shape(traj["contact_normals_grasp"])
        assert np.allclose(np.linalg.norm(traj["contact_normals_grasp"], axis=1), 1.0, atol=1e-6)
        assert float(traj["lift_height"]) == pytest.approx(0.15)
        for q in ("object_quat_start", "object_quat_lift"):
            assert np.linalg.norm(traj[q]) == pytest.approx(1.0, abs=1e-6)
        GraspSummary.from_trajectory(traj)  # accepted by the outcome module
        f = traj.frames
        assert f and f["bodies"][0] == "palm" and f["bodies"][-1] == "object"
        assert f["poses"].shape == (len(f["times"]), len(f["bodies"]), 7)
        assert np.allclose(f["poses"][-1, -1, :3], traj["object_pos_lift"], atol=1e-9)

    def test_contact_counts_are_touching_links(self, sim, library):
        bottle = library.get("bottle")
        _, lifted, traj = grasp(sim, bottle, "power", side_omega(bottle))
        links = np.asarray(traj["contact_links_grasp"])
        assert lifted and traj["contacts_grasp"] == len(np.unique(links))
        assert np.bincount(links).max() <= MAX_PER_LINK and len(links) <= MAX_POINTS
        assert traj["contacts_lift"] == len(np.unique(traj["touching_links_lift"]))
        assert 0 in traj["touching_links_lift"]  # the palm takes part in a power grasp

    def test_pinch_contacts_lie_on_both_fingertips_and_the_box(self, sim, library):
        box = library.get("small_box")
        rec = sim.execute(GraspSetup(box, "pinch"), top_omega(box))
        names = {sim.hand.link_names[i] for i in rec["contact_links_grasp"]}
        assert names == {"thumb_distal", "index_distal"} and rec["contacts_grasp"] == 2
        c = contacts_from_trajectory(rec, sim.hand.link_names)  # object frame: half-width 17.5 mm, 40 mm tall
        m = self.surface_margin
        assert np.allclose(np.abs(c.points[:, 0]), 0.0175 + m / 2, atol=0.002 + m / 2)
        assert np.all(np.abs(c.points[:, 1]) < 0.0175 + m) and np.all((c.points[:, 2] > 0) & (c.points[:, 2] < 0.04))
        assert np.allclose(c.normals[:, 0], np.sign(c.points[:, 0]), atol=0.02)
        assert c.finger_contact("thumb").point[0] < 0 < c.finger_contact("index").point[0]  # top_omega's layout

    def test_contact_points_lie_on_the_fingertip_surfaces(self, sim, library):
        """Against the fingertip capsules, posed as recorded nearest to the end of the squeeze."""
        box = library.get("small_box")
        rec = sim.execute(GraspSetup(box, "pinch"), top_omega(box), record=True)
        f = rec.frames
        frame = int(np.argmin(np.abs(np.asarray(f["times"]) - Timings().phase_ends()["squeeze"])))
        for i, p in zip(rec["contact_links_grasp"], rec["contact_points_grasp"]):
            name = sim.hand.link_names[i]
            shape = sim.hand.link(name).shapes[0]
            d = _capsule_distance(p, f["poses"][frame, f["bodies"].index(name)], shape)
            assert shape.size[0] - 0.002 - self.surface_margin < d < shape.size[0] + 0.0005 + self.surface_margin, (
                name,
                d,
            )

    def test_recorded_frames_are_link_frames(self, sim, library):
        bottle = library.get("bottle")
        traj = sim.execute(GraspSetup(bottle, "power"), side_omega(bottle), record=True)
        f = traj.frames
        assert len(f["bodies"]) == len(sim.hand.link_names) + 1 and np.all(np.diff(f["times"]) > 0)
        assert np.allclose(np.linalg.norm(f["poses"][:, :, 3:], axis=2), 1.0)
        assert np.allclose(f["poses"][-1, 0, :3], traj["palm_pos_lift"], atol=1e-6)
        # the index finger's root sits on the palm's distal edge: link frames, not inertial frames, are recorded
        palm_R = quat_to_matrix(f["poses"][0, 0, 3:])
        root = f["poses"][0, 0, :3] + palm_R @ np.array(sim.hand.link("index_proximal").pos)
        assert np.allclose(f["poses"][0, f["bodies"].index("index_proximal"), :3], root, atol=1e-5)

    def test_power_contacts_are_on_the_bottle_with_outward_normals(self, sim, library):
        bottle = library.get("bottle")
        _, lifted, traj = grasp(sim, bottle, "power", side_omega(bottle))
        c = contacts_from_trajectory(traj, sim.hand.link_names)
        side = c.points[:, 2] < 0.13  # the cylindrical part, radius 33 mm
        r = np.hypot(c.points[side, 0], c.points[side, 1])
        assert lifted and side.sum() >= 4
        assert np.allclose(r, 0.033 + self.surface_margin / 2, atol=0.002 + self.surface_margin / 2)
        radial = c.points[side, :2] / r[:, None]
        assert np.all(np.einsum("ij,ij->i", c.normals[side, :2], radial) > 0.95)

    def test_no_contacts_reported_when_the_hand_misses(self, sim, library):
        bottle = library.get("bottle")
        _, lifted, traj = grasp(sim, bottle, "power", side_omega(bottle, shift=(-0.1, 0.0, 0.0)))
        assert not lifted and traj["contacts_grasp"] == 0 and np.shape(traj["contact_points_grasp"]) == (0, 3)
        assert len(contacts_from_trajectory(traj, sim.hand.link_names)) == 0

    # -- physics sanity (the grasping issue's scripted lift tests) --------------------------------------------------
    def test_power_grasp_lifts_a_bottle(self, sim, library):
        s, lifted, traj = grasp(sim, library.get("bottle"), "power", side_omega(library.get("bottle")))
        o = outcome_features(s)
        assert lifted and s.contacts_lift >= 4
        assert o[1] == pytest.approx(0.15, abs=0.02) and o[0] < 0.03  # rose with the hand, stayed under it
        assert np.allclose(traj["palm_pos_lift"] - traj["palm_pos_grasp"], [0, 0, 0.15], atol=0.01)  # drive holds

    def test_pinch_lifts_a_small_box_with_two_tips(self, sim, library):
        box = library.get("small_box")
        _, lifted, traj = grasp(sim, box, "pinch", top_omega(box))
        assert lifted and {sim.hand.link_names[i] for i in traj["touching_links_lift"]} == {
            "thumb_distal",
            "index_distal",
        }

    @pytest.mark.parametrize("name,gtype", [("bottle", "power"), ("small_box", "pinch")])
    def test_grasp_10cm_away_does_not_lift(self, sim, library, name, gtype):
        obj = library.get(name)
        if gtype == "power":
            omega = side_omega(obj, shift=(-0.1, 0.0, 0.0))
        else:
            omega = top_omega(obj, shift=(0.0, 0.0, 0.1))
        s, lifted, _ = grasp(sim, obj, gtype, omega)
        assert not lifted and s.contacts_grasp == 0 and abs(outcome_features(s)[1]) < 0.005

    @pytest.mark.parametrize("name,gtype", [("bottle", "power"), ("small_box", "pinch")])
    def test_open_fingers_do_not_lift(self, sim, library, name, gtype):
        obj = library.get(name)
        omega = side_omega(obj) if gtype == "power" else top_omega(obj)
        s, lifted, _ = grasp(sim, obj, gtype, omega, open_fingers=True)
        assert not lifted and abs(outcome_features(s)[1]) < 0.01

    def test_object_rests_on_the_table_without_the_hand(self, sim, library):
        bottle = library.get("bottle")
        s, _, _ = grasp(sim, bottle, "power", side_omega(bottle, shift=(-0.3, 0.0, 0.0)))
        assert -5e-4 < s.object_pos_start[2] < 5e-4 + self.surface_margin  # soft contacts sink a little
        assert np.allclose(s.object_pos_start[:2], 0.0, atol=1e-4)
        assert np.allclose(s.object_pos_lift, s.object_pos_start, atol=1e-4)

    def test_a_lying_rod_rests_on_its_side_without_the_hand(self, sim, library):
        """A rod in its stable lying pose (:mod:`~prefgrasp_scene.rest_poses`, turned 0.5 rad): the backend places
        it with the setup's full orientation, on the table, and it stays there."""
        rod = library.get("rod")
        rest = lying_pose(rod)
        assert rest is not None
        pos, quat = placement(rest, (0.02, -0.01, 0.0), 0.5)
        setup = GraspSetup(rod, "pinch", tuple(pos), 0.5, object_orientation=tuple(quat))
        traj = sim.execute(setup, top_omega(rod, shift=(0.0, 0.0, 0.2)))
        s = GraspSummary.from_trajectory(traj)
        assert np.allclose(s.object_pos_start[:2], pos[:2], atol=1e-3)
        assert abs(s.object_pos_start[2] - pos[2]) < 1e-3 + self.surface_margin  # on the table, not in it
        assert quat_angle(s.object_quat_start, quat) < 0.02  # lying, turned as set
        axis = quat_to_matrix(s.object_quat_lift)[:, 2]
        assert abs(axis[2]) < 0.05 and abs(np.arctan2(axis[1], axis[0]) - 0.5) < 0.05  # still lying along 0.5 rad
        assert np.allclose(s.object_pos_lift, s.object_pos_start, atol=2e-3)

    def test_heavier_object_slips_out_of_a_pinch(self, sim, library):
        box = library.get("small_box")
        _, light, _ = grasp(sim, box.with_mass(0.05), "pinch", top_omega(box))
        s, heavy, _ = grasp(sim, box.with_mass(1.0), "pinch", top_omega(box))
        assert light and not heavy and outcome_features(s)[1] < 0.02

    def test_heavier_bottle_slips_out_of_a_power_grasp(self, sim, library):
        bottle = library.get("bottle")
        _, light, _ = grasp(sim, bottle, "power", side_omega(bottle))
        _, heavy, _ = grasp(sim, bottle.with_mass(4.0), "power", side_omega(bottle))
        assert light and not heavy

    def test_lower_friction_drops_the_pinched_box(self, sim, library):
        box = library.get("small_box")
        _, grip, _ = grasp(sim, box, "pinch", top_omega(box))
        _, slip, _ = grasp(sim, box.with_friction(0.1), "pinch", top_omega(box))
        assert grip and not slip

    def test_power_grasp_does_not_hold_a_thin_rod_but_medium_wrap_does(self, sim, library):
        rod = library.get("rod")
        _, power, _ = grasp(sim, rod, "power", side_omega(rod))
        _, wrap, _ = grasp(sim, rod, "medium_wrap", side_omega(rod))
        assert wrap and not power

    # -- determinism and refusals ------------------------------------------------------------------------------
    def test_identical_across_seeds_and_instances(self, sim, library):
        box = library.get("small_box")
        a = sim.execute(GraspSetup(box, "pinch"), top_omega(box), seed=1)
        other = self.make_other_simulator()
        try:
            b = other.execute(GraspSetup(box, "pinch"), top_omega(box), seed=2)
        finally:
            if other is not sim and hasattr(other, "close"):
                other.close()
        assert a.keys() == b.keys()
        for key in a:
            assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key

    def test_quaternion_is_normalised_before_use(self, sim, library):
        box = library.get("small_box")
        w = top_omega(box)
        scaled = w.copy()
        scaled[6:] *= 3.0
        a = sim.execute(GraspSetup(box, "pinch"), w)
        b = sim.execute(GraspSetup(box, "pinch"), scaled)
        assert np.allclose(a["object_pos_lift"], b["object_pos_lift"], atol=1e-9)

    @pytest.mark.parametrize("quat", [[0, 0, 0, 0], [np.nan, 1, 0, 0]])
    def test_bad_quaternion_refused(self, sim, library, quat):
        bottle = library.get("bottle")
        w = side_omega(bottle)
        w[6:] = quat
        with pytest.raises(InvalidData):
            sim.execute(GraspSetup(bottle, "power"), w)

    def test_setup_must_be_a_grasp_setup(self, sim, library):
        with pytest.raises(InvalidData):
            sim.execute(("bottle", "power"), side_omega(library.get("bottle")))

    def test_a_start_inside_the_object_is_refused(self, sim, library):
        bottle = library.get("bottle")
        w = side_omega(bottle)
        w[0:3] = [0.0, 0.0, 0.1]  # pre-grasp palm centre on the bottle's axis
        with pytest.raises(InvalidRollout, match="inside the object"):
            sim.execute(GraspSetup(bottle, "power"), w)

    def test_a_start_inside_the_table_is_refused(self, sim, library):
        box = library.get("small_box")
        w = top_omega(box)
        w[0:3] = [0.2, 0.2, 0.0]  # palm centre on the table top, far from the box
        with pytest.raises(InvalidRollout, match="inside the table"):
            sim.execute(GraspSetup(box, "pinch"), w)

    @pytest.mark.parametrize("how", ["workspace", "non-finite"])
    def test_divergence_raises_instead_of_an_outcome(self, library, monkeypatch, tmp_path, how):
        monkeypatch.chdir(tmp_path)  # engines may write logs to the working directory
        bottle = library.get("bottle")
        setup = GraspSetup(bottle, "power")
        sim = self.make_other_simulator()
        try:
            self.break_the_engine(sim, setup, monkeypatch, how)
            with pytest.raises(InvalidRollout):
                sim.execute(setup, side_omega(bottle))
        finally:
            if hasattr(sim, "close") and sim is not self.make_simulator():
                sim.close()
