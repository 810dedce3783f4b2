import pytest

from prefgrasp_core.config import apply_overrides, dump_toml, parse_config, resolve_components
from prefgrasp_core.errors import ConfigError, PluginNotFound
from prefgrasp_core.experiment import expand_variants

BASE = {"task": {"type": "ballthrow"}, "rollouts": 10}


def test_defaults_validate():
    cfg = parse_config(BASE)
    assert cfg.lower_policy.type == "creps" and cfg.active.criterion == "laplace-kl"


@pytest.mark.parametrize(
    "bad, field",
    [
        ({"rollouts": -1}, "rollouts"),
        ({"roll_outs": 5}, "roll_outs"),
        ({"active": {"threshold": float("nan")}}, "active.threshold"),
        ({"active": {"threshold": -0.1}}, "active.threshold"),
        ({"active": {"criterion": "bald", "threshold": 0.9}}, "BALD"),
        ({"active": {"criterion": "bald", "threshold": 0.6932}}, "threshold"),
        ({"active": {"criterion": "bald", "threshold": -0.01}}, "active.threshold"),
        ({"active": {"criterion": "mutual-information", "threshold": 1.0}}, "at most 1 bit"),
        ({"active": {"criterion": "mutual-information", "threshold": -0.01}}, "active.threshold"),
        ({"active": {"criterion": "laplace-kl", "threshold": -0.01}}, "active.threshold"),
        ({"active": {"criterion": "always", "threshold": -0.01}}, "active.threshold"),
        ({"active": {"min_rollouts_between": 0}}, "active.min_rollouts_between"),
        ({"active": {"max_rollouts_between": 0}}, "active.max_rollouts_between"),
        ({"active": {"min_rollouts_between": 5, "max_rollouts_between": 4}}, "max_rollouts_between (4)"),
        ({"active": {"budget": -1}}, "active.budget"),
        ({"active": {"budget": 2.5}}, "active.budget"),
        ({"active": {"stop_when_stable": {"tau": -1.0}}}, "active.stop_when_stable.tau"),
        ({"active": {"stop_when_stable": {"tau": 1.01}}}, "active.stop_when_stable.tau"),
        ({"active": {"stop_when_stable": {"window": 2}}}, "active.stop_when_stable.window"),
        ({"active": {"stop_when_stable": {"checks": 0}}}, "active.stop_when_stable.checks"),
        ({"active": {"stop_when_stable": {"windows": 5}}}, "active.stop_when_stable.windows"),
        ({"options": [0, 0]}, "options"),
        ({"schedule": {"policy_update_every": 0}}, "schedule.policy_update_every"),
    ],
)
def test_invalid_values_name_the_field(bad, field):
    with pytest.raises(ConfigError) as exc:
        parse_config({**BASE, **bad})
    assert field in str(exc.value)


@pytest.mark.parametrize(
    "active",
    [
        {"criterion": "bald", "threshold": 0.69},
        {"criterion": "mutual-information", "threshold": 0.999},
        {"criterion": "laplace-kl", "threshold": 5.0},  # the Laplace KL is not bounded
        {"criterion": "always", "threshold": 0.0},
        {"min_rollouts_between": 4, "max_rollouts_between": 4, "budget": 0},
        {"stop_when_stable": {"tau": 1.0, "window": 3, "checks": 1}},
    ],
)
def test_valid_gate_settings_are_accepted(active):
    assert parse_config({**BASE, "active": active}).active.limited == (
        set(active) - {"criterion", "threshold"} != set()
    )


def test_gate_limits_are_off_by_default_and_true_enables_the_stable_stop():
    assert not parse_config(BASE).active.limited
    stop = parse_config({**BASE, "active": {"stop_when_stable": True}}).active.stop_when_stable
    assert stop is not None and (stop.window, stop.tau, stop.checks) == (10, 0.9, 3)
    assert parse_config({**BASE, "active": {"stop_when_stable": False}}).active.stop_when_stable is None


def test_component_params_validated_by_plugin_model(prefgrasp_registry):
    cfg = parse_config({**BASE, "task": {"type": "x"}, "lower_policy": {"type": "creps", "epsilon": "inf"}})
    with pytest.raises((ConfigError, PluginNotFound)):
        resolve_components(cfg, prefgrasp_registry)


def test_lower_policy_bad_param(prefgrasp_plugin_registry):
    from prefgrasp_core import hookimpl

    class T:
        @hookimpl
        def prefgrasp_register_tasks(register):
            register("t", "x:y")

    reg = prefgrasp_plugin_registry(T)
    for bad in ({"epsilon": -1.0}, {"epsilon": float("nan")}, {"bandwidth": 0}, {"epsilonn": 0.3}):
        cfg = parse_config({**BASE, "task": {"type": "t"}, "lower_policy": {"type": "creps", **bad}})
        with pytest.raises(ConfigError) as exc:
            resolve_components(cfg, reg)
        assert "lower_policy" in str(exc.value) and list(bad)[0] in str(exc.value)


