"""The core's own components pass the conformance kit that plugins use."""

import numpy as np
import pytest

from prefgrasp_core.components.lower import CREPSConfig, CREPSPolicy
from prefgrasp_core.components.oracles import SyntheticOracle, SyntheticOracleConfig
from prefgrasp_core.components.queries import (
    BaldPairScheme,
    BestOfKScheme,
    BestScheme,
    ConsecutiveScheme,
    EuboPairScheme,
    MostInformativeScheme,
)
from prefgrasp_core.components.reward_models import (
    GPPreferenceConfig,
    GPPreferenceModel,
    GPRegressionConfig,
    GPRegressionModel,
)
from prefgrasp_core.components.upper import GPUCB, GPUCBConfig, ucb_beta
from prefgrasp_core.interfaces import GlobalContext, LocalContext, Query, Rollout
from prefgrasp_core.testing import (
    CandidateGeneratorChecks,
    LowerPolicyChecks,
    OracleChecks,
    PreferenceModelChecks,
    QuerySchemeChecks,
    RegressionModelChecks,
    UpperPolicyChecks,
)


class TestGPPreference(PreferenceModelChecks):
    def make_model(self, input_dim):
        return GPPreferenceModel(input_dim, GPPreferenceConfig(n_restarts=0))


class TestGPPreferenceBALD(PreferenceModelChecks):
    def make_model(self, input_dim):
        return GPPreferenceModel(input_dim, GPPreferenceConfig(n_restarts=0, criterion="bald"))


class TestGPPreferenceAdditive(PreferenceModelChecks):
    def make_model(self, input_dim):
        return GPPreferenceModel(input_dim, GPPreferenceConfig(kernel="additive-se", n_restarts=0))


class TestGPRegression(RegressionModelChecks):
    def make_model(self, input_dim):
        return GPRegressionModel(input_dim, GPRegressionConfig(n_restarts=1))


class TestCREPS(LowerPolicyChecks):
    def make_policy(self, mean, cov, init_contexts, rng):
        return CREPSPolicy(mean, cov, init_contexts, CREPSConfig(), rng)


class TestGPUCB(UpperPolicyChecks):
    def make_upper(self):
        return GPUCB(GPUCBConfig(samples=3))


@pytest.mark.parametrize(
    "scheme",
    [ConsecutiveScheme, BestScheme, MostInformativeScheme, BaldPairScheme, EuboPairScheme, BestOfKScheme],
)
def test_query_schemes_conform(scheme):
    class T(QuerySchemeChecks):
        def make_scheme(self):
            return scheme()

    t = T()
    t.test_partner_is_a_candidate()
    t.test_partner_is_one_of_fewer_candidates()
    t.test_no_candidates()
    t.test_question_is_k_distinct_items()


def test_scheme_choices():
    view = QuerySchemeChecks.make_view(6)
    assert view.n_items == 6 and view.item_options == (0, 1, 0, 1, 0, 1)
    assert ConsecutiveScheme().partner(5, [0, 2, 4], view, None) == 4
    assert BestScheme().partner(5, [0, 2, 4], view, None) == 4  # highest predicted reward
    assert MostInformativeScheme().partner(5, [0, 2, 4], view, None) == 0  # largest gain


