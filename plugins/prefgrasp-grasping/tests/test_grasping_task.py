"""The grasping task: conformance, demonstrations, feasibility, the simulator lookup and the initial policy."""

import numpy as np
import pytest
from pydantic import ValidationError

from grasping_test_helpers import REGISTRY, make_task
from prefgrasp_core.errors import (
    ConfigError,
    DependencyNotInstalled,
    InvalidData,
    InvalidRollout,
    NoCandidates,
    PluginNotFound,
)
from prefgrasp_core.testing import TaskChecks
from prefgrasp_grasping.task import KNOWN_OBJECTS, GraspingConfig, GraspingTask
from prefgrasp_scene.grasp import GRASP_TYPES


class TestGraspingTask(TaskChecks):
    def make_task(self):
        return make_task()

    def valid_omega(self, task, option, local):
        # the first option's initial mean on the sampled object; conformance checks rollouts, not success
        return np.asarray(task.initial_policy(option)[0], float)


def test_twelve_demonstrations_per_type_on_its_two_known_objects(task):
    for k, gtype in enumerate(GRASP_TYPES):
        demos = task.demonstrations(k)
        assert len(demos) == 12
        names = {c.key for c, _, _ in demos}
        assert names == {o.name for o in task.library.known(gtype)} and len(names) == 2
        for ctx, local, w in demos:
            assert local.s.shape == (12,) and w.shape == (10,)
            assert np.isclose(np.linalg.norm(w[6:]), 1.0)
            assert task.is_feasible(ctx, local, k, w), (gtype, ctx.key, local.info)


@pytest.mark.parametrize("name", KNOWN_OBJECTS)
def test_every_known_object_is_lifted_by_a_demonstration(task, demo_rollouts, name):
    k = GRASP_TYPES.index(task.library.get(name).grasp_type)
    mine = [r for r in demo_rollouts[k] if r.context.key == name]
    assert len(mine) == 6 and all(r.valid for r in mine)
    lifted = [r.local.info["demo"] for r in mine if r.success]
    print(f"{name}: {len(lifted)}/6 {GRASP_TYPES[k]} demonstrations lift it: {lifted}")
    assert lifted, f"no {GRASP_TYPES[k]} demonstration lifts {name!r}: outcomes {[r.outcome.tolist() for r in mine]}"


def test_demonstrations_are_rewarded_above_a_failed_grasp(task, demo_rollouts):
    for rollouts in demo_rollouts.values():
        rewards = [task.true_reward(r) for r in rollouts]
        assert min(rewards) > 3.0  # c1 = 3 for the lift plus a positive contact term


def test_initial_policy_is_centred_on_the_demonstrations(task):
    for k in range(task.n_options):
        W = np.stack([w for _, _, w in task.demonstrations(k)])
        mean, cov = task.initial_policy(k)
        assert np.allclose(mean, W.mean(axis=0))
        assert np.all(np.diag(cov) >= np.var(W, axis=0, ddof=1) - 1e-12)


def test_initial_policy_mean_lifts_each_known_object_of_its_type(task):
    rng = np.random.default_rng(0)
    for k, gtype in enumerate(GRASP_TYPES):
        mean, _ = task.initial_policy(k)
        for obj in task.library.known(gtype):
            ctx = task.context_for(obj)
            r = task.execute(0, ctx, task.candidates(ctx, k, 1, rng)[0], k, mean)
            assert r.success, (gtype, obj.name)


def test_feasibility_rejects_a_palm_below_the_table(task):
    ctx, local, w = task.demonstrations(1)[0]
    low = w.copy()
    low[2] = low[5] = 0.01
    assert not task.is_feasible(ctx, local, 1, low)


def test_feasibility_rejects_an_approach_through_the_object(task):
    ctx, local, w = task.demonstrations(1)[0]
    through = w.copy()
    through[0:3] = w[3:6] + [0.12, 0.0, 0.0]  # pre-grasp on the far side: the path crosses the bottle
    assert not task.is_feasible(ctx, local, 1, through)
    inside = w.copy()
    inside[3:6] = [0.0, 0.0, 0.08]  # grasp pose at the bottle's axis
    assert not task.is_feasible(ctx, local, 1, inside)


