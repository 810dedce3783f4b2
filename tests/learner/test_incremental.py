"""``learner.incremental``: a short ball-throw run with and without the incremental path."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from prefgrasp_core.experiment import run_experiment

ROOT = Path(__file__).resolve().parents[2]
pytest.importorskip("prefgrasp_ballthrow")


def _summary(out: Path, incremental: bool, settings: tuple[str, ...] = ()) -> dict:
    overrides = ["rollouts=100", "evaluation.every=25", f"learner.incremental={str(incremental).lower()}", *settings]
    run_experiment(ROOT / "examples" / "ball_throw.toml", out=out, overrides=overrides, progress=False)
    return json.loads((out / "summary.json").read_text())


# the second: also the settings for many rollouts, with which the update at 100 rollouts keeps the hyperparameters
# (150 items < 1.6 x 100 at the last optimisation) and the optimisation at 50 sees 80 of its 99 comparisons
SCALABLE = ("learner.refit_growth=0.6", "learner.refit_subset=80")


@pytest.mark.parametrize("settings", [(), SCALABLE], ids=["incremental", "scalable"])
def test_a_short_ball_throw_run_learns_the_same_with_the_incremental_path(tmp_path, settings):
    """The same run, ``summary.json`` compared: the counts and the whole initialisation exactly, the learning
    curve within a tolerance.

    Until the outcome model's first hyperparameter fit (the end of the initialisation) both paths refit from
    scratch, so everything up to the first evaluation (``curve[0]``) is identical. After it the incremental path
    keeps the input scaling and hyperparameters of the last scheduled fit between fits (the reference restandardises
    the inputs after every answer while keeping the lengthscales fitted for the old scaling) and refits from the
    previous hyperparameters alone: the MAP differs slightly, the policies see slightly different rewards, and the
    rollouts drift apart. Measured on this run: mean reward and regret within 0.06 of the reference, the correct
    option on at most one more or fewer of the 25 test contexts, the reward models' concordance within 0.01 (with
    the settings for many rollouts as well: reward within 0.02, the same contexts, concordance within 0.01). The
    tolerances are about four times that (0.25 reward, 2 contexts, 0.03 concordance) and far below what learning
    changes in this run (the mean reward rises from about 0.1 to about 1.7): a path that stopped learning, or
    learned from wrong rewards, fails.
    """
    reference = _summary(tmp_path / "reference", incremental=False)
    incremental = _summary(tmp_path / "incremental", incremental=True, settings=settings)
    assert incremental.keys() == reference.keys()
    for key in ("task", "rollouts", "queries"):
        assert incremental[key] == reference[key]
    assert incremental["curve"][0] == reference["curve"][0]
    assert len(incremental["curve"]) == len(reference["curve"]) == 5
    for ours, theirs in zip(
        [*incremental["curve"][1:], incremental["final"]], [*reference["curve"][1:], reference["final"]]
    ):
        assert ours.keys() == theirs.keys()
        assert (ours["queries"], ours["learning_queries"]) == (theirs["queries"], theirs["learning_queries"])
        assert ours["mean_reward"] == pytest.approx(theirs["mean_reward"], abs=0.25)
        assert ours["regret"] == pytest.approx(theirs["regret"], abs=0.25)
        assert ours["correct_option_rate"] == pytest.approx(theirs["correct_option_rate"], abs=2 / 25 + 1e-9)
        for key in ("reward_model_concordance", "recent_reward_model_concordance"):
            assert ours[key] == pytest.approx(theirs[key], abs=0.03)
    assert reference["final"]["mean_reward"] - reference["curve"][0]["mean_reward"] > 1.0  # the run learns
