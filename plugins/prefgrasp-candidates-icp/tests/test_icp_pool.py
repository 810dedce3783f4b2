"""Candidate pools: each patch matched at most once, uniform draws without replacement, seeded by (seed, object,
type, template version), dropped by a template refresh of their type only."""

import numpy as np

import prefgrasp_candidates_icp.generator as generator_module
from icp_fixtures import PINCH, POWER, rollout, side_grasp
from prefgrasp_candidates_icp.generator import ICPCandidates, ICPConfig
from prefgrasp_candidates_icp.matching import PatchMatch
from prefgrasp_candidates_icp.pool import CandidatePool
from prefgrasp_scene.contact_db import ContactDatabase


def _counting(monkeypatch):
    calls = []
    real = generator_module.match_patch

    def counted(cloud, centre, *a, **kw):
        calls.append((cloud.name, centre))
        return real(cloud, centre, *a, **kw)

    monkeypatch.setattr(generator_module, "match_patch", counted)
    return calls


def _fake_pool(size, invalid=()):
    return CandidatePool(np.arange(size), lambda c: None if c in invalid else PatchMatch(np.zeros(12), float(c), {}))


def test_warm_calls_match_nothing(task, power_db, monkeypatch):
    calls = _counting(monkeypatch)
    gen = ICPCandidates(ICPConfig(pool_size=4, n_patches=4), databases={"power": power_db})
    ctx = task.context_for(task.library.get("jar"))
    first = gen.generate(task, ctx, POWER, 2, np.random.default_rng(0))
    cold = len(calls)
    assert 0 < cold <= 4 and len(set(calls)) == cold  # each patch matched once
    again = gen.generate(task, ctx, POWER, 2, np.random.default_rng(1))
    assert len(calls) == cold  # warm: no ICP at all
    # the whole pool is drawn each time, so both calls return its two best, whatever the rng
    assert [c.info["patch"] for c in first] == [c.info["patch"] for c in again]
    assert all(np.array_equal(a.s, b.s) for a, b in zip(first, again))


def test_a_call_costs_at_most_its_patches(task, power_db, monkeypatch):
    calls = _counting(monkeypatch)
    gen = ICPCandidates(ICPConfig(pool_size=30, n_patches=2), databases={"power": power_db})
    gen.generate(task, task.context_for(task.library.get("can")), POWER, 1, np.random.default_rng(0))
    assert 2 <= len(calls) <= 3  # m = 2 patches (one more only if a patch was too small to register)


def test_draws_are_uniform_without_replacement():
    pool = _fake_pool(6, invalid={2})
    rng = np.random.default_rng(0)
    for _ in range(50):
        idx = [i for i, _ in pool.draw(3, rng)]
        assert len(set(idx)) == 3 and 2 not in idx
    assert len(pool.draw(10, rng)) == 5  # all valid entries, no more
    n = 6000
    counts = np.bincount([pool.draw(1, rng)[0][0] for _ in range(n)], minlength=6)
    p = 1 / 5
    assert counts[2] == 0
    assert np.all(np.abs(counts[[0, 1, 3, 4, 5]] / n - p) < 5 * np.sqrt(p * (1 - p) / n))
    pairs = {}
    for _ in range(n):
        key = tuple(sorted(i for i, _ in pool.draw(2, rng)))
        pairs[key] = pairs.get(key, 0) + 1
    q = 1 / 10  # every 2-subset of the 5 valid entries equally likely
    assert len(pairs) == 10 and all(abs(c / n - q) < 5 * np.sqrt(q * (1 - q) / n) for c in pairs.values())
    assert pool.n_matched == 6


def test_pool_seeded_by_seed_object_type_and_version(task, power_db):
    jar = task.library.get("jar")
    ctx = task.context_for(jar)

    def centres(gen, option=POWER):
        state = gen._state(task)
        lib = gen._library(task, task.option_names[option])
        return gen._pool(state, option, task.option_names[option], lib, jar, ctx).centres

    a = ICPCandidates({"pool_size": 8, "template_update_every": 1}, databases={"power": power_db})
    b = ICPCandidates({"pool_size": 8}, databases={"power": power_db})
    c = ICPCandidates({"pool_size": 8, "seed": 1}, databases={"power": power_db})
    assert np.array_equal(centres(a), centres(b)) and not np.array_equal(centres(a), centres(c))
    before = centres(a)
    a.observe(task, rollout(task, jar, side_grasp(jar, 0.05)))
    assert not np.array_equal(before, centres(a))  # version 1: a new pool


def test_refresh_drops_only_its_types_pools(task, power_db):
    small = task.library.get("small_box")
    pinch_db = ContactDatabase("pinch")
    pinch_db.add(small, side_grasp(small, 0.02))
    gen = ICPCandidates(
        {"pool_size": 3, "n_patches": 1, "template_update_every": 1}, databases={"power": power_db, "pinch": pinch_db}
    )
    ctx = task.context_for(small)
    gen.generate(task, ctx, PINCH, 1, np.random.default_rng(0))
    gen.generate(task, ctx, POWER, 1, np.random.default_rng(0))
    pools = dict(gen._state(task).pools)
    assert {k[0] for k in pools} == {"pinch", "power"}
    gen.observe(task, rollout(task, small, side_grasp(small, 0.03), option=POWER))
    left = gen._state(task).pools
    assert {k[0] for k in left} == {"pinch"} and all(left[k] is pools[k] for k in left)
