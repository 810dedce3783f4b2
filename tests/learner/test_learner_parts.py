"""The learner's parts on the toy task: the reward-estimation strategy, the query view, the toy task itself."""

import numpy as np
import pytest
from learner_test_helpers import toy_learner

from prefgrasp_core.config import ActiveConfig
from prefgrasp_core.errors import InvalidData
from prefgrasp_core.interfaces import GlobalContext, QueryScheme, QueryView
from prefgrasp_core.learner import DualEstimation, JointPreferenceEstimation
from prefgrasp_core.learner.gate import QueryGate
from prefgrasp_core.runs.events import read_events
from prefgrasp_core.testing import TaskChecks, toy


class TestToyTask(TaskChecks):
    def make_task(self):
        return toy.ToyTask()


def test_toy_optimum_is_the_closed_form():
    task = toy.ToyTask()
    rng = np.random.default_rng(0)
    for s in (0.1, 0.45, 0.9):
        ctx = GlobalContext(key="g", features=np.array([s]))
        local = task.candidates(ctx, 0, 1, rng)[0]
        for k in range(2):
            best = task.true_reward(task.execute(0, ctx, local, k, task.best_motion(k, s)))
            assert best == pytest.approx(task.best_rewards(ctx)[k], abs=1e-12)
            for _ in range(20):  # no motion does better
                omega = task.best_motion(k, s) + 0.3 * rng.standard_normal(2)
                assert task.true_reward(task.execute(0, ctx, local, k, omega)) <= best + 1e-12
        assert task.correct_options(ctx) == {0 if s < 0.5 else 1}


def test_toy_switches():
    task = toy.ToyTask(toy.ToyConfig(infeasible_option=1, feasible_above=0.2, invalid_every=3, invalid_offset=1))
    ctx = task.sample_global_context(np.random.default_rng(0))
    local = task.candidates(ctx, 0, 1, None)[0]
    assert task.is_feasible(ctx, local, 0, np.array([-5.0, 0.0]))
    assert not task.is_feasible(ctx, local, 1, np.array([0.1, 0.0]))
    assert task.is_feasible(ctx, local, 1, np.array([0.3, 0.0]))
    assert [task.execute(i, ctx, local, 0, np.zeros(2)).valid for i in range(4)] == [True, False, True, True]


@pytest.mark.parametrize("use_outcome_model, strategy", [(True, DualEstimation), (False, JointPreferenceEstimation)])
def test_the_config_picks_the_reward_estimation(tmp_path, short, use_outcome_model, strategy):
    learner = toy_learner(tmp_path, dict(short, use_outcome_model=use_outcome_model))
    assert type(learner.estimation) is strategy
    learner.initialise()
    features = learner.data.item_matrix()
    first = learner.rollouts[learner.data.items[0].rollout]
    if use_outcome_model:
        assert features.shape[1] == learner.task.outcome_dim and np.array_equal(features[0], first.outcome)
        assert set(learner.estimation.parameter_models) == {0, 1}
    else:  # z = (k, scaled s, scaled omega)
        assert features.shape[1] == 1 + learner.task.context_dim + learner.task.param_dim
        assert features[0, 0] == first.option
        centre, scale = learner.estimation.z_scale
        assert np.allclose(scale[0], learner.policies[0].context_scale)
        assert np.allclose(features[0, 1:], (np.concatenate([first.local.s, first.omega]) - centre) / scale)
    mean, var = learner.estimation.predict_reward(0, np.array([[0.3]]), np.zeros((1, 2)))
    assert mean.shape == (1,) and var.shape == (1,) and var[0] >= 0
    meta, _ = learner.state()
    assert "outcome_model" in meta and len(meta["parameter_models"]) == (2 if use_outcome_model else 0)


def test_query_schemes_see_a_read_only_view(tmp_path, short):
    learner = toy_learner(tmp_path, short)
    seen = []

    class Recording(QueryScheme):
        def partner(self, new, candidates, view, rng):
            seen.append((new, list(candidates), view))
            return candidates[-1]

    learner.query_scheme = Recording()
    learner.initialise()
    assert seen and all(isinstance(view, QueryView) for _, _, view in seen)
    for new, candidates, view in seen:
        assert view.n_items == new + 1 and candidates == list(range(new))
        assert list(view.item_options) == [it.option for it in learner.data.items[: new + 1]]
    new, candidates, view = seen[-1]
    assert np.array_equal(view.outcome_reward(candidates), learner.estimation.outcome_reward(candidates))
    assert view.information_gain(new, 0) == learner.estimation.information_gain(new, 0)
    assert not hasattr(view, "data") and not hasattr(view, "oracle")


def test_unknown_options_are_refused(tmp_path, short):
    with pytest.raises(InvalidData, match="do not exist"):
        toy_learner(tmp_path, dict(short, options=[0, 2]))


BEST_OF_3 = {"type": "best-of-k", "k": 3, "pool": 10}


