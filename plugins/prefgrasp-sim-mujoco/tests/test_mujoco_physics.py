"""Physics sanity: checks that a fake backend (or a broken scene) would fail."""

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


def test_pinch_lifts_a_small_box_with_two_tips(sim, library):
    box = library.get("small_box")
    s, lifted, traj = grasp(sim, box, "pinch", top_omega(box))
    assert lifted
    hand_links = sim.hand.link_names
    touching = {hand_links[i] for i in traj["touching_links_lift"]}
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


def test_heavier_object_slips_out_of_a_pinch(sim, library):
    box = library.get("small_box")
    _, light, _ = grasp(sim, box.with_mass(0.05), "pinch", top_omega(box))
    s, heavy, _ = grasp(sim, box.with_mass(1.0), "pinch", top_omega(box))
    assert light and not heavy and outcome_features(s)[1] < 0.02


def test_heavier_bottle_slips_out_of_a_power_grasp(sim, library):
    bottle = library.get("bottle")
    _, light, _ = grasp(sim, bottle, "power", side_omega(bottle))
    _, heavy, _ = grasp(sim, bottle.with_mass(4.0), "power", side_omega(bottle))
    assert light and not heavy


def test_lower_friction_drops_the_pinched_box(sim, library):
    box = library.get("small_box")
    _, lifted, _ = grasp(sim, box.with_friction(0.1), "pinch", top_omega(box))
    assert not lifted


def test_power_grasp_does_not_hold_a_thin_rod_but_medium_wrap_does(sim, library):
    rod = library.get("rod")
    _, power, _ = grasp(sim, rod, "power", side_omega(rod))
    _, wrap, _ = grasp(sim, rod, "medium_wrap", side_omega(rod))
    assert wrap and not power


def test_repeated_rollouts_are_identical(sim, library):
    bottle = library.get("bottle")
    a = sim.execute(GraspSetup(bottle, "power"), side_omega(bottle), seed=1)
    b = sim.execute(GraspSetup(bottle, "power"), side_omega(bottle), seed=2)
    for key in a:
        assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key


def test_quaternion_is_normalised_before_use(sim, library):
    bottle = library.get("bottle")
    w = side_omega(bottle)
    scaled = w.copy()
    scaled[6:] *= 3.0
    a = sim.execute(GraspSetup(bottle, "power"), w)
    b = sim.execute(GraspSetup(bottle, "power"), scaled)
    assert np.allclose(a["object_pos_lift"], b["object_pos_lift"], atol=1e-9)


@pytest.mark.parametrize("quat", [[0, 0, 0, 0], [np.nan, 1, 0, 0]])
def test_bad_quaternion_refused(sim, library, quat):
    bottle = library.get("bottle")
    w = side_omega(bottle)
    w[6:] = quat
    with pytest.raises(InvalidData):
        sim.execute(GraspSetup(bottle, "power"), w)


def test_divergence_raises_instead_of_an_outcome(library, tmp_path, monkeypatch):
    from prefgrasp_sim_mujoco.backend import MujocoGraspSimulator

    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working directory
    sim = MujocoGraspSimulator()
    bottle = library.get("bottle")
    setup = GraspSetup(bottle, "power")
    cm = sim.model_for(setup)  # make the finger servos absurdly stiff: MuJoCo blows up and resets silently
    cm.model.actuator_gainprm[:, 0] = 1e9
    cm.model.actuator_biasprm[:, 1] = -1e9
    cm.model.actuator_forcerange[:] = [-1e12, 1e12]
    with pytest.raises(InvalidRollout, match="diverged"):
        sim.execute(setup, side_omega(bottle))


def test_setup_must_be_a_grasp_setup(sim, library):
    with pytest.raises(InvalidData):
        sim.execute(("bottle", "power"), side_omega(library.get("bottle")))
