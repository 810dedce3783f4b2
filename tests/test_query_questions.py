"""Questions beyond the thesis's pair: schemes that choose both items (bald-pair, eubo-pair) and best-of-k questions
(the answer, its validation, the pairs it becomes, the gate, the oracles)."""

import io

import numpy as np
import pytest

from prefgrasp_core.active import bald_information_gain, expected_utility_of_best
from prefgrasp_core.components.oracles import SyntheticOracle, SyntheticOracleConfig
from prefgrasp_core.components.queries import (
    BaldPairScheme,
    BestOfKConfig,
    BestOfKScheme,
    EuboPairScheme,
    MostInformativeScheme,
    PairSearchConfig,
)
from prefgrasp_core.components.terminal_oracle import TerminalOracle, format_question
from prefgrasp_core.config import parse_config, resolve_components
from prefgrasp_core.errors import ConfigError, InvalidPreference
from prefgrasp_core.interfaces import (
    GlobalContext,
    LocalContext,
    PreferenceOracle,
    Query,
    QueryScheme,
    QueryView,
    Rollout,
    checked_answer,
    winner_index,
)
from prefgrasp_core.testing import QuerySchemeChecks, isolated_registry, toy

# five stored items: 0 and 1 certain and equal (an answer would be a coin flip about nothing), 2 and 3 equal but
# uncertain (the answer is informative), 4 certain and far better than the rest (its comparisons are foregone)
MEAN = np.array([0.0, 0.0, 3.0, 3.0, 10.0])
COV = np.diag([0.01, 0.01, 2.0, 1.5, 0.01])


def pair_view(mean=MEAN, cov=COV, noise=0.5):
    return QueryView(
        item_options=(0,) * len(mean),
        outcome_reward=lambda items: mean[list(items)],
        information_gain=lambda a, b: 0.0,
        predictive=lambda items: (mean[list(items)], cov[np.ix_(list(items), list(items))]),
        answer_noise=noise,
    )


def brute_force(score, pool):
    best = max(((i, j) for i in pool for j in pool if i > j), key=lambda p: score(p))
    return best


def test_bald_pair_asks_about_the_uncertain_tie():
    q = BaldPairScheme().question(4, [0, 1, 2, 3], pair_view(), None)
    assert q == (3, 2)  # newer item first

    def bald(p):
        idx = list(p)
        return bald_information_gain(MEAN[idx], COV[np.ix_(idx, idx)], 0.5)

    assert q == brute_force(bald, range(5))
    assert BaldPairScheme().partner(4, [0, 1, 2, 3], pair_view(), None) == 2  # of new's pairs: the uncertain one


def test_eubo_pair_asks_about_the_good_item():
    q = EuboPairScheme().question(4, [0, 1, 2, 3], pair_view(), None)
    assert q[0] == 4 and q[1] in (2, 3)  # the best item against one that might still beat it


def test_the_pool_is_the_newest_items_with_the_new_one():
    # the uncertain tie (2, 3) lies outside a pool of the 2 newest items: only (4, 3) remains
    assert BaldPairScheme(PairSearchConfig(pool=2)).question(4, [0, 1, 2, 3], pair_view(), None) == (4, 3)
    assert BaldPairScheme(PairSearchConfig(pool=3)).question(4, [0, 1, 2, 3], pair_view(), None) == (3, 2)
    assert BaldPairScheme().question(0, [], pair_view(), None) is None


def test_pair_schemes_need_a_joint_predictive():
    view = QuerySchemeChecks.make_view(5)
    bare = QueryView(view.item_options, view.outcome_reward, view.information_gain)  # a view as built before
    with pytest.raises(ConfigError, match="joint predictive"):
        BaldPairScheme().question(4, [0, 1, 2, 3], bare, None)
    no_noise = QueryView(view.item_options, view.outcome_reward, view.information_gain, predictive=view.predictive)
    with pytest.raises(ConfigError, match="answer noise"):
        BaldPairScheme().question(4, [0, 1, 2, 3], no_noise, None)
    assert EuboPairScheme().question(4, [0, 1, 2, 3], no_noise, None) is not None  # EUBO needs no noise


def test_eubo_is_the_expected_maximum():
    rng = np.random.default_rng(0)
    mean, cov = np.array([0.3, -0.2]), np.array([[1.0, 0.4], [0.4, 0.5]])
    draws = rng.multivariate_normal(mean, cov, size=400_000)
    assert expected_utility_of_best(mean, cov) == pytest.approx(np.max(draws, axis=1).mean(), abs=5e-3)
    assert expected_utility_of_best([1.0, 2.0], np.ones((2, 2))) == 2.0  # f_a - f_b is known: the larger mean


GAINS = {0: 0.1, 1: 0.5, 2: 0.3, 3: 0.05, 4: 0.4}


def gain_view():
    view = QuerySchemeChecks.make_view(6)
    return QueryView(view.item_options, view.outcome_reward, lambda a, b: GAINS[b])


def test_best_of_k_shows_the_newest_and_the_most_informative_others():
    assert BestOfKScheme(BestOfKConfig(k=3)).question(5, [0, 1, 2, 3, 4], gain_view(), None) == (5, 1, 4)
    assert BestOfKScheme(BestOfKConfig(k=4)).question(5, [0, 1, 2, 3, 4], gain_view(), None) == (5, 1, 4, 2)
    assert BestOfKScheme(BestOfKConfig(k=3, pool=2)).question(5, [0, 1, 2, 3, 4], gain_view(), None) == (5, 4, 3)
    assert BestOfKScheme(BestOfKConfig(k=3)).question(5, [3], gain_view(), None) == (5, 3)  # fewer stored
    two = BestOfKScheme(BestOfKConfig(k=2)).question(5, [0, 1, 2, 3, 4], gain_view(), None)
    assert two == (5, MostInformativeScheme().partner(5, [0, 1, 2, 3, 4], gain_view(), None))


