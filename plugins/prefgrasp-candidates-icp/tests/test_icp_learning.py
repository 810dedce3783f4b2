"""Templates learned from observed successful rollouts: batches, cap, demonstrations counted once, determinism."""

import numpy as np
import pytest

import prefgrasp_candidates_icp.generator as generator_module
from icp_fixtures import PINCH, POWER, rollout, side_grasp
from prefgrasp_candidates_icp.generator import ICPCandidates, ICPConfig
from prefgrasp_candidates_icp.library import TemplateLibrary
from prefgrasp_core.errors import InvalidData
from prefgrasp_scene.contact_db import ContactDatabase


def _gen(power_db, **cfg):
    cfg.setdefault("n_patches", 4)
    return ICPCandidates(ICPConfig(**cfg), databases={"power": power_db})


def test_successes_become_templates_once_per_batch(task, power_db):
    gen = _gen(power_db, template_update_every=2)
    jar = task.library.get("jar")
    gen.observe(task, rollout(task, jar, side_grasp(jar, 0.05), index=5))
    lib = gen._library(task, "power")
    assert len(gen.templates(task, "power")) == 3 and lib.pending == 1 and lib.version == 0
    for ignored in (
        rollout(task, jar, side_grasp(jar, 0.06), success=False),
        rollout(task, jar, side_grasp(jar, 0.06), valid=False),
        rollout(task, jar, side_grasp(jar, 0.06), phase="eval"),
    ):
        gen.observe(task, ignored)
    assert lib.pending == 1
    gen.observe(task, rollout(task, jar, side_grasp(jar, 0.09, 1.0), index=7))
    tpl = gen.templates(task, "power")
    assert len(tpl) == 5 and lib.pending == 0 and lib.version == 1
    assert [t.rollout for t in tpl[3:]] == [5, 7] and {t.source for t in tpl[3:]} == {"jar"}
    expected = ContactDatabase("power").add(jar, side_grasp(jar, 0.05)).part_points
    assert np.array_equal(tpl[3].points, expected)  # the contact part, cut from the same cloud as the base's
    assert [e.rollout for e in gen.learned_databases(task)["power"]] == [5, 7]
    assert len(power_db) == 3  # the given database itself is never modified


def test_learning_a_new_object_improves_its_matching(task, power_db):
    gen = _gen(power_db, template_update_every=1, n_patches=3)
    box = task.library.get("matchbox")
    ctx = task.context_for(box)
    before = gen.generate(task, ctx, POWER, 1, np.random.default_rng(3))[0]
    gen.observe(task, rollout(task, box, side_grasp(box, 0.01), index=40))
    after = gen.generate(task, ctx, POWER, 1, np.random.default_rng(3))[0]
    print(
        f"matchbox: best d {before.info['matching_error_m'] * 1000:.3f} mm before, "
        f"{after.info['matching_error_m'] * 1000:.3f} mm "
        f"after learning a grasp of it (template {after.info['template']})"
    )
    assert after.info["template_object"] == "matchbox" and after.info["template_rollout"] == 40
    assert after.matching_error < 0.5 * before.matching_error
    assert after.info["matching_error_m"] < 0.5 / np.sqrt(power_db.density)


def test_cap_keeps_the_base_and_the_most_recent_successes(task, power_db):
    gen = _gen(power_db, template_update_every=1, max_templates=5)
    jar = task.library.get("jar")
    for i, h in enumerate((0.03, 0.05, 0.07, 0.09)):
        gen.observe(task, rollout(task, jar, side_grasp(jar, h), index=10 + i))
    tpl = gen.templates(task, "power")
    assert [t.source for t in tpl[:3]] == ["can", "can", "bottle"]
    assert [t.rollout for t in tpl[3:]] == [12, 13]
    assert [e.rollout for e in gen.learned_databases(task)["power"]] == [12, 13]


def test_a_full_base_learns_nothing(power_db):
    lib = TemplateLibrary("power", power_db, max_templates=2, update_every=1)
    assert len(lib.templates) == 2  # the base's first two
    assert lib.refresh() is False and lib.version == 0


def test_demonstrations_are_not_added_twice(task, power_db):
    gen = _gen(power_db, template_update_every=100)
    ctx, _, omega = task.demonstrations(POWER)[0]
    obj = task.object_for(ctx)
    contacts = side_grasp(obj, 0.05)
    gen.observe(task, rollout(task, obj, contacts, phase="init", omega=omega))
    lib = gen._library(task, "power")
    assert lib.pending == 0  # the demonstration is in the base (seeded) database already
    gen.observe(task, rollout(task, obj, contacts, phase="init", omega=omega + 0.01))  # a random initial rollout
    gen.observe(task, rollout(task, obj, contacts, phase="learn", omega=omega))  # the same motion while learning
    assert lib.pending == 2


def test_observing_seeds_the_databases_once(task, power_db, monkeypatch):
    calls = []

    def fake_seed(t, **kw):
        calls.append(kw)
        return {"pinch": ContactDatabase("pinch"), "power": power_db, "medium_wrap": ContactDatabase("medium_wrap")}

    monkeypatch.setattr(generator_module.contact_db, "seed_from_demonstrations", fake_seed)
    gen = ICPCandidates({"n_patches": 1, "template_update_every": 1})
    jar = task.library.get("jar")
    gen.observe(task, rollout(task, jar, side_grasp(jar, 0.05)))
    gen.generate(task, task.context_for(jar), POWER, 1, np.random.default_rng(0))
    assert calls == [{"seed": 0}] and len(gen.templates(task, "power")) == 4


def test_same_observed_sequence_same_templates_and_candidates(task, power_db):
    jar, box = task.library.get("jar"), task.library.get("matchbox")
    sequence = [
        rollout(task, jar, side_grasp(jar, 0.04), index=1),
        rollout(task, box, side_grasp(box, 0.01), index=2),
        rollout(task, jar, side_grasp(jar, 0.08, 0.5), index=3),
    ]
    gens = [_gen(power_db, template_update_every=2, n_patches=2) for _ in range(2)]
    for g in gens:
        for r in sequence:
            g.observe(task, r)
    a, b = (g.templates(task, "power") for g in gens)
    assert len(a) == len(b) == 5
    assert all(np.array_equal(x.points, y.points) and np.array_equal(x.finger, y.finger) for x, y in zip(a, b))
    ctx = task.context_for(box)
    ca, cb = (g.generate(task, ctx, POWER, 2, np.random.default_rng(9)) for g in gens)
    assert all(np.array_equal(x.s, y.s) and x.matching_error == y.matching_error for x, y in zip(ca, cb))


def test_a_type_without_database_learns_from_scratch(task, power_db):
    gen = _gen(power_db, template_update_every=1)
    small = task.library.get("small_box")
    ctx = task.context_for(small)
    with pytest.raises(InvalidData, match="no contact database for grasp type 'pinch'"):
        gen.generate(task, ctx, PINCH, 1, np.random.default_rng(0))
    gen.observe(task, rollout(task, small, side_grasp(small, 0.02), option=PINCH))
    cand = gen.generate(task, ctx, PINCH, 1, np.random.default_rng(0))[0]
    assert cand.info["template_object"] == "small_box" and np.all(np.isfinite(cand.s))


def test_success_without_contact_record_is_refused(task, power_db):
    jar = task.library.get("jar")
    with pytest.raises(InvalidData, match="no contact record"):
        _gen(power_db).observe(task, rollout(task, jar, None))
    _gen(power_db, learn_from_rollouts=False).observe(task, rollout(task, jar, None))  # not learning: ignored
