"""Smoke runs of the shipped ball-throwing example configs, shortened to seconds (the full runs are in the README)."""

import json
from pathlib import Path

import pytest

import prefgrasp_ballthrow.plugin as ballthrow_plugin
from prefgrasp_core.config import load_config
from prefgrasp_core.experiment import expand_variants, run_experiment

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
SHORTEN = [
    "rollouts=20",
    "trials=1",
    "init.rollouts=8",
    "evaluation.every=10",
    "evaluation.contexts=5",
    "schedule.model_update_every=10",
]


@pytest.mark.parametrize("name", ["ball_throw.toml", "ball_throw_baselines.toml", "ball_throw_active.toml"])
def test_example_runs_shortened(name, tmp_path, prefgrasp_use_registry):
    prefgrasp_use_registry(ballthrow_plugin)
    cfg, raw = load_config(EXAMPLES / name)
    variants = expand_variants(raw)
    out = tmp_path / "run"
    agg = run_experiment(EXAMPLES / name, out=out, overrides=SHORTEN, workers=1, progress=False)
    assert set(agg) == set(variants)
    for summary in agg.values():
        assert summary["curve"][-1]["rollouts"] == 20 and summary["queries"] > 0
    assert (out / "figures" / "learning_curves.png").exists()
    table = (out / "figures" / "table.md").read_text()
    for variant in variants:
        assert variant in table
    if len(variants) > 1:
        assert json.loads((out / "summary.json").read_text())["variants"].keys() == agg.keys()


def test_run_only_named_variants(tmp_path, prefgrasp_use_registry):
    from prefgrasp_core.cli import main
    from prefgrasp_core.errors import ConfigError

    prefgrasp_use_registry(ballthrow_plugin)
    args = [
        "run",
        str(EXAMPLES / "ball_throw_baselines.toml"),
        "--out",
        str(tmp_path / "r"),
        "--quiet",
        "--variant",
        "k1",
        "--variant",
        "ours",
    ] + [a for s in SHORTEN for a in ("--set", s)]
    assert main(args) == 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert list(summary["variants"]) == ["k1", "ours"]
    with pytest.raises(ConfigError, match="not in the config"):
        run_experiment(EXAMPLES / "ball_throw_baselines.toml", out=tmp_path / "x", variants=["nope"], progress=False)