def test_query_view_is_read_only():
    import dataclasses

    view = QuerySchemeChecks.make_view(3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.item_options = ()


def test_built_in_members_for_the_learner():
    """The public members the learner reads instead of the built-ins' private state."""
    rng = np.random.default_rng(0)
    S = rng.uniform(0, 4, size=(30, 1))
    pol = CREPSPolicy(np.zeros(2), np.eye(2), S, CREPSConfig(), rng)
    assert pol.context_scale.shape == (1,) and np.all(pol.context_scale > 0)
    X = rng.uniform(0, 1, size=(6, 2))
    model = GPPreferenceModel(2, GPPreferenceConfig(n_restarts=0))
    assert model.fit_info == {}
    model.fit(X, np.array([[0, 1], [2, 3]]), rng=rng)
    assert "log_evidence" in model.fit_info


def test_ucb_beta_is_the_thesis_schedule():
    assert ucb_beta(100, 25) == pytest.approx(2 * np.log(100) / 25)
    assert ucb_beta(10, 0) == float("inf")


def test_gp_ucb_explores_the_uncertain_option_and_untried_first():
    up = GPUCB(GPUCBConfig(samples=4))
    cands = {0: [LocalContext(s=np.array([0.0]))], 1: [LocalContext(s=np.array([0.0]))]}
    sample = lambda k, S, m, rng: np.zeros((len(S), 1))  # noqa: E731
    # option 0: better mean, tiny variance; option 1: slightly worse mean, huge variance
    predict = lambda k, S, W: (np.full(len(S), 1.0 - 0.1 * k), np.full(len(S), 0.01 if k == 0 else 4.0))  # noqa
    rng = np.random.default_rng(0)
    assert up.select(cands, predict, sample, {0: 10, 1: 10}, rng, explore=True).option == 1
    assert up.select(cands, predict, sample, {0: 10, 1: 10}, rng, explore=False).option == 0
    assert up.select(cands, predict, sample, {0: 10, 1: 0}, rng, explore=True).option == 1


def test_matching_error_term_prefers_well_matched_candidates():
    up = GPUCB(GPUCBConfig(samples=2, gamma=1.0))
    cands = {
        0: [LocalContext(s=np.array([0.0]), matching_error=0.5), LocalContext(s=np.array([1.0]), matching_error=0.1)]
    }
    predict = lambda k, S, W: (np.zeros(len(S)), np.zeros(len(S)))  # noqa: E731
    sample = lambda k, S, m, rng: np.zeros((len(S), 1))  # noqa: E731
    assert up.select(cands, predict, sample, {0: 3}, np.random.default_rng(0)).candidate == 1


class _Task:
    def true_reward(self, r):
        return float(r.outcome[0])


def _rollout(i, value):
    ctx = GlobalContext(key="c", features=np.zeros(1))
    return Rollout(
        index=i, option=0, context=ctx, local=LocalContext(s=np.zeros(1)), omega=np.zeros(1), outcome=np.array([value])
    )


def test_synthetic_oracle_is_noisy_but_seeded_per_query():
    oracle = SyntheticOracle(_Task(), SyntheticOracleConfig(noise=1.0), seed=11)
    a, b = _rollout(0, 0.0), _rollout(1, 0.5)
    answers = [oracle.ask(Query(id=q, first=b, second=a)) for q in range(400)]
    share = np.mean([x == "first" for x in answers])
    # P(0.5 + e1 > 0 + e2) = Phi(0.5 / sqrt 2) = 0.638
    assert 0.56 < share < 0.72
    again = [
        SyntheticOracle(_Task(), SyntheticOracleConfig(noise=1.0), seed=11).ask(Query(id=q, first=b, second=a))
        for q in range(400)
    ]
    assert answers == again
    noiseless = SyntheticOracle(_Task(), SyntheticOracleConfig(noise=0.0), seed=1)
    assert noiseless.ask(Query(id=0, first=a, second=b)) == "second"


class _ToyTask:
    """Just enough of a task for the candidate-generator and oracle checks."""

    n_options = 2
    context_dim = 1

    def sample_global_context(self, rng):
        return GlobalContext(key="c", features=np.array([float(rng.uniform(0, 1))]))

    def candidates(self, context, option, n, rng):
        return [LocalContext(s=context.features + 0.1 * rng.standard_normal(1)) for _ in range(n)]

    def true_reward(self, r):
        return float(r.outcome[0])


class TestTaskCandidates(CandidateGeneratorChecks):
    def make_generator(self):
        from prefgrasp_core.components.candidates import TaskCandidates

        return TaskCandidates()

    def make_task(self):
        return _ToyTask()


class TestSyntheticOracle(OracleChecks):
    def make_oracle(self):
        return SyntheticOracle(_ToyTask(), SyntheticOracleConfig(noise=1.0), seed=3)

    def make_query(self, query_id):
        return Query(id=query_id, first=_rollout(0, 0.2 * query_id), second=_rollout(1, 0.5))


def test_information_gain_cache_gives_identical_values():
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 1, (60, 2))
    u = -((X - 0.3) ** 2).sum(1)
    pairs = np.array([(i + 1, i) if u[i + 1] > u[i] else (i, i + 1) for i in range(40)])
    m = GPPreferenceModel(2, GPPreferenceConfig(n_restarts=0)).fit(X[:50], pairs)
    cached = [m.information_gain(X[:55], pairs, (52, j)) for j in range(30, 50)]
    fresh = []
    for j in range(30, 50):
        m._before = None
        fresh.append(m.information_gain(X[:55], pairs, (52, j)))
    assert cached == fresh and all(g >= 0 for g in cached)
    m.fit(X[:50], pairs[:-1])  # a refit invalidates the cache
    assert m._before is None
