"""Smoke runs of the shipped grasping examples (thesis §4.2.2 known objects, §4.2.3 familiar objects), every variant,
shortened to seconds."""

import json
from pathlib import Path

import pytest

import prefgrasp_candidates_antipodal.plugin as antipodal_plugin
import prefgrasp_candidates_icp.plugin as icp_plugin
import prefgrasp_grasping.plugin as grasping_plugin
import prefgrasp_kernels_additive.plugin as additive_plugin
import prefgrasp_sim_mujoco.plugin as mujoco_plugin
import prefgrasp_sim_pybullet.plugin as pybullet_plugin
import prefgrasp_sim_sapien.plugin as sapien_plugin
from prefgrasp_core.config import load_config
from prefgrasp_core.experiment import expand_variants, run_experiment

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
SHORTEN = [
    "rollouts=4",
    "trials=1",
    "evaluation.every=2",
    "evaluation.contexts=3",
    "candidates_per_option=2",
    "schedule.policy_update_every=3",
    "schedule.model_update_every=4",
    "upper_policy.samples=5",
]
SETUP = {
    "grasp_known.toml": ((12, 36, 250, 3), "(thesis: 0.58)", "demonstrations"),
    "grasp_familiar.toml": ((12, 36, 500, 3), "(thesis: 0.53)", "demonstrations"),
    "grasp_sloppy.toml": ((12, 36, 250, 3), "(thesis: 0.58)", "demonstrations"),
    "grasp_poses.toml": ((12, 36, 500, 3), None, "demonstrations"),  # random poses: the thesis has no figure
}
ASKS_NOTHING = {"true_reward"}  # learns from the true reward: no question


SLOW_VARIANTS = {"icp"}  # cold ICP pools cost a minute or two even for a shortened run: the slow CI step runs them


def _smoke(name, tmp_path, registry, only):
    registry(
        grasping_plugin, mujoco_plugin, pybullet_plugin, sapien_plugin, antipodal_plugin, icp_plugin, additive_plugin
    )
    path = EXAMPLES / name
    cfg, raw = load_config(path)
    schedule, reference, init = SETUP[name]
    assert cfg.init.type == init and cfg.task.type == "grasping"
    assert (cfg.schedule.policy_update_every, cfg.schedule.model_update_every, cfg.rollouts, cfg.trials) == schedule
    variants = [v for v in expand_variants(raw) if only(v)]
    out = tmp_path / "run"
    agg = run_experiment(path, out=out, overrides=SHORTEN, workers=1, progress=False, variants=variants)
    assert list(agg) == variants and variants
    for variant, summary in agg.items():
        curve = summary["curve"]
        assert [row["rollouts"] for row in curve] == [0, 2, 4]
        assert (summary["queries"] > 0) == (variant not in ASKS_NOTHING)
        assert all(0.0 <= row["success_rate"] <= 1.0 and 0.0 <= row["correct_option_rate"] <= 1.0 for row in curve)
    table = (out / "figures" / "table.md").read_text()
    assert "success_rate @ 0" in table and all(v in table for v in variants)
    if reference is None:
        assert "(thesis:" not in table
    else:
        assert (reference in table) == ("ours" in variants)  # the thesis's figures sit next to our variant
    assert "Per context at the end" in table  # success and correct type per object
    assert "Measured at commit " in table and "mujoco " in table  # where the figures come from
    assert (out / "figures" / "learning_curves.png").exists()


@pytest.mark.parametrize("name", sorted(SETUP))
def test_grasp_example_runs_shortened(name, tmp_path, prefgrasp_use_registry):
    _smoke(name, tmp_path, prefgrasp_use_registry, lambda v: v not in SLOW_VARIANTS)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["grasp_known.toml", "grasp_familiar.toml"])
def test_grasp_icp_variant_runs_shortened(name, tmp_path, prefgrasp_use_registry):
    _smoke(name, tmp_path, prefgrasp_use_registry, lambda v: v in SLOW_VARIANTS)


@pytest.mark.slow
def test_the_learner_climbs_from_sloppy_demonstrations(tmp_path, prefgrasp_use_registry):
    """A reduced grasp_sloppy (one trial, 100 learning rollouts, 12 test grasps): success rises by at least 0.2."""
    run_experiment(
        EXAMPLES / "grasp_sloppy.toml",
        out=tmp_path / "sloppy",
        overrides=["trials=1", "workers=1", "rollouts=100", "evaluation.every=100", "evaluation.contexts=12"],
        variants=["ours"],
        progress=False,
    )
    curve = json.loads((tmp_path / "sloppy" / "variants" / "ours" / "summary.json").read_text())["curve"]
    start, end = curve[0]["success_rate"], curve[-1]["success_rate"]
    assert [row["rollouts"] for row in curve] == [0, 100]
    assert start <= 0.7, f"the sloppy demonstrations should leave room to learn, start {start:.2f}"
    assert end - start >= 0.2, f"success {start:.2f} -> {end:.2f} after 100 rollouts"