def test_unknown_component_name(prefgrasp_plugin_registry):
    from prefgrasp_core import hookimpl

    class T:
        @hookimpl
        def prefgrasp_register_tasks(register):
            register("ballthrow", "x:y")

    cfg = parse_config({**BASE, "oracle": {"type": "synthtic"}})
    with pytest.raises(PluginNotFound) as exc:
        resolve_components(cfg, prefgrasp_plugin_registry(T))
    assert "oracle.type" in str(exc.value) and "Did you mean 'synthetic'" in str(exc.value)


def test_overrides_and_variants():
    raw = apply_overrides(BASE, ["lower_policy.epsilon=0.3", 'active.criterion="always"', "trials=2"])
    assert raw["lower_policy"]["epsilon"] == 0.3 and raw["trials"] == 2 and raw["active"]["criterion"] == "always"
    with pytest.raises(ConfigError):
        apply_overrides(BASE, ["no_equals_sign"])
    v = expand_variants({**BASE, "variants": {"a": {"active": {"threshold": 0.3}}, "b": {"options": [0]}}})
    assert v["a"]["active"]["threshold"] == 0.3 and v["b"]["options"] == [0] and "variants" not in v["a"]
    with pytest.raises(ConfigError):
        expand_variants({**BASE, "variants": {"bad": {"rollouts": "many"}}})


def test_an_override_holds_in_every_variant_even_one_that_sets_the_key():
    """``--set active.threshold=0.1`` on a config whose variant sets its own threshold: the override wins there too
    (merged after the base, the variant's value used to win silently), and a variant that does not set it is left
    as it was."""
    raw = {
        **BASE,
        "active": {"threshold": 0.5},
        "variants": {"own": {"active": {"threshold": 0.3}, "trials": 2}, "dotted": {"active.threshold": 0.2}, "b": {}},
    }
    v = expand_variants(apply_overrides(raw, ["active.threshold=0.1"]))
    assert [v[name]["active"]["threshold"] for name in ("own", "dotted", "b")] == [0.1, 0.1, 0.1]
    assert v["own"]["trials"] == 2 and "active" not in apply_overrides(raw, ["active.threshold=0.1"])["variants"]["b"]
    named = apply_overrides(raw, ["variants.own.trials=3"])  # a variant's own key: that variant alone
    assert named["variants"]["own"]["trials"] == 3 and "trials" not in named["variants"]["b"]


def test_toml_round_trip():
    import tomllib

    raw = apply_overrides(BASE, ["lower_policy.epsilon=0.3", "options=[0, 1]"])
    assert tomllib.loads(dump_toml(raw)) == raw


def test_override_without_table_keeps_default_component_type():
    cfg = parse_config(apply_overrides(BASE, ["lower_policy.epsilon=0.3", "oracle.noise=0.5"]))
    assert cfg.lower_policy.type == "creps" and cfg.lower_policy.params == {"epsilon": 0.3}
    assert cfg.oracle.type == "synthetic"


