"""Objects at random poses (``task.poses``): the default pose is today's, learning and evaluation poses come from
their own streams and lie in the ranges, candidates, feasibility and the simulator follow the context's pose, bad
ranges are refused naming the field."""

from pathlib import Path

import numpy as np
import pytest

from grasping_test_helpers import REGISTRY, make_task
from prefgrasp_core.config import load_config
from prefgrasp_core.errors import ConfigError
from prefgrasp_grasping.scripted import DEMO_VARIANTS, scripted_grasp
from prefgrasp_grasping.task import KNOWN_OBJECTS, GraspingTask
from prefgrasp_scene.grasp import GRASP_TYPES

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
POSES = {"x": (-0.06, 0.06), "y": (-0.06, 0.06), "yaw": (-0.785, 0.785)}


@pytest.fixture(scope="module")
def posed():
    return make_task(poses=POSES)


def _in_ranges(ctx):
    x, y, z, yaw = ctx.features[:4]
    return abs(x) <= 0.06 and abs(y) <= 0.06 and z == 0.0 and abs(yaw) <= 0.785


def test_default_pose_is_the_nominal_one_and_draws_nothing_more(task):
    rng, ref = np.random.default_rng(5), np.random.default_rng(5)
    ctx = task.sample_global_context(rng)
    obj = task.objects[int(ref.integers(len(task.objects)))]
    assert ctx.key == obj.name and "pose" not in ctx.info
    assert ctx.features.tolist() == [0.0, 0.0, 0.0, 0.0, *obj.extents]
    assert rng.random() == ref.random()  # the stream moved by the object draw only


def test_default_rollout_outcome_is_todays(task):
    # recorded with the code before random poses existed (same context, candidate and omega)
    ctx = task.sample_global_context(np.random.default_rng(5))
    k = next(iter(task.correct_options(ctx)))
    cand = task.candidates(ctx, k, 2, np.random.default_rng(1))[0]
    assert ctx.key == "rod" and cand.s[:3].tolist() == [0.0005506486477461214, -0.01592750573023105, 0.0856222574236449]
    r = task.execute(0, ctx, cand, k, task.initial_policy(k)[0])
    assert r.success and r.outcome.tolist() == [0.00868035800898522, 0.14992987226552276, 0.1614327171947833]


def test_learning_and_evaluation_poses_come_from_their_streams_and_lie_in_the_ranges(posed):
    learn = [posed.sample_global_context(np.random.default_rng([0, i])) for i in range(20)]
    again = [posed.sample_global_context(np.random.default_rng([0, i])) for i in range(20)]
    tests = posed.evaluation_contexts(24, np.random.default_rng(1))
    assert all(_in_ranges(c) for c in learn + tests)
    assert [c.features.tolist() for c in learn] == [c.features.tolist() for c in again]
    for c in learn + tests:
        assert c.info["pose"] == c.features[:4].tolist()
    poses = np.array([c.features[[0, 1, 3]] for c in learn + tests])
    assert len({tuple(p) for p in poses}) == len(poses)  # every context its own pose
    assert np.ptp(poses[:, 0]) > 0.06 and np.ptp(poses[:, 2]) > 0.6  # spread over the ranges, not a fixed offset
    assert sorted({c.key for c in tests}) == sorted(o.name for o in posed.objects)
    # the evaluation's permutation first, then one pose per context, all from the evaluation rng
    rng = np.random.default_rng(1)
    order = rng.permutation(len(posed.objects))
    first = posed.config.poses.draw(rng)
    assert tests[0].key == posed.objects[order[0]].name and tests[0].features[[0, 1, 3]] == pytest.approx(first)


def test_global_contexts_and_demonstrations_stay_at_the_nominal_pose(posed):
    assert all(c.features[:4].tolist() == [0.0, 0.0, 0.0, 0.0] for c in posed.global_contexts())
    assert all(c.features[:4].tolist() == [0.0, 0.0, 0.0, 0.0] for c, _, _ in posed.demonstrations(1))


def test_candidates_at_a_drawn_pose_touch_the_object_there(posed):
    rng = np.random.default_rng(4)
    for k in range(posed.n_options):
        for obj in posed.library.known(GRASP_TYPES[k]):
            ctx = posed.context_for(obj, rng)
            assert np.linalg.norm(ctx.features[:2]) > 0.01 or abs(ctx.features[3]) > 0.1
            here, nominal = posed.placed(obj, ctx), posed.placed(obj)
            for c in posed.candidates(ctx, k, 4, rng):
                contacts = np.stack([c.s[0:3], c.s[6:9]])
                assert here.penetration(contacts, np.full(2, 1e-4)) == pytest.approx(1e-4, abs=1e-6)
                assert np.dot(c.s[3:6], c.s[9:12]) < -0.5
                # the approach turns with the object: its yaw offset plus the candidate's small spread
                assert abs(c.info["yaw"] - ctx.features[3]) < 5 * posed.config.candidate_yaw_std
            if np.linalg.norm(ctx.features[:2]) > 0.01:
                assert nominal.penetration(contacts, np.full(2, 1e-4)) != pytest.approx(1e-4, abs=1e-6)


