"""The matching error as a prior that yields to evidence (``learner.matching_prior = "evidence"``)."""

from __future__ import annotations

import numpy as np
import pytest
from learner_test_helpers import toy_learner

from prefgrasp_core.components.reward_models import GPRegressionModel
from prefgrasp_core.components.upper import GPUCB, GPUCBConfig
from prefgrasp_core.config import parse_config
from prefgrasp_core.errors import ConfigError
from prefgrasp_core.interfaces import LocalContext
from prefgrasp_core.learner.matching_prior import evidence_weight, tempered_candidates
from prefgrasp_core.runs.events import read_events

FITS, MISFITS = 0, 1  # option 0: its width suits the object (d = 0.01); option 1 does not (d = 1)


class _MeanPolicy:
    def mean_action(self, S):
        return np.zeros((len(S), 2))


_POLICIES = {FITS: _MeanPolicy(), MISFITS: _MeanPolicy()}


def _cands():
    return {
        FITS: [LocalContext(s=np.array([0.0]), matching_error=0.01)],
        MISFITS: [LocalContext(s=np.array([0.0]), matching_error=1.0)],
    }


def _predictor(fits_known: bool):
    """Option FITS known to fail at the context (mean -1, 5 % of its prior variance left) or never tried; option
    MISFITS never tried (mean 2, the data mean of its successes elsewhere; its prior variance)."""

    def predict(k, S, W):
        if k == FITS:
            return np.full(len(S), -1.0 if fits_known else 0.0), np.full(len(S), 0.2 if fits_known else 4.0)
        return np.full(len(S), 2.0), np.full(len(S), 4.0)

    return predict


def _prior(k, S, W):
    return np.full(len(S), 4.0)


def _choice(predict, cands):
    upper = GPUCB(GPUCBConfig(samples=2, gamma=20.0))
    sample = lambda k, S, m, rng: np.zeros((len(S), 2))  # noqa: E731
    return upper.select(cands, predict, sample, {FITS: 50, MISFITS: 50}, np.random.default_rng(0), explore=False).option


def test_the_weight_is_the_least_share_of_prior_variance_left():
    assert evidence_weight(_cands(), _POLICIES, _predictor(True), _prior) == pytest.approx(0.05)
    assert evidence_weight(_cands(), _POLICIES, _predictor(False), _prior) == pytest.approx(1.0)
    shown = tempered_candidates(_cands(), 0.05)
    assert [c.matching_error for c in shown[MISFITS]] == [pytest.approx(0.05)]
    assert _cands()[MISFITS][0].matching_error == 1.0  # the originals untouched


def test_the_prior_decides_where_nothing_is_known_and_yields_where_its_choice_fails():
    """Eq. 3.17 with gamma = 20: the fixed prior keeps the fitting option although its rewards are known to be poor
    (-1 - 0.2 against 2 - 20); with the weight of the evidence the other option is chosen there (2 - 1 > -1)."""
    known = _predictor(True)
    assert _choice(known, _cands()) == FITS  # the thesis's fixed prior
    w = evidence_weight(_cands(), _POLICIES, known, _prior)
    assert _choice(known, tempered_candidates(_cands(), w)) == MISFITS
    unknown = _predictor(False)
    w0 = evidence_weight(_cands(), _POLICIES, unknown, _prior)
    assert _choice(unknown, tempered_candidates(_cands(), w0)) == FITS  # nothing known: the prior still decides


def test_gp_prior_variance_is_the_predictive_variance_far_from_the_data():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (30, 2))
    y = np.sin(3 * X[:, 0]) + 0.1 * rng.normal(size=30)
    model = GPRegressionModel(2).fit(X, y, rng=rng)
    at = np.vstack([X[:1], [[50.0, 50.0]]])
    prior, (_, var) = model.prior_variance(at), model.predict(at)
    assert prior[0] == pytest.approx(prior[1]) and var[1] == pytest.approx(prior[1], rel=1e-6)
    assert var[0] < 0.2 * prior[0]  # at a training point the data leave little of it
    assert model.model.prior_variance(at) == pytest.approx(prior)


def test_evidence_needs_a_model_per_option(tmp_path, short):
    """The no-outcome-model baseline has one joint model: refused before anything is collected."""
    with pytest.raises(ConfigError, match="matching_prior"):
        toy_learner(tmp_path, dict(short, use_outcome_model=False, learner={"matching_prior": "evidence"}))
    assert not (tmp_path / "events.jsonl").exists() or "rollout" not in (tmp_path / "events.jsonl").read_text()


def test_every_learning_rollout_logs_the_weight_of_its_choice(tmp_path, short):
    """The toy's initial rollouts already cover its one-dimensional context, so the weight is below 1 from the first
    learning rollout on; the demonstrations' and initial rollouts' events carry none."""
    learner = toy_learner(tmp_path, dict(short, learner={"matching_prior": "evidence"}))
    learner.initialise()
    for _ in range(20):
        learner.step()
    events = [e for e in read_events(tmp_path / "events.jsonl") if e["type"] == "rollout"]
    weights = [e["matching_weight"] for e in events if e["phase"] == "learn"]
    assert len(weights) == 20 and all(0.0 <= w < 1.0 for w in weights)
    assert not any("matching_weight" in e for e in events if e["phase"] == "init")


def test_unknown_setting_is_refused(short):
    with pytest.raises(Exception, match="matching_prior"):
        parse_config(dict(short, learner={"matching_prior": "sometimes"}))