def test_a_best_of_3_answer_is_k_minus_1_pairs(tmp_path, short):
    learner = toy_learner(tmp_path, dict(short, query=BEST_OF_3, rollouts=6))
    learner.initialise()
    for _ in range(6):
        learner.step()
    learner.log.close()
    events = read_events(tmp_path / "events.jsonl")
    item_of = {it.rollout: i for i, it in enumerate(learner.data.items)}
    answers = {e["query"]: e["answer"] for e in events if e["type"] == "answer"}
    expected, sizes = [], []
    for e in (e for e in events if e["type"] == "query"):
        shown = e.get("items", [e["first"], e["second"]])
        assert shown[:2] == [e["first"], e["second"]]
        sizes.append(len(shown))
        items = [item_of[r] for r in shown]
        answer = answers[e["query"]]
        best = items[{"first": 0, "second": 1}.get(answer, answer)]
        expected += [(best, other) for other in items if other != best]
    assert sizes[0] == 2 and set(sizes[1:]) == {3}  # the second item has one stored item to be compared with
    assert any(isinstance(a, int) and a == 2 for a in answers.values())  # the third rollout won at least once
    assert learner.data.pairs == expected and len(expected) == 1 + 2 * (len(sizes) - 1)


def test_the_gate_of_k_items_sums_the_comparisons_of_the_first(tmp_path, short):
    def gain(a, b, criterion=None):
        return 10.0 * a + b

    gate = QueryGate(ActiveConfig(criterion="laplace-kl", threshold=0.1), gain, lambda items: np.zeros(len(items)), len)
    assert gate.information((5, 1)) == 51.0
    assert gate.information((5, 1, 4)) == 51.0 + 54.0
    gate = QueryGate(ActiveConfig(criterion="mutual-information"), gain, lambda items: np.zeros(len(items)), len)
    assert gate.information((5, 1, 4)) == pytest.approx((51.0 + 54.0) / np.log(2))


@pytest.mark.parametrize("question", [(3,), (3, 3), (3, 7), (3, -1), "ab"])
def test_a_scheme_asking_a_bad_question_is_refused(tmp_path, short, question):
    learner = toy_learner(tmp_path, short)

    class Bad(QueryScheme):
        def partner(self, new, candidates, view, rng):
            return None

        def question(self, new, candidates, view, rng):
            return question

    learner.query_scheme = Bad()
    with pytest.raises(InvalidData, match="returned"):
        learner.initialise()


def test_the_view_gives_the_joint_predictive(tmp_path, short):
    learner = toy_learner(tmp_path, short)
    seen = []

    class Recording(QueryScheme):
        def partner(self, new, candidates, view, rng):
            seen.append((new, view))
            return candidates[-1]

    learner.query_scheme = Recording()
    learner.initialise()
    new, view = seen[-1]
    mean, cov = view.predictive([0, 3, new])
    m, v = learner.estimation.preference_model.predict(learner.data.item_matrix()[[0, 3, new]])
    np.testing.assert_allclose(mean, m, rtol=1e-10)
    np.testing.assert_allclose(np.diag(cov), v, rtol=1e-8)
    assert cov.shape == (3, 3) and np.allclose(cov, cov.T) and view.answer_noise > 0


def _gate(**active):
    """A QueryGate with a fake information gain (0.1 nats for every pair) and fake rewards (item index)."""
    items = [10]
    scores = {"flip": False}

    def reward(idx):
        r = np.asarray(idx, float)
        return -r if scores["flip"] else r

    gate = QueryGate(ActiveConfig(**active), lambda a, b, criterion=None: 0.1, reward, lambda: items[0])
    return gate, items, scores


def test_gate_decisions_in_order():
    gate, _, _ = _gate(criterion="laplace-kl", threshold=0.2, max_rollouts_between=3, budget=2)
    decisions = []
    for _ in range(8):
        gate.rollout_done("learn")
        d = gate.decide((1, 0), "learn")
        decisions.append(d.reason)
        if d.ask:
            gate.asked("learn")
    assert decisions == ["below_threshold", "below_threshold", "max_gap"] * 2 + ["budget"] * 2
    assert gate.decide((1, 0), "init").reason == "always"  # the initial questions are not limited
    assert gate.to_dict() == {
        "learning_questions": 2,
        "rollouts_since_question": 2,
        "stable_checks": 0,
        "stable": False,
        "last_tau": None,
    }


def test_gate_stability_check_resets_when_the_ranking_changes():
    gate, items, scores = _gate(criterion="always", stop_when_stable={"window": 4, "tau": 0.9, "checks": 2})
    gate.model_changed("learn")  # first check: only keeps the window
    assert gate.stable_checks == 0 and not gate.stable
    for _ in range(2):
        items[0] += 1
        gate.model_changed("learn")
    assert gate.last_tau == 1.0 and gate.stable and gate.decide((1, 0), "learn").reason == "stable"
    scores["flip"] = True  # the model now ranks the items the other way round
    gate.model_changed("learn")
    assert gate.last_tau == -1.0 and not gate.stable and gate.decide((1, 0), "learn").ask
    gate.model_changed("learn")
    gate.model_changed("init")  # the initial answers never count
    assert gate.stable_checks == 1
