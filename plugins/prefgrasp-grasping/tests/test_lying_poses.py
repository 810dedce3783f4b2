"""Objects lying on their side (``task.poses.lying``): the pose goes through the context, the placement and the
simulator; side grasps come from above across the lying object's axis, the pinch across its short side; the
standing demonstrations transfer through the grasp frame; off by default."""

import numpy as np
import pytest

from grasping_test_helpers import REGISTRY, make_task
from prefgrasp_core.errors import ConfigError
from prefgrasp_core.interfaces import Rollout
from prefgrasp_grasping.candidate_fit import side_pair_misfit
from prefgrasp_grasping.task import GraspingTask
from prefgrasp_grasping.webui import GraspRenderer
from prefgrasp_scene.grasp import GRASP_TYPES, parse_omega
from prefgrasp_scene.shapes import quat_angle, quat_to_matrix

POSES = {"x": (-0.05, 0.05), "y": (-0.05, 0.05), "yaw": (-0.7, 0.7)}
LYING = {**POSES, "lying": 1.0}
PINCH, POWER, WRAP = (GRASP_TYPES.index(t) for t in ("pinch", "power", "medium_wrap"))


@pytest.fixture(scope="module")
def lying():
    return make_task(poses=LYING, omega_frame="grasp", objects=["rod", "bar", "can", "small_ball"], fit_candidates=True)


def _lying_context(task, name, seed=0):
    return task.context_for(task.library.get(name), np.random.default_rng(seed))


def test_no_lying_by_default_and_no_extra_draw():
    """Without ``lying`` a drawn pose is today's: 7 features, three draws."""
    task, rng, ref = make_task(poses=POSES), np.random.default_rng(4), np.random.default_rng(4)
    ctx = task.context_for(task.library.get("rod"), rng)
    dx, dy, dyaw = ref.uniform([-0.05, -0.05, -0.7], [0.05, 0.05, 0.7])
    assert ctx.features[:4].tolist() == [dx, dy, 0.0, dyaw] and ctx.features.size == 7 and "lying" not in ctx.info
    assert rng.random() == ref.random()
    assert task.rest_of(ctx).standing and task.setup_for(ctx, 0).object_orientation is None


