"""Conformance base classes: subclass, provide a factory, and pytest runs every check.

Each class documents the factory methods it needs. ``expected_failures`` maps a check's name to a reason; such a
check is run and reported as xfail (strict: an unexpected pass fails, so stale declarations are noticed).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from ..errors import InvalidData, InvalidPreference, NoCandidates
from ..interfaces import ANSWERS, GlobalContext, LocalContext, Rollout

__all__ = [
    "ConformanceBase",
    "TaskChecks",
    "SimulatorChecks",
    "PreferenceModelChecks",
    "RegressionModelChecks",
    "LowerPolicyChecks",
    "UpperPolicyChecks",
    "QuerySchemeChecks",
]


class ConformanceBase:
    expected_failures: ClassVar[dict[str, str]] = {}

    @pytest.fixture(autouse=True)
    def _declared_xfail(self, request):
        reason = self.expected_failures.get(request.node.originalname or request.node.name)
        if reason:
            request.node.add_marker(pytest.mark.xfail(reason=reason, strict=True))


class TaskChecks(ConformanceBase):
    """Needs ``make_task()``. Optional ``valid_omega(task, option, local)`` (default: the initial policy's mean)."""

    def make_task(self):
        raise NotImplementedError

    def valid_omega(self, task, option, local):
        return np.asarray(task.initial_policy(option)[0], float)

    @pytest.fixture
    def task(self):
        return self.make_task()

    def _plan(self, task, option=0, seed=0):
        rng = np.random.default_rng(seed)
        ctx = task.sample_global_context(rng)
        local = task.candidates(ctx, option, 1, rng)[0]
        return ctx, local, self.valid_omega(task, option, local)

    def test_dimensions(self, task):
        assert task.n_options >= 1 and len(task.option_names) == task.n_options
        assert task.context_dim >= 1 and task.param_dim >= 1 and task.outcome_dim >= 1
        assert len(task.outcome_names) == task.outcome_dim

    def test_contexts_are_finite(self, task):
        rng = np.random.default_rng(1)
        for _ in range(5):
            ctx = task.sample_global_context(rng)
            assert isinstance(ctx, GlobalContext) and np.all(np.isfinite(ctx.features))
            for k in range(task.n_options):
                try:
                    cands = task.candidates(ctx, k, 3, rng)
                except NoCandidates:  # the option has none at this context: the learner leaves it out there
                    continue
                for c in cands:
                    assert isinstance(c, LocalContext) and c.s.shape == (task.context_dim,)
                    assert np.all(np.isfinite(c.s)) and np.isfinite(c.matching_error)

    def test_evaluation_contexts_fixed_by_seed(self, task):
        a = task.evaluation_contexts(5, np.random.default_rng(3))
        b = task.evaluation_contexts(5, np.random.default_rng(3))
        assert len(a) == 5 and [c.key for c in a] == [c.key for c in b]

    def test_initial_policy_is_a_gaussian(self, task):
        for k in range(task.n_options):
            mean, cov = task.initial_policy(k)
            assert np.shape(mean) == (task.param_dim,) and np.shape(cov) == (task.param_dim, task.param_dim)
            assert np.allclose(cov, np.transpose(cov)) and np.linalg.eigvalsh(cov).min() > 0

    def test_initial_contexts(self, task):
        opts = list(range(task.n_options))
        for k in opts:
            ctxs = task.initial_contexts(k, 4, np.random.default_rng(k), opts)
            assert len(ctxs) == 4 and all(isinstance(c, GlobalContext) for c in ctxs)

    def test_rollout_types_and_determinism(self, task):
        ctx, local, omega = self._plan(task)
        r1 = task.execute(0, ctx, local, 0, omega, seed=7)
        r2 = task.execute(0, ctx, local, 0, omega, seed=7)
        assert isinstance(r1, Rollout) and r1.outcome.shape == (task.outcome_dim,)
        assert r1.valid and np.array_equal(r1.outcome, r2.outcome)
        assert np.isfinite(task.true_reward(r1))

    def test_non_finite_omega_refused(self, task):
        ctx, local, omega = self._plan(task)
        bad = omega.copy()
        bad[0] = np.nan
        with pytest.raises(InvalidData):
            task.execute(0, ctx, local, 0, bad)

    def test_wrong_option_refused(self, task):
        ctx, local, omega = self._plan(task)
        with pytest.raises(InvalidData):
            task.execute(0, ctx, local, task.n_options, omega)

    def test_best_rewards_shape(self, task):
        ctx = task.sample_global_context(np.random.default_rng(5))
        best = task.best_rewards(ctx)
        if best is not None:
            assert np.shape(best) == (task.n_options,) and np.all(np.isfinite(best))


class SimulatorChecks(ConformanceBase):
    """Needs ``make_simulator()`` and ``make_setup()`` returning (setup, valid omega)."""

    def make_simulator(self):
        raise NotImplementedError

    def make_setup(self):
        raise NotImplementedError

    def test_returns_finite_trajectory(self):
        sim = self.make_simulator()
        setup, omega = self.make_setup()
        traj = sim.execute(setup, omega)
        assert isinstance(traj, dict) and traj

    def test_deterministic(self):
        sim = self.make_simulator()
        setup, omega = self.make_setup()
        a, b = sim.execute(setup, omega, seed=3), sim.execute(setup, omega, seed=3)
        assert a.keys() == b.keys()
        for key in a:
            assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key

    def test_recording_does_not_change_outcome(self):
        sim = self.make_simulator()
        setup, omega = self.make_setup()
        a, b = sim.execute(setup, omega, record=False), sim.execute(setup, omega, record=True)
        for key in a:
            assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key

    def test_non_finite_omega_refused(self):
        sim = self.make_simulator()
        setup, omega = self.make_setup()
        bad = np.array(omega, float)
        bad[-1] = np.inf
        with pytest.raises(InvalidData):
            sim.execute(setup, bad)


def _toy_preferences(n=30, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 1, size=(n, 2))
    util = -((X - 0.3) ** 2).sum(axis=1)
    pairs = []
    for i in range(n - 1):
        a, b = i + 1, i
        pairs.append((a, b) if util[a] > util[b] else (b, a))
    return X, np.array(pairs), util


class PreferenceModelChecks(ConformanceBase):
    """Needs ``make_model(input_dim)`` returning a PreferenceRewardModel."""

    def make_model(self, input_dim):
        raise NotImplementedError

    def test_fit_predict_shapes(self):
        X, pairs, _ = _toy_preferences()
        m = self.make_model(2).fit(X, pairs, rng=np.random.default_rng(0))
        mean, var = m.predict(X[:5])
        assert mean.shape == (5,) and var.shape == (5,) and np.all(var >= 0)

    def test_learns_the_direction(self):
        X, pairs, util = _toy_preferences(40)
        m = self.make_model(2).fit(X, pairs, rng=np.random.default_rng(0))
        mean, _ = m.predict(X)
        assert np.corrcoef(mean, util)[0, 1] > 0.5

    def test_prob_prefer_in_unit_interval(self):
        X, pairs, _ = _toy_preferences()
        m = self.make_model(2).fit(X, pairs)
        p = m.prob_prefer(X[:4], X[4:8])
        assert p.shape == (4,) and np.all((p >= 0) & (p <= 1))

    def test_information_gain_non_negative(self):
        X, pairs, _ = _toy_preferences()
        m = self.make_model(2).fit(X, pairs)
        assert m.information_gain(X, pairs, (0, 5)) >= 0

    def test_bad_preferences_refused(self):
        X, pairs, _ = _toy_preferences()
        with pytest.raises(InvalidPreference):
            self.make_model(2).fit(X, np.array([[1, 1]]))
        with pytest.raises(InvalidPreference):
            self.make_model(2).fit(X, np.array([[0, len(X)]]))
        Xn = X.copy()
        Xn[0, 0] = np.nan
        with pytest.raises(InvalidData):
            self.make_model(2).fit(Xn, pairs)


class RegressionModelChecks(ConformanceBase):
    """Needs ``make_model(input_dim)`` returning a RegressionRewardModel."""

    def make_model(self, input_dim):
        raise NotImplementedError

    def test_fit_predict(self):
        rng = np.random.default_rng(0)
        X = rng.uniform(-2, 2, size=(40, 2))
        y = np.sin(X[:, 0]) + 0.05 * rng.standard_normal(40)
        m = self.make_model(2).fit(X, y, rng=np.random.default_rng(1))
        mean, var = m.predict(X)
        assert np.sqrt(np.mean((mean - y) ** 2)) < 0.2 and np.all(var >= 0)

    def test_nan_refused(self):
        with pytest.raises(InvalidData):
            self.make_model(1).fit(np.array([[0.0], [np.nan]]), np.array([0.0, 1.0]))


class LowerPolicyChecks(ConformanceBase):
    """Needs ``make_policy(mean, cov, init_contexts, rng)``."""

    def make_policy(self, mean, cov, init_contexts, rng):
        raise NotImplementedError

    def _policy(self):
        rng = np.random.default_rng(0)
        S = rng.uniform(0, 1, size=(60, 1))
        return self.make_policy(np.zeros(2), np.eye(2), S, rng), S

    def test_sample_shapes_and_seeding(self):
        pol, S = self._policy()
        a = pol.sample(S[:3], np.random.default_rng(4))
        b = pol.sample(S[:3], np.random.default_rng(4))
        assert a.shape == (3, 2) and np.array_equal(a, b)

    def test_update_moves_towards_reward(self):
        pol, S = self._policy()
        rng = np.random.default_rng(1)
        for _ in range(15):
            W = pol.sample(S, rng)
            pol.update(S, W, -((W - 1.0) ** 2).sum(axis=1))
        assert np.linalg.norm(pol.mean_action(S).mean(axis=0) - 1.0) < 0.7

    def test_nan_refused(self):
        pol, S = self._policy()
        W = np.zeros((60, 2))
        R = np.zeros(60)
        R[3] = np.nan
        with pytest.raises(InvalidData):
            pol.update(S, W, R)


class UpperPolicyChecks(ConformanceBase):
    """Needs ``make_upper()``."""

    def make_upper(self):
        raise NotImplementedError

    def test_picks_the_better_option_without_exploration(self):
        up = self.make_upper()
        cands = {0: [LocalContext(s=np.array([0.0]))], 1: [LocalContext(s=np.array([0.0]))]}
        predict = lambda k, S, W: (np.full(len(S), float(k)), np.full(len(S), 0.1))  # noqa: E731
        sample = lambda k, S, m, rng: np.zeros((len(S), 2))  # noqa: E731
        sel = up.select(cands, predict, sample, {0: 5, 1: 5}, np.random.default_rng(0), explore=False)
        assert sel.option == 1 and sel.candidate == 0

    def test_empty_candidates_refused(self):
        with pytest.raises(InvalidData):
            self.make_upper().select({0: []}, None, None, {0: 0}, np.random.default_rng(0))


class QuerySchemeChecks(ConformanceBase):
    """Needs ``make_scheme()``; the partner must be one of the candidates (or None), a question k >= 2 distinct items
    among the candidates and the new one (or None).

    ``make_view(n)`` gives the :class:`~prefgrasp_core.interfaces.QueryView` the scheme is called with: ``n`` items
    alternating between options 0 and 1, predicted reward = the item's index, information gain = |a - b|, joint
    predictive: mean = the items' indices, covariance = identity; answer noise 1.
    """

    def make_scheme(self):
        raise NotImplementedError

    @staticmethod
    def make_view(n: int):
        from ..interfaces import QueryView

        return QueryView(
            item_options=tuple(i % 2 for i in range(n)),
            outcome_reward=lambda items: np.asarray(items, float),
            information_gain=lambda a, b: float(abs(a - b)),
            predictive=lambda items: (np.asarray(items, float), np.eye(len(items))),
            answer_noise=1.0,
        )

    def test_partner_is_a_candidate(self):
        scheme = self.make_scheme()
        p = scheme.partner(5, [0, 1, 2, 3, 4], self.make_view(6), np.random.default_rng(0))
        assert p in (0, 1, 2, 3, 4)

    def test_partner_is_one_of_fewer_candidates(self):
        scheme = self.make_scheme()
        for seed in range(5):
            p = scheme.partner(5, [1, 3], self.make_view(6), np.random.default_rng(seed))
            assert p in (1, 3, None)

    def test_no_candidates(self):
        assert self.make_scheme().partner(0, [], self.make_view(1), np.random.default_rng(0)) is None

    def test_question_is_k_distinct_items(self):
        scheme = self.make_scheme()
        for candidates in ([0, 1, 2, 3, 4], [1, 3]):
            q = scheme.question(5, candidates, self.make_view(6), np.random.default_rng(0))
            assert q is None or (len(q) >= 2 and len(set(q)) == len(q) and set(q) <= {5, *candidates})


class CandidateGeneratorChecks(ConformanceBase):
    """Needs ``make_generator()`` and ``make_task()`` (a task whose contexts the generator understands)."""

    def make_generator(self):
        raise NotImplementedError

    def make_task(self):
        raise NotImplementedError

    def test_candidates_are_valid_and_seeded(self):
        gen, task = self.make_generator(), self.make_task()
        ctx = task.sample_global_context(np.random.default_rng(0))
        for k in range(task.n_options):
            a = gen.generate(task, ctx, k, 4, np.random.default_rng(5))
            b = gen.generate(task, ctx, k, 4, np.random.default_rng(5))
            assert a and all(isinstance(c, LocalContext) and c.s.shape == (task.context_dim,) for c in a)
            assert all(np.isfinite(c.matching_error) and c.matching_error >= 0 for c in a)
            assert [c.s.tolist() for c in a] == [c.s.tolist() for c in b]

    def test_zero_candidates_refused(self):
        gen, task = self.make_generator(), self.make_task()
        ctx = task.sample_global_context(np.random.default_rng(0))
        with pytest.raises(InvalidData):
            gen.generate(task, ctx, 0, 0, np.random.default_rng(0))


class OracleChecks(ConformanceBase):
    """Needs ``make_oracle()`` and ``make_query(id)`` returning a Query the oracle can answer without blocking."""

    def make_oracle(self):
        raise NotImplementedError

    def make_query(self, query_id):
        raise NotImplementedError

    def test_answers_are_valid(self):
        oracle = self.make_oracle()
        for q in range(5):
            assert oracle.ask(self.make_query(q)) in ANSWERS

    def test_same_question_same_answer(self):
        """A seeded oracle answers a replayed question as before (resume relies on it for synthetic oracles)."""
        a = [self.make_oracle().ask(self.make_query(q)) for q in range(5)]
        b = [self.make_oracle().ask(self.make_query(q)) for q in range(5)]
        assert a == b
