"""Task candidates that fit the object: side contacts a graspable pair for the type, a type without any left out."""

import numpy as np
import pytest

from grasping_test_helpers import make_task
from prefgrasp_core.components.candidates import TaskCandidates
from prefgrasp_core.errors import NoCandidates
from prefgrasp_grasping.candidate_fit import APERTURE_RANGE, side_pair_misfit
from prefgrasp_grasping.geometry import PlacedObject
from prefgrasp_grasping.scripted import SideGrasp
from prefgrasp_scene.grasp import GRASP_TYPES, GraspSetup, make_local_context
from prefgrasp_scene.objects import cylinder
from prefgrasp_scene.outcome import GraspSummary, lift_flag

POWER, WRAP = GRASP_TYPES.index("power"), GRASP_TYPES.index("medium_wrap")


def _pair(width, tilt=0.0, turn=0.0):
    """Contacts ``width`` apart along y, normals tilted up by ``tilt`` and the index normal turned by ``turn`` (rad)."""
    n_t = [0.0, -np.cos(tilt), np.sin(tilt)]
    n_i = [np.sin(turn) * np.cos(tilt), np.cos(turn) * np.cos(tilt), np.sin(tilt)]
    return make_local_context([0, -width / 2, 0.1], n_t, [0, width / 2, 0.1], n_i)


def test_a_pair_fits_only_when_opposed_horizontal_and_within_the_aperture():
    assert side_pair_misfit(_pair(0.066), "power") is None
    assert side_pair_misfit(_pair(0.066, tilt=0.3), "power") == "normals not horizontal"
    assert side_pair_misfit(_pair(0.066, turn=0.6), "power") == "normals not opposed"
    assert side_pair_misfit(_pair(0.03), "power").startswith("width outside")
    assert side_pair_misfit(_pair(0.03), "medium_wrap") is None
    assert side_pair_misfit(_pair(0.15), "medium_wrap").startswith("width outside")


def test_power_candidates_on_the_bottle_stay_off_its_shoulder():
    """The bottle's body ends at 0.13 m, its shoulder (tilted normals) follows: no candidate may sit there."""
    task = make_task(fit_candidates=True)
    ctx = task.context_for(task.library.get("bottle"))
    cands = task.candidates(ctx, POWER, 40, np.random.default_rng(3))
    assert len(cands) == 40
    for c in cands:
        assert side_pair_misfit(c.s, "power") is None
        assert c.s[2] <= 0.13 + 1e-9 and c.s[8] <= 0.13 + 1e-9


def test_a_type_with_no_fitting_candidate_is_left_out_with_the_reason():
    """The 3.2 cm rod is narrower than any power grasp closes on: the generator refuses the type for it, by name."""
    task = make_task(fit_candidates=True)
    ctx = task.context_for(task.library.get("rod"))
    with pytest.raises(NoCandidates, match=r"no power candidate fits 'rod' \(40 draws; width outside"):
        TaskCandidates().generate(task, ctx, POWER, 5, np.random.default_rng(0))
    assert TaskCandidates().generate(task, ctx, WRAP, 5, np.random.default_rng(0))


@pytest.mark.parametrize(
    ("gtype", "inside", "outside"),
    [("power", APERTURE_RANGE["power"][0] + 0.004, APERTURE_RANGE["power"][0] - 0.006), ("medium_wrap", 0.10, 0.12)],
)
def test_the_aperture_range_separates_lifted_from_dropped_cylinders(gtype, inside, outside):
    """The bounds of APERTURE_RANGE are measured: the scripted side grasp lifts a cylinder just inside and drops
    one just outside."""
    task = make_task(fit_candidates=True)
    lifted = {}
    for diameter in (inside, outside):
        obj = cylinder(f"fit_{gtype}_{diameter:.3f}", gtype, diameter / 2, 0.16, 0.15)
        omega, _ = SideGrasp().plan(PlacedObject(obj), (0.0, 0.0, 0.0))
        traj = task.simulator.execute(GraspSetup(obj, gtype, timings=task.timings), omega)
        lifted[diameter] = lift_flag(GraspSummary.from_trajectory(traj))
    assert lifted == {inside: True, outside: False}


def test_without_fit_candidates_the_plain_draws_stay():
    """Off (the default): n draws, a power candidate on the rod too — the results measured before the fit."""
    task = make_task()
    ctx = task.context_for(task.library.get("rod"))
    assert len(task.candidates(ctx, POWER, 5, np.random.default_rng(0))) == 5
