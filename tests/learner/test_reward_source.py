"""``reward_source = "true-reward"``: the reference learner that learns from the task's true reward, asking nothing."""

import json

import numpy as np
import pytest
from learner_test_helpers import toy_learner

from prefgrasp_core.config import parse_config
from prefgrasp_core.errors import ConfigError
from prefgrasp_core.learner.estimation import DualEstimation, TrueRewardEstimation
from prefgrasp_core.runs.events import read_events


def test_the_default_learns_from_preferences(tmp_path, short):
    assert parse_config(short).reward_source == "preferences"
    assert type(toy_learner(tmp_path, short).estimation) is DualEstimation


def test_true_reward_with_the_no_orm_baseline_is_refused(short):
    with pytest.raises(ConfigError, match="reward_source"):
        parse_config(dict(short, reward_source="true-reward", use_outcome_model=False))
    with pytest.raises(ConfigError, match="reward_source"):
        parse_config(dict(short, reward_source="oracle"))


def test_policies_learn_from_the_true_rewards_and_nothing_is_asked(tmp_path, short):
    learner = toy_learner(tmp_path, dict(short, reward_source="true-reward"))
    assert type(learner.estimation) is TrueRewardEstimation
    seen: list[tuple[np.ndarray, np.ndarray]] = []

    def record(k, update):
        def wrapped(S, W, R):
            items = learner.data.option_items(k)[-learner.cfg.schedule.policy_window :]
            truth = np.array([learner.rollouts[learner.data.items[i].rollout].true_reward for i in items])
            seen.append((np.asarray(R, float), truth))
            return update(S, W, R)

        return wrapped

    learner.initialise()
    for k, policy in learner.policies.items():
        policy.update = record(k, policy.update)
    for _ in range(short["rollouts"]):
        learner.step()
    assert len(seen) >= 4  # both options updated, more than once
    for R, truth in seen:  # the outcome model's predictions would not equal Eq. 4.6 / the toy's true reward
        np.testing.assert_array_equal(R, truth)
    assert learner.n_queries == 0
    events = read_events(tmp_path / "events.jsonl")
    assert not [e for e in events if e["type"] in ("query", "answer", "no_query")]
    # the context-parameter models regress the true rewards: at their training points they are close to them
    for k, model in learner.estimation.parameter_models.items():
        items = learner.data.option_items(k)
        S, W = learner.data.contexts_and_motions(items)
        mean, _ = model.predict(np.hstack([S, W]))
        truth = learner.estimation.outcome_reward(items)
        assert np.corrcoef(mean, truth)[0, 1] > 0.9


def test_a_true_reward_run_completes(tmp_path, short, run):
    run(dict(short, reward_source="true-reward", rollouts=10), tmp_path / "run")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["queries"] == 0 and summary["init_queries"] == 0 and summary["rollouts"] == 10
