"""Learning rollouts' motion parameters picked by the reward model among policy draws (``learner.omega_choice``)."""

from __future__ import annotations

import numpy as np
import pytest
from learner_test_helpers import toy_learner

from prefgrasp_core.config import parse_config
from prefgrasp_core.learner.omega_choice import ucb_omega
from prefgrasp_core.runs.events import read_events

TARGET = np.array([0.8, -0.4])


class _Gaussian:
    """pi(omega | s) = N(0, I) (d_omega = 2), whatever s."""

    def mean_action(self, S):
        return np.zeros((len(S), 2))

    def sample(self, S, rng):
        return rng.normal(size=(len(S), 2))


def _predict(k, S, W):
    """A reward model that knows the reward is best at TARGET (and is sure of it)."""
    return -np.sum((W - TARGET) ** 2, axis=1), np.zeros(len(W))


def _draws(seed, n=8, widen=1.5):
    return widen * np.random.default_rng(seed).normal(size=(n, 2))


def test_the_best_scored_draw_of_the_widened_policy_is_executed():
    omega = ucb_omega(_Gaussian(), _predict, 0, np.zeros(3), lambda w: True, np.random.default_rng(0), 8, 1.5, 4.0)
    draws = _draws(0)
    best = draws[np.argmin(np.sum((draws - TARGET) ** 2, axis=1))]
    assert omega == pytest.approx(best)
    # the policy's own draw (what Algorithm 1 executes) is farther from what the reward model rates best
    assert np.linalg.norm(omega - TARGET) < np.linalg.norm(np.random.default_rng(0).normal(size=2) - TARGET)


def test_uncertainty_counts_with_beta_and_infeasible_draws_are_never_chosen():
    draws = _draws(1)
    uncertain = int(np.argmax(np.sum((draws - TARGET) ** 2, axis=1)))  # the worst mean, but unknown

    def predict(k, S, W):
        mu, _ = _predict(k, S, W)
        var = np.where(np.all(np.isclose(W, draws[uncertain]), axis=1), 1e6, 0.0)
        return mu, var

    rng = lambda: np.random.default_rng(1)  # noqa: E731
    assert ucb_omega(_Gaussian(), predict, 0, np.zeros(3), lambda w: True, rng(), 8, 1.5, 4.0) == pytest.approx(
        draws[uncertain]
    )
    assert ucb_omega(_Gaussian(), predict, 0, np.zeros(3), lambda w: True, rng(), 8, 1.5, 0.0) != pytest.approx(
        draws[uncertain]
    )
    feasible = lambda w: w[0] < 0.0  # noqa: E731
    picked = ucb_omega(_Gaussian(), _predict, 0, np.zeros(3), feasible, rng(), 8, 1.5, 4.0)
    assert picked[0] < 0.0
    assert ucb_omega(_Gaussian(), _predict, 0, np.zeros(3), lambda w: False, rng(), 8, 1.5, 4.0) is None


def test_learning_rollouts_use_it_and_the_initial_ones_do_not(tmp_path, short):
    """On the toy task: with the setting the executed omegas differ from the plain policy's; the initial rollouts
    (before any reward model) are the same either way."""

    def omegas(sub, learner_cfg):
        learner = toy_learner(tmp_path / sub, dict(short, learner=learner_cfg))
        learner.initialise()
        for _ in range(6):
            learner.step()
        events = [e for e in read_events(tmp_path / sub / "events.jsonl") if e["type"] == "rollout"]
        by_phase = {phase: [e["omega"] for e in events if e["phase"] == phase] for phase in ("init", "learn")}
        return by_phase["init"], by_phase["learn"]

    init_plain, learn_plain = omegas("plain", {})
    init_ucb, learn_ucb = omegas("ucb", {"omega_choice": "ucb"})
    assert init_plain == init_ucb and len(learn_ucb) == len(learn_plain) == 6
    assert learn_plain != learn_ucb


def test_bad_settings_are_refused(short):
    for bad in ({"omega_choice": "best"}, {"omega_samples": 1}, {"omega_widen": 0.0}, {"omega_beta": -1.0}):
        with pytest.raises(Exception, match="omega_"):
            parse_config(dict(short, learner=bad))