def test_invalid_config_writes_no_run_directory(tmp_path, prefgrasp_use_registry):
    from prefgrasp_core.experiment import run_experiment

    prefgrasp_use_registry()
    with pytest.raises(PluginNotFound):
        run_experiment(BASE, out=tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()


# ---- nested components: one registry path, one error format -------------------------------------------------------


def _grasping_registry(prefgrasp_plugin_registry):
    import prefgrasp_grasping.plugin as grasping
    import prefgrasp_sim_mujoco.plugin as mujoco

    return prefgrasp_plugin_registry(grasping, mujoco)


GRASPING = {"task": {"type": "grasping"}, "rollouts": 10}


def _core_registry(prefgrasp_plugin_registry):
    """Built-ins plus a stand-in for BASE's task (its factory is never imported)."""
    from prefgrasp_core import hookimpl

    class T:
        @hookimpl
        def prefgrasp_register_tasks(register):
            register("ballthrow", "x:y")

    return prefgrasp_plugin_registry(T)


def test_nested_component_bad_type_names_the_dotted_path(prefgrasp_plugin_registry):
    reg = _grasping_registry(prefgrasp_plugin_registry)
    cfg = parse_config({**GRASPING, "task": {"type": "grasping", "simulator": {"type": "mujoko"}}})
    with pytest.raises(PluginNotFound) as exc:
        resolve_components(cfg, reg)
    assert str(exc.value).startswith("task.simulator.type: no simulator named 'mujoko' is installed")
    assert "Did you mean 'mujoco'?" in str(exc.value)
    cfg = parse_config({**BASE, "outcome_model": {"kernel": "s-e"}})
    with pytest.raises(PluginNotFound, match=r"^outcome_model\.kernel\.type: no kernel named 's-e'.*Did you mean 'se'"):
        resolve_components(cfg, _core_registry(prefgrasp_plugin_registry))


def test_nested_component_bad_field_names_the_dotted_path_and_the_component(prefgrasp_plugin_registry):
    reg = _grasping_registry(prefgrasp_plugin_registry)
    cfg = parse_config(
        {**GRASPING, "task": {"type": "grasping", "simulator": {"type": "mujoco", "timestep": -1.0, "timstep": 0.1}}}
    )
    with pytest.raises(ConfigError) as exc:
        resolve_components(cfg, reg)
    lines = str(exc.value).splitlines()
    assert lines[0] == "task (type 'grasping', from (in-process)) is invalid:"
    assert "  task.simulator.timestep: Input should be greater than 0 (simulator 'mujoco', from (in-process))" in lines
    assert any(line.startswith("  task.simulator.timstep: Extra inputs are not permitted") for line in lines)
    cfg = parse_config({**BASE, "parameter_model": {"kernel": {"type": "se", "variance": 0.0}}})
    with pytest.raises(
        ConfigError,
        match=r"parameter_model\.kernel\.variance: Input should be greater than 0 "
        r"\(kernel 'se', from prefgrasp-core\)",
    ):
        resolve_components(cfg, _core_registry(prefgrasp_plugin_registry))
    cfg = parse_config({**BASE, "outcome_model": {"kernel": 3}})
    with pytest.raises(ConfigError, match=r"outcome_model\.kernel: must be a component name or a table"):
        resolve_components(cfg, _core_registry(prefgrasp_plugin_registry))


def test_top_level_and_nested_components_share_the_lookup(prefgrasp_plugin_registry):
    """The same registry entry and config model serve a component wherever it is written."""
    from prefgrasp_core.component_spec import resolve_component

    reg = _grasping_registry(prefgrasp_plugin_registry)
    task = resolve_components(parse_config(GRASPING), reg)["task"][1]
    direct = resolve_component("simulators", {"type": "mujoco"}, registry=reg, path="simulator")
    assert task.simulator == direct and task.simulator.entry is reg["simulators"].get("mujoco")
    with pytest.raises(PluginNotFound, match=r"^simulator\.type: no simulator named 'mujoko'"):
        resolve_component("simulators", "mujoko", registry=reg, path="simulator")


def test_string_shorthand_means_a_table_with_only_the_type(prefgrasp_plugin_registry):
    reg = _grasping_registry(prefgrasp_plugin_registry)
    short = resolve_components(parse_config({**GRASPING, "task": {"type": "grasping", "simulator": "mujoco"}}), reg)
    table = resolve_components(
        parse_config({**GRASPING, "task": {"type": "grasping", "simulator": {"type": "mujoco"}}}), reg
    )
    assert short["task"][1].simulator == table["task"][1].simulator
    assert short["task"][1].model_dump()["simulator"]["type"] == "mujoco"
    models = resolve_components(
        parse_config({**BASE, "outcome_model": {"kernel": "se"}, "parameter_model": {"kernel": {"type": "se"}}}),
        _core_registry(prefgrasp_plugin_registry),
    )
    assert models["outcome_model"][1].kernel.config == models["parameter_model"][1].kernel.config
    assert models["outcome_model"][1].kernel.build(4).n_params == 5


def test_additive_kernel_without_its_plugin_names_the_install(monkeypatch):
    from prefgrasp_core import plugins
    from prefgrasp_core.errors import PluginNotInstalled

    monkeypatch.setenv("PREFGRASP_DISABLE_PLUGINS", "additive")
    plugins.reset()
    try:
        cfg = parse_config({**BASE, "outcome_model": {"kernel": "additive-se"}})
        with pytest.raises(PluginNotInstalled) as exc:
            resolve_components(cfg, plugins.get_registry())
    finally:
        monkeypatch.delenv("PREFGRASP_DISABLE_PLUGINS")
        plugins.reset()
    message = str(exc.value)
    assert message.startswith(
        "outcome_model.kernel.type: kernel 'additive-se' is provided by "
        "prefgrasp-kernels-additive, which is not installed"
    )
    assert "pip install" in message and "prefgrasp-kernels-additive" in message.split("pip install")[1]


def test_example_configs_validate_unchanged():
    """Every variant of the grasping examples (string kernels, simulator tables) resolves with the installed plugins."""
    import tomllib
    from pathlib import Path

    from prefgrasp_core import plugins

    root = Path(__file__).resolve().parents[1]
    registry = plugins.get_registry()
    for name in ("grasp_known.toml", "grasp_familiar.toml", "grasp_sloppy.toml", "grasp_poses.toml"):
        for variant, raw in expand_variants(tomllib.loads((root / "examples" / name).read_text())).items():
            components = resolve_components(parse_config(raw, source=f"{name} {variant}"), registry)
            if variant == "additive":
                assert components["outcome_model"][1].kernel.type == "additive-se"
                assert components["parameter_model"][1].kernel.entry.distribution == "prefgrasp-kernels-additive"


def test_load_config_records_the_config_files_directory_and_keeps_a_recorded_one(tmp_path):
    from prefgrasp_core.config import load_config

    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "exp.toml").write_text('[task]\ntype = "ballthrow"\n')
    cfg, raw = load_config(tmp_path / "a" / "exp.toml")
    assert cfg.config_dir == raw["config_dir"] == str((tmp_path / "a").resolve())
    (tmp_path / "copy.toml").write_text(f'config_dir = "{tmp_path / "a"}"\n[task]\ntype = "ballthrow"\n')
    assert load_config(tmp_path / "copy.toml")[0].config_dir == str(tmp_path / "a")  # a run's copy, resumed
