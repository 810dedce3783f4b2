"""Ctrl-C during `prefgrasp run` names the run directory to resume, not a placeholder."""

import prefgrasp_core.experiment as experiment
from prefgrasp_core.cli import main
from prefgrasp_core.runs.directory import run_root


def test_ctrl_c_prints_the_real_run_directory(tmp_path, monkeypatch, capsys):
    config = tmp_path / "exp.toml"
    config.write_text('name = "interrupted"\nrollouts = 1\n[task]\ntype = "ballthrow"\n')

    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment, "_execute", interrupted)
    out = tmp_path / "my run"
    assert main(["run", str(config), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert f"prefgrasp resume '{out}'" in err and "RUN_DIR" not in err
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(config)]) == 130
    assert "prefgrasp resume runs/interrupted-" in capsys.readouterr().err


def test_run_root_of_a_trial_directory(tmp_path):
    assert run_root(tmp_path / "variants" / "ours" / "trial-2") == tmp_path
    assert run_root(tmp_path) == tmp_path
    assert run_root(tmp_path / "trial-0") == tmp_path / "trial-0"