def test_a_lying_context_carries_its_orientation_and_rests_on_the_table(lying):
    ctx = _lying_context(lying, "rod")
    assert ctx.info["lying"] and ctx.features.size == 11
    rest = lying.rest_of(ctx)
    assert not rest.standing and np.allclose(ctx.features[7:], rest.quat)
    setup = lying.setup_for(ctx, WRAP)
    R = quat_to_matrix(setup.object_quat())
    verts = np.asarray(lying.library.get("rod").mesh().vertices) @ R.T + setup.object_pos
    assert verts[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    assert abs(R[2, 2]) < 0.1  # its axis horizontal
    assert lying.placed(lying.library.get("rod"), ctx).rotation == pytest.approx(R)
    assert "lying" in lying.context_words(ctx)


def test_a_ball_never_lies(lying):
    ctx = _lying_context(lying, "small_ball")
    assert ctx.info["lying"] is False and lying.rest_of(ctx).standing and ctx.features.size == 11


def test_side_candidates_come_from_above_across_the_axis_and_the_pinch_across_the_short_side(lying):
    ctx = _lying_context(lying, "can", seed=2)
    axis = lying.placed(lying.library.get("can"), ctx).rotation[:, 2]
    for k in (POWER, WRAP, PINCH):
        for c in lying.candidates(ctx, k, 5, np.random.default_rng(k)):
            across = c.s[6:9] - c.s[0:3]
            assert abs(across @ axis) < 0.02 and abs(across[2]) < 0.02  # across the axis, level, up to the drawn tilt
            assert np.linalg.norm(across) == pytest.approx(0.066, abs=0.004)  # a 24-sided polygon, tilted
            if k != PINCH:
                assert side_pair_misfit(c.s, GRASP_TYPES[k]) is None
                world = parse_omega(lying.world_omega(c, lying.initial_policy(k)[0], ctx, k))
                approach = quat_to_matrix(world.quat)[:, 2]  # the palm's normal
                assert approach[2] < -0.9 and world.pre[2] > world.grasp[2] + 0.05  # from above


def test_the_pinch_of_a_flat_object_closes_across_its_short_side():
    task = make_task(objects=["matchbox"], fit_candidates=True)  # 5 x 3.5 x 2 cm standing
    for c in task.candidates(task.context_for(task.library.get("matchbox")), PINCH, 5, np.random.default_rng(0)):
        assert np.linalg.norm(c.s[6:9] - c.s[0:3]) == pytest.approx(0.035, abs=0.004)


@pytest.mark.parametrize(("name", "k"), [("rod", PINCH), ("bar", PINCH), ("can", WRAP), ("can", POWER)])
def test_the_standing_demonstrations_lift_lying_objects(lying, name, k):
    """MuJoCo: the initial policy's mean (the exact standing demonstrations, through the grasp frame) lifts a lying
    object, per type, at four drawn poses (the power grasp at three of four: on some the can rolls in the hand)."""
    lifted = []
    for seed in range(4):
        ctx = _lying_context(lying, name, seed)
        assert ctx.info["lying"]
        local = lying.candidates(ctx, k, 1, np.random.default_rng(seed))[0]
        lifted.append(lying.execute(0, ctx, local, k, lying.initial_policy(k)[0]).success)
    assert sum(lifted) >= (3 if k == POWER else 4), lifted


def test_the_replay_of_a_lying_rollout_shows_it_lying(lying):
    """The web oracle's replay, recorded or simulated again, starts with the object in its lying orientation."""
    ctx = _lying_context(lying, "rod")
    local = lying.candidates(ctx, PINCH, 1, np.random.default_rng(0))[0]
    r = lying.execute(3, ctx, local, PINCH, lying.initial_policy(PINCH)[0], record=True)
    bare = Rollout(index=r.index, option=r.option, context=r.context, local=r.local, omega=r.omega, outcome=r.outcome)
    renderer = GraspRenderer()
    own, again = renderer.rollout(lying, r), renderer.rollout(lying, bare)
    np.testing.assert_allclose(again["poses"], own["poses"], atol=1e-5)
    start = np.asarray(own["poses"], float)[0, -1]
    setup = lying.setup_for(ctx, PINCH)
    np.testing.assert_allclose(start[:3], setup.object_pos, atol=2e-3)
    assert quat_angle(start[3:], setup.object_quat()) < 0.02


def test_lying_is_a_probability():
    with pytest.raises(ConfigError, match=r"lying"):
        GraspingTask({"poses": {**POSES, "lying": 1.5}}, REGISTRY)


@pytest.mark.parametrize("generator", ["antipodal", "icp"])
def test_generators_that_place_objects_standing_refuse_a_lying_one(lying, generator):
    import prefgrasp_candidates_antipodal.generator as antipodal
    import prefgrasp_candidates_icp.generator as icp

    world = {"antipodal": antipodal._world, "icp": icp._world}[generator]
    ctx = _lying_context(lying, "rod")
    with pytest.raises(ConfigError, match=r"task.poses.lying"):
        world(ctx.features)
    assert world(make_task(poses=POSES).context_for(lying.library.get("rod"), np.random.default_rng(0)).features)


def test_learning_contexts_include_each_object_lying_where_it_can(lying):
    """With ``poses.lying`` the policies' task contexts (``learner.policy_contexts = "task"``) cover both rest poses:
    every presented object standing at the nominal pose, and lying there where it has a stable lying pose."""
    contexts = lying.learning_contexts()
    standing = [c.key for c in contexts if lying.rest_of(c).standing]
    lying_keys = [c.key for c in contexts if not lying.rest_of(c).standing]
    assert standing == ["rod", "bar", "can", "small_ball"] and lying_keys == ["rod", "bar", "can"]
    assert all(c.info.get("lying") for c in contexts if c.key in lying_keys and not lying.rest_of(c).standing)
    flat = make_task(poses=POSES, omega_frame="grasp", objects=["rod", "bar"])
    assert [c.key for c in flat.learning_contexts()] == ["rod", "bar"]
