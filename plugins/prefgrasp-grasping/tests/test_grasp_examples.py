"""Smoke run of the shipped grasping example (thesis §4.2.2, known objects), shortened to seconds."""

from pathlib import Path

import prefgrasp_grasping.plugin as grasping_plugin
import prefgrasp_sim_mujoco.plugin as mujoco_plugin
from prefgrasp_core.config import load_config
from prefgrasp_core.experiment import expand_variants, run_experiment

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
SHORTEN = ["rollouts=6", "trials=1", "evaluation.every=3", "evaluation.contexts=3", "candidates_per_option=2",
           "schedule.policy_update_every=3", "schedule.model_update_every=6", "upper_policy.samples=5"]


def test_grasp_known_runs_shortened(tmp_path, prefgrasp_use_registry):
    prefgrasp_use_registry(grasping_plugin, mujoco_plugin)
    path = EXAMPLES / "grasp_known.toml"
    cfg, raw = load_config(path)
    assert cfg.init.type == "demonstrations" and cfg.task.type == "grasping"
    assert (cfg.schedule.policy_update_every, cfg.schedule.model_update_every, cfg.rollouts, cfg.trials) == (
        12, 36, 250, 3)
    out = tmp_path / "run"
    agg = run_experiment(path, out=out, overrides=SHORTEN, workers=1, progress=False)
    assert set(agg) == set(expand_variants(raw))
    for summary in agg.values():
        curve = summary["curve"]
        assert [row["rollouts"] for row in curve] == [0, 3, 6] and summary["queries"] > 0
        assert all(0.0 <= row["success_rate"] <= 1.0 and 0.0 <= row["correct_option_rate"] <= 1.0 for row in curve)
    table = (out / "figures" / "table.md").read_text()
    assert "success_rate @ 0" in table and "(thesis: 0.58)" in table and "(thesis: 0.94)" in table
