"""Physics sanity (the MuJoCo backend's checks, where they hold in PyBullet): checks a fake backend would fail."""

import numpy as np
import pytest
from prefgrasp_core.testing.grasps import grasp, side_omega, top_omega

from prefgrasp_core.errors import InvalidData, InvalidRollout
from prefgrasp_core.scene.grasp import GraspSetup
from prefgrasp_core.scene.outcome import outcome_features


def test_power_grasp_lifts_a_bottle(sim, library):
    s, lifted, traj = grasp(sim, library.get("bottle"), "power", side_omega(library.get("bottle")))
    assert lifted and s.contacts_lift >= 4
    o = outcome_features(s)
    assert o[1] == pytest.approx(0.15, abs=0.02) and o[0] < 0.03  # rose with the hand, stayed under it
    assert 0 in traj["touching_links_lift"]  # the palm takes part in a power grasp
    assert np.allclose(traj["palm_pos_lift"] - traj["palm_pos_grasp"], [0, 0, 0.15], atol=0.01)  # the drive holds


def test_pinch_lifts_a_small_box_with_two_tips(sim, library):
    box = library.get("small_box")
    s, lifted, traj = grasp(sim, box, "pinch", top_omega(box))
    assert lifted
    touching = {sim.hand.link_names[i] for i in traj["touching_links_lift"]}
    assert touching == {"thumb_distal", "index_distal"}


@pytest.mark.parametrize("name,gtype,make", [("bottle", "power", side_omega), ("small_box", "pinch", top_omega)])
def test_grasp_10cm_away_does_not_lift(sim, library, name, gtype, make):
    obj = library.get(name)
    away = np.array([-0.1, 0.0, 0.0]) if gtype == "power" else np.array([0.0, 0.0, 0.1])
    s, lifted, _ = grasp(sim, obj, gtype, make(obj, shift=away))
    assert not lifted and s.contacts_grasp == 0 and abs(outcome_features(s)[1]) < 0.005


@pytest.mark.parametrize("name,gtype,make", [("bottle", "power", side_omega), ("small_box", "pinch", top_omega)])
def test_open_fingers_do_not_lift(sim, library, name, gtype, make):
    obj = library.get(name)
    s, lifted, _ = grasp(sim, obj, gtype, make(obj), open_fingers=True)
    assert not lifted and abs(outcome_features(s)[1]) < 0.01


def test_object_rests_on_the_table_without_the_hand(sim, library):
    bottle = library.get("bottle")  # mesh pieces carry PyBullet's 1 mm URDF collision margin
    s, _, _ = grasp(sim, bottle, "power", side_omega(bottle, shift=(-0.3, 0.0, 0.0)))
    assert -1e-4 < s.object_pos_start[2] < 0.0015 and np.allclose(s.object_pos_start[:2], 0.0, atol=1e-4)
    assert np.allclose(s.object_pos_lift, s.object_pos_start, atol=1e-4)


def test_heavier_object_slips_out_of_a_pinch(sim, library):
    box = library.get("small_box")
    _, light, _ = grasp(sim, box.with_mass(0.05), "pinch", top_omega(box))
    s, heavy, _ = grasp(sim, box.with_mass(1.0), "pinch", top_omega(box))
    assert light and not heavy and outcome_features(s)[1] < 0.02


def test_heavier_bottle_slips_out_of_a_power_grasp(sim, library):
    bottle = library.get("bottle")
    _, heavy, _ = grasp(sim, bottle.with_mass(4.0), "power", side_omega(bottle))
    assert not heavy  # the 0.3 kg bottle is lifted (test_power_grasp_lifts_a_bottle)


def test_lower_friction_drops_the_pinched_box(sim, library):
    box = library.get("small_box")
    _, lifted, _ = grasp(sim, box.with_friction(0.1), "pinch", top_omega(box))
    assert not lifted


def test_power_grasp_does_not_hold_a_thin_rod_but_medium_wrap_does(sim, library):
    rod = library.get("rod")
    _, power, _ = grasp(sim, rod, "power", side_omega(rod))
    _, wrap, _ = grasp(sim, rod, "medium_wrap", side_omega(rod))
    assert wrap and not power


def test_repeated_rollouts_are_identical_across_seeds_and_instances(sim, library):
    from prefgrasp_sim_pybullet.backend import PyBulletGraspSimulator

    box = library.get("small_box")
    a = sim.execute(GraspSetup(box, "pinch"), top_omega(box), seed=1)
    other = PyBulletGraspSimulator()  # its own physics server
    try:
        b = other.execute(GraspSetup(box, "pinch"), top_omega(box), seed=2)
    finally:
        other.close()
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key


def test_quaternion_is_normalised_before_use(sim, library):
    box = library.get("small_box")
    w = top_omega(box)
    scaled = w.copy()
    scaled[6:] *= 3.0
    a = sim.execute(GraspSetup(box, "pinch"), w)
    b = sim.execute(GraspSetup(box, "pinch"), scaled)
    assert np.allclose(a["object_pos_lift"], b["object_pos_lift"], atol=1e-9)


@pytest.mark.parametrize("quat", [[0, 0, 0, 0], [np.nan, 1, 0, 0]])
def test_bad_quaternion_refused(sim, library, quat):
    bottle = library.get("bottle")
    w = side_omega(bottle)
    w[6:] = quat
    with pytest.raises(InvalidData):
        sim.execute(GraspSetup(bottle, "power"), w)


@pytest.mark.parametrize("weight,match", [([1e5, 0.0, 0.0], "left the workspace"), ([np.nan] * 3, "non-finite")])
def test_divergence_raises_instead_of_an_outcome(sim, library, monkeypatch, weight, match):
    """An exploding simulation, forced by a wrong force on the object: thrown away, or NaN everywhere."""
    import prefgrasp_sim_pybullet.backend as backend

    init = backend._Scene.__init__

    def broken(self, *args, **kw):
        init(self, *args, **kw)
        self.weight = weight

    monkeypatch.setattr(backend._Scene, "__init__", broken)
    bottle = library.get("bottle")
    with pytest.raises(InvalidRollout, match=match):
        sim.execute(GraspSetup(bottle, "power"), side_omega(bottle))


def test_a_start_inside_the_object_is_refused(sim, library):
    bottle = library.get("bottle")
    w = side_omega(bottle)
    w[0:3] = [0.0, 0.0, 0.1]  # pre-grasp palm centre on the bottle's axis
    with pytest.raises(InvalidRollout, match="inside the object"):
        sim.execute(GraspSetup(bottle, "power"), w)


def test_a_start_inside_the_table_is_refused(sim, library):
    box = library.get("small_box")
    w = top_omega(box)
    w[0:3] = [0.2, 0.2, 0.0]  # palm centre on the table top, far from the box
    with pytest.raises(InvalidRollout, match="inside the table"):
        sim.execute(GraspSetup(box, "pinch"), w)


def test_setup_must_be_a_grasp_setup(sim, library):
    with pytest.raises(InvalidData):
        sim.execute(("bottle", "power"), side_omega(library.get("bottle")))