def _planned(task, ctx, gtype):
    """The first demonstration variant of ``gtype`` planned for the object at the context's pose."""
    pos, yaw = task.pose_of(ctx)
    planner = scripted_grasp(gtype, **DEMO_VARIANTS[gtype][2], yaw=yaw)
    return planner.plan(task.placed(task.object_for(ctx), ctx), pos)


def test_a_shifted_object_is_lifted_by_a_grasp_planned_for_its_pose(task):
    obj = task.library.get("bottle")
    k = GRASP_TYPES.index(obj.grasp_type)
    shifted = task.context_for(obj)
    shifted = type(shifted)(key=shifted.key, features=shifted.features.copy(), info=dict(shifted.info))
    shifted.features[[0, 1, 3]] = [0.05, -0.04, 0.6]
    omega, s = _planned(task, shifted, obj.grasp_type)
    assert task.is_feasible(shifted, None, k, omega)
    r = task.execute(0, shifted, None, k, omega)
    assert r.valid and r.success, r.info
    # the simulator placed the object at the context's pose: the grasp planned at the nominal pose misses it there
    nominal_omega, _ = _planned(task, task.context_for(obj), obj.grasp_type)
    miss = task.execute(1, shifted, None, k, nominal_omega)
    assert not miss.success


@pytest.mark.parametrize(
    ("poses", "field"),
    [
        ({"x": [0.05, -0.05]}, "task.poses.x: .*lo <= hi"),
        ({"yaw": [0.0, 4.0]}, r"task.poses.yaw: .*\[-pi, pi\]"),
        ({"y": [-0.2, 0.0]}, "poses.y = .* more than 0.15 m"),
        ({"z": [0.0, 0.1]}, "task.poses.z"),
    ],
)
def test_bad_ranges_are_refused_naming_the_field(poses, field):
    with pytest.raises(ConfigError, match=field):
        GraspingTask({"include_extras": False, "poses": poses}, registry=REGISTRY)


def test_ranges_count_from_the_nominal_position():
    with pytest.raises(ConfigError, match="poses.x"):
        GraspingTask({"include_extras": False, "object_pos": [0.1, 0.0, 0.0], "poses": {"x": [0.0, 0.06]}}, REGISTRY)
    ok = GraspingTask({"include_extras": False, "poses": {"x": [0.0, 0.06]}, "object_pos": [0.05, 0, 0]}, REGISTRY)
    ctx = ok.sample_global_context(np.random.default_rng(0))
    assert 0.05 <= ctx.features[0] <= 0.11 and ctx.features[1] == 0.0 and ctx.features[3] == 0.0


def test_the_example_draws_poses_within_6_cm_and_45_degrees():
    cfg, raw = load_config(EXAMPLES / "grasp_poses.toml")
    task = GraspingTask({k: v for k, v in raw["task"].items() if k != "type"}, registry=REGISTRY)
    assert cfg.evaluation.contexts == 24 and [o.name for o in task.objects] == KNOWN_OBJECTS
    ctxs = task.evaluation_contexts(cfg.evaluation.contexts, np.random.default_rng(0))
    assert all(_in_ranges(c) and "pose" in c.info for c in ctxs)


def test_antipodal_candidates_follow_a_drawn_pose(posed):
    from prefgrasp_candidates_antipodal.generator import AntipodalCandidates

    rng = np.random.default_rng(7)
    obj = posed.library.get("bar")
    ctx = posed.context_for(obj, rng)
    assert np.linalg.norm(ctx.features[:2]) > 0.01
    here, nominal = posed.placed(obj, ctx), posed.placed(obj)
    cands = AntipodalCandidates().generate(posed, ctx, GRASP_TYPES.index("medium_wrap"), 5, rng)
    assert cands
    for c in cands:
        contacts = np.stack([c.s[0:3], c.s[6:9]])
        # on the surface at the drawn pose (the cloud's sampling spacing, not the exact faces), off it at the nominal
        assert abs(here.penetration(contacts, np.zeros(2))) < 2e-3
        assert abs(nominal.penetration(contacts, np.zeros(2))) > 2e-3