def test_k_below_two_is_refused_naming_the_field():
    registry = isolated_registry([toy])

    def resolve(query):
        return resolve_components(parse_config({"name": "x", "task": {"type": "toy"}, "query": query}), registry)

    for k in (1, 0, -3):
        with pytest.raises(ConfigError, match=r"query\.k.*greater than or equal to 2"):
            resolve({"type": "best-of-k", "k": k})
    assert resolve({"type": "best-of-k", "k": 3})["query"][1] == BestOfKConfig(k=3)
    with pytest.raises(ConfigError, match=r"query\.pool"):
        resolve({"type": "bald-pair", "pool": 1})
    r = rollout(0, 0.0)
    with pytest.raises(InvalidPreference, match="at least 2"):
        Query.of(0, [r])


def test_a_default_scheme_asks_new_and_its_partner():
    class Previous(QueryScheme):  # a scheme written before questions existed
        def partner(self, new, candidates, view, rng):
            return candidates[-1]

    assert Previous().question(3, [0, 1, 2], QuerySchemeChecks.make_view(4), None) == (3, 2)


# --------------------------------------------------------------------------------------------------- answers --
def rollout(index, reward, option=0):
    ctx = GlobalContext(key=f"g{index}", features=np.array([float(index)]))
    return Rollout(
        index=index,
        option=option,
        context=ctx,
        local=LocalContext(s=np.array([float(index)])),
        omega=np.zeros(2),
        outcome=np.array([reward, 1.0]),
        true_reward=reward,
    )


def test_answers_of_a_best_of_3_question():
    assert checked_answer(2, 3, "x") == 2 and checked_answer(np.int64(0), 3, "x") == 0
    assert checked_answer("equal", 3, "x") == "equal" and checked_answer("skip", 3, "x") == "skip"
    for bad in (3, -1, True, "first", "second", 1.0, None):
        with pytest.raises(InvalidPreference, match="index of the best"):
            checked_answer(bad, 3, "x")
    for bad in (0, 1, "best"):  # a pairwise question keeps its words
        with pytest.raises(InvalidPreference, match="pairwise"):
            checked_answer(bad, 2, "x")
    assert [winner_index(a) for a in ("first", "second", 2, "equal", "skip")] == [0, 1, 2, None, None]


def test_an_oracle_answering_out_of_range_is_refused():
    class Pairwise(PreferenceOracle):  # an oracle that only knows pairwise questions
        def _ask(self, query):
            return "first"

    class Off(PreferenceOracle):
        def _ask(self, query):
            return query.k

    q3 = Query.of(0, [rollout(i, 0.0) for i in range(3)])
    for oracle in (Pairwise(), Off()):
        with pytest.raises(InvalidPreference, match="Pairwise|Off"):
            oracle.ask(q3)


class RewardTask:
    name = "toy"
    option_names = ("a", "b")
    outcome_names = ("reward", "one")

    def true_reward(self, r):
        return r.true_reward


def test_synthetic_oracle_picks_the_best_noisy_utility():
    task = RewardTask()
    items = [rollout(0, 0.0), rollout(1, 5.0), rollout(2, 0.5)]
    exact = SyntheticOracle(task, SyntheticOracleConfig(noise=0.0), seed=3)
    assert exact.ask(Query.of(7, items)) == 1
    noisy = SyntheticOracle(task, SyntheticOracleConfig(noise=3.0), seed=3)
    answers = []
    for qid in range(40):
        eps = noisy.noise_for(qid, 3)  # one draw per item, from the query's own stream
        expected = int(np.argmax([it.true_reward + e for it, e in zip(items, eps, strict=True)]))
        answers.append(noisy.ask(Query.of(qid, items)))
        assert answers[-1] == expected
    assert len(set(answers)) > 1 and answers.count(1) > answers.count(0)  # noisy, but mostly the best
    assert noisy.noise_for(5).shape == (2,)  # a pairwise question keeps its two draws


def test_terminal_oracle_shows_k_columns_and_reads_1_to_k():
    task = RewardTask()
    query = Query.of(2, [rollout(10, 0.25), rollout(7, 1.5), rollout(4, 3.0)], info_gain=0.4)
    text = format_question(query, task, precision=2)
    header = next(line for line in text.splitlines() if "[1]" in line)
    assert header.index("[1]") < header.index("[2]") < header.index("[3]")
    assert next(line for line in text.splitlines() if line.startswith("rollout")).split()[1:] == ["10", "7", "4"]
    assert "1 … 3" in text

    def ask(keys):
        keys = iter(keys)
        out = io.StringIO()
        answer = TerminalOracle(task, stdout=out, read_key=lambda: next(keys)).ask(query)
        return answer, out.getvalue()

    assert ask(["3"])[0] == 2
    assert ask(["e"])[0] == "equal" and ask(["s"])[0] == "skip"
    answer, out = ask(["4", "0", "2"])  # no fourth rollout, no rollout 0
    assert answer == 1 and "unknown key '4'" in out and "unknown key '0'" in out and "2 is best" in out