def test_feasibility_is_false_not_an_error_for_bad_quaternions(task):
    ctx, local, w = task.demonstrations(0)[0]
    bad = w.copy()
    bad[6:] = 0.0
    assert not task.is_feasible(ctx, local, 0, bad)


def test_zero_quaternion_rollout_is_a_clear_error(task):
    ctx, local, w = task.demonstrations(0)[0]
    bad = w.copy()
    bad[6:] = 0.0
    with pytest.raises(InvalidData, match="zero norm"):
        task.execute(0, ctx, local, 0, bad)


def test_candidates_touch_the_object_surface(task):
    rng = np.random.default_rng(2)
    for k in range(task.n_options):
        for obj in task.library.known(GRASP_TYPES[k]):
            ctx = task.context_for(obj)
            for c in task.candidates(ctx, k, 4, rng):
                thumb, index = c.s[0:3], c.s[6:9]
                placed = task.placed(obj)
                assert placed.penetration(np.stack([thumb, index]), np.full(2, 1e-4)) == pytest.approx(1e-4, abs=1e-6)
                assert np.dot(c.s[3:6], c.s[9:12]) < -0.5  # opposing normals
                assert c.matching_error >= 0


def test_candidates_match_error_prefers_the_intended_type(task):
    """Lowest mean matching error for the object's own type; a type with no candidate that fits it (NoCandidates:
    the learner leaves it out there) counts as an infinite error."""
    rng = np.random.default_rng(3)

    def mean_error(ctx, k):
        try:
            return np.mean([c.matching_error for c in task.candidates(ctx, k, 5, rng)])
        except NoCandidates:
            return np.inf

    for obj in task.library.known():
        ctx = task.context_for(obj)
        errs = [mean_error(ctx, k) for k in range(3)]
        assert int(np.argmin(errs)) == GRASP_TYPES.index(obj.grasp_type), (obj.name, errs)


def test_correct_option_is_the_objects_type(task):
    for obj in task.library.known():
        assert task.correct_options(task.context_for(obj)) == {GRASP_TYPES.index(obj.grasp_type)}


def test_contexts_cover_the_configured_objects(task):
    ctxs = task.evaluation_contexts(12, np.random.default_rng(0))
    assert sorted({c.key for c in ctxs}) == sorted(KNOWN_OBJECTS)
    pinch = task.initial_contexts(0, 10, np.random.default_rng(0), [0, 1, 2])
    assert {c.key for c in pinch} <= {"small_box", "small_cylinder"}


FAMILIAR = ["dice", "marker_cap", "spool", "mug", "ball", "jar", "vase", "large_can", "book", "candle", "tube"]


def test_random_demonstration_objects_are_configured_objects_of_the_type_and_seeded():
    a = make_task(objects=FAMILIAR, demo_objects="random", demo_seed=1)
    b = GraspingTask(GraspingConfig(objects=FAMILIAR, demo_objects="random", demo_seed=1), REGISTRY)
    seen = set()
    for k, gtype in enumerate(GRASP_TYPES):
        objs = [o.name for o in a.demo_objects(gtype)]
        assert len(set(objs)) == 2 and all(a.library.get(n).grasp_type == gtype and n in FAMILIAR for n in objs)
        assert objs == [o.name for o in b.demo_objects(gtype)]
        assert len(a.demonstrations(k)) == 12
        seen |= {
            tuple(
                sorted(
                    o.name
                    for o in GraspingTask(
                        GraspingConfig(objects=FAMILIAR, demo_objects="random", demo_seed=seed), REGISTRY
                    ).demo_objects("power")
                )
            )
            for seed in range(6)
        }
    assert len(seen) > 1  # the seed changes the assignment
    assert "mug" not in {
        o.name
        for s in range(6)
        for o in GraspingTask(
            GraspingConfig(objects=FAMILIAR, demo_objects="random", demo_seed=s), REGISTRY
        ).demo_objects("power")
    }  # handle in the way


