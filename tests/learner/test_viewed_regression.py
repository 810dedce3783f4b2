"""Context-parameter models on the task's view of s (``learner.reward_view``)."""

from __future__ import annotations

import numpy as np
import pytest
from learner_test_helpers import toy_learner

from prefgrasp_core.components.reward_models import GPRegressionModel
from prefgrasp_core.errors import ConfigError, InvalidData
from prefgrasp_core.learner.viewed_regression import ViewedRegression


def _shape_view(S):
    """s = [position (2,), width (1,)]: the reward depends on the width alone, not on where the grasp is."""
    return S[:, 2:3]


def _data(rng, n, centre):
    S = np.column_stack([rng.uniform(-0.05, 0.05, (n, 2)) + centre, rng.uniform(0.0, 1.0, n)])
    W = rng.uniform(-1.0, 1.0, (n, 1))
    y = np.sin(4 * S[:, 2]) * np.cos(2 * W[:, 0])
    return np.hstack([S, W]), y


def test_what_is_learnt_at_one_pose_holds_at_another():
    """Trained near position (0, 0), asked at (5, 5): on (s, omega) every query is far from the data (the prior's
    variance again); on (v(s), omega) the model predicts the reward there."""
    rng = np.random.default_rng(0)
    X, y = _data(rng, 40, np.zeros(2))
    Xq, yq = _data(rng, 20, np.full(2, 5.0))
    plain = GPRegressionModel(4).fit(X, y, rng=np.random.default_rng(1))
    viewed = ViewedRegression(GPRegressionModel(2), _shape_view, 3, 1).fit(X, y, rng=np.random.default_rng(1))
    (m_plain, v_plain), (m_view, v_view) = plain.predict(Xq), viewed.predict(Xq)
    assert np.all(v_plain > 0.9 * plain.prior_variance(Xq))
    assert np.all(v_view < 0.2 * viewed.prior_variance(Xq))
    assert np.sqrt(np.mean((m_view - yq) ** 2)) < 0.1 < np.sqrt(np.mean((m_plain - yq) ** 2))
    assert viewed.predict_mean(Xq) == pytest.approx(m_view)


def test_the_wrapper_is_the_inner_model_on_viewed_inputs():
    rng = np.random.default_rng(2)
    X, y = _data(rng, 25, np.zeros(2))
    viewed = ViewedRegression(GPRegressionModel(2), _shape_view, 3, 1)
    viewed.incremental, viewed.evidence_subset = True, 20
    assert (viewed.inner.incremental, viewed.inner.evidence_subset) == (True, 20)
    viewed.fit(X, y, rng=np.random.default_rng(3))
    inner = GPRegressionModel(2)
    inner.incremental, inner.evidence_subset = True, 20
    inner.fit(np.column_stack([X[:, 2], X[:, 3]]), y, rng=np.random.default_rng(3))
    Xq, _ = _data(rng, 5, np.ones(2))
    assert viewed.predict(Xq)[0] == pytest.approx(inner.predict(Xq[:, 2:])[0])
    assert viewed.input_dim == 4 and viewed.to_dict()["viewed"] is True


def test_a_view_of_the_wrong_width_is_refused():
    viewed = ViewedRegression(GPRegressionModel(2), lambda S: S[:, :2], 3, 1)
    with pytest.raises(InvalidData, match="context view"):
        viewed.fit(np.zeros((3, 4)), np.zeros(3))


def test_a_task_without_a_view_is_refused_before_anything_is_collected(tmp_path, short):
    with pytest.raises(ConfigError, match="reward_view.*policy_view"):
        toy_learner(tmp_path, dict(short, learner={"reward_view": True}))
    with pytest.raises(ConfigError, match="joint"):
        toy_learner(tmp_path, dict(short, use_outcome_model=False, learner={"reward_view": True}))
    assert not (tmp_path / "events.jsonl").exists() or "rollout" not in (tmp_path / "events.jsonl").read_text()