def test_demonstration_objects_by_name_are_checked():
    with pytest.raises(ConfigError, match="two objects of each grasp type"):
        GraspingTask(GraspingConfig(objects=FAMILIAR, demo_objects=["dice", "jar"]), REGISTRY).demonstrations(0)
    named = ["dice", "spool", "jar", "ball", "book", "tube"]
    t = GraspingTask(GraspingConfig(objects=FAMILIAR, demo_objects=named), REGISTRY)
    assert [o.name for o in t.demo_objects("pinch")] == ["dice", "spool"]
    with pytest.raises(ConfigError, match="cannot be shown"):
        t.demo_objects("power")  # two of the ball's side-grasp variants start inside it


def test_unknown_object_in_config_is_a_config_error():
    with pytest.raises(ConfigError, match="Did you mean 'bottle'"):
        GraspingTask(GraspingConfig(objects=["botle"]), REGISTRY)


def test_unknown_simulator_names_the_installed_ones():
    with pytest.raises(PluginNotFound, match="mujoco"):
        GraspingTask({"simulator": {"type": "mujocoo"}}, REGISTRY)
    with pytest.raises(PluginNotFound, match=r"^task\.simulator\.type: no simulator named 'mujocoo'.*Did you mean"):
        GraspingTask({"simulator": "mujocoo"}, REGISTRY)
    with pytest.raises(ValidationError, match="no simulator named 'mujocoo'"):  # a model built directly
        GraspingConfig(simulator="mujocoo")


def test_a_known_backend_that_is_not_installed_gives_the_pip_command():
    """REGISTRY holds only mujoco: pybullet is a known plugin (registry.toml) that this registry lacks."""
    with pytest.raises(
        DependencyNotInstalled,
        match=r"task.simulator.type: .*pip install plugins/prefgrasp-scene plugins/prefgrasp-sim-pybullet",
    ):
        GraspingTask({"simulator": {"type": "pybullet"}}, REGISTRY)


def test_simulator_params_are_validated_by_the_backend_model():
    with pytest.raises(
        ConfigError,
        match=r"task\.simulator\.timestep: Input should be greater than 0 \(simulator "
        r"'mujoco', from ",
    ):
        GraspingTask({"simulator": {"type": "mujoco", "timestep": -1.0}}, REGISTRY)


def test_familiar_objects_run(task):
    t = make_task(
        objects=["mug", "book", "small_bowl", "pb_duck"] if "pb_duck" in task.library else ["mug", "book", "small_bowl"]
    )
    """Every familiar object runs with its own type, or where that type has no candidate fitting it (the book's
    15 cm across is wider than the medium wrap closes on) with the first side grasp that has."""
    rng = np.random.default_rng(0)
    for ctx in t.evaluation_contexts(len(t.objects), rng):
        own = GRASP_TYPES.index(t.library.get(ctx.key).grasp_type)
        for k in [own] + [j for j in (1, 2) if j != own]:
            try:
                local = t.candidates(ctx, k, 1, rng)[0]
                break
            except NoCandidates:
                assert ctx.key == "book", ctx.key
        r = t.execute(0, ctx, local, k, t.initial_policy(k)[0])
        assert r.valid and r.outcome.shape == (3,) and np.isfinite(t.true_reward(r))


def test_a_hand_starting_inside_the_object_is_not_simulated(task):
    """The initial pinch policy is made for 4-cm objects: at a 21-cm bottle its pre-grasp pose lies inside the
    bottle. Such a start is refused (MuJoCo would push the bottle out of the hand into the closing fingers)."""
    bottle = task.context_for(task.library.get("bottle"))
    ctx, local, w = task.demonstrations(0)[0]
    inside = w.copy()
    inside[0:3] = [0.0, 0.0, 0.1]  # the pre-grasp palm centre on the bottle's axis
    assert task.starts_inside(bottle, 0, inside) and not task.starts_inside(ctx, 0, w)
    r = task.execute(0, bottle, local, 0, inside)
    assert not r.valid and r.success is False and np.all(np.isnan(r.outcome)) and "inside" in r.info["error"]
    with pytest.raises(InvalidRollout, match="inside the object"):
        task.simulator.execute(task.setup_for(bottle, 0), inside)
    in_table = w.copy()
    in_table[0:3] = [0.3, 0.3, 0.0]  # away from the object, palm in the table top
    assert task.starts_inside(ctx, 0, in_table)
    with pytest.raises(InvalidRollout, match="inside the table"):
        task.simulator.execute(task.setup_for(ctx, 0), in_table)
