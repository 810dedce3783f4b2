import pytest

from prefgrasp_core.config import apply_overrides, dump_toml, parse_config, resolve_components
from prefgrasp_core.errors import ConfigError, PluginNotFound
from prefgrasp_core.experiment import expand_variants

BASE = {"task": {"type": "ballthrow"}, "rollouts": 10}


def test_defaults_validate():
    cfg = parse_config(BASE)
    assert cfg.lower_policy.type == "creps" and cfg.active.criterion == "laplace-kl"


@pytest.mark.parametrize("bad, field", [
    ({"rollouts": -1}, "rollouts"),
    ({"roll_outs": 5}, "roll_outs"),
    ({"active": {"threshold": float("nan")}}, "active.threshold"),
    ({"active": {"threshold": -0.1}}, "active.threshold"),
    ({"active": {"criterion": "bald", "threshold": 0.9}}, "BALD"),
    ({"options": [0, 0]}, "options"),
    ({"schedule": {"policy_update_every": 0}}, "schedule.policy_update_every"),
])
def test_invalid_values_name_the_field(bad, field):
    with pytest.raises(ConfigError) as exc:
        parse_config({**BASE, **bad})
    assert field in str(exc.value)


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
    raw = apply_overrides(BASE, ["lower_policy.epsilon=0.3", "active.criterion=\"always\"", "trials=2"])
    assert raw["lower_policy"]["epsilon"] == 0.3 and raw["trials"] == 2 and raw["active"]["criterion"] == "always"
    with pytest.raises(ConfigError):
        apply_overrides(BASE, ["no_equals_sign"])
    v = expand_variants({**BASE, "variants": {"a": {"active": {"threshold": 0.3}}, "b": {"options": [0]}}})
    assert v["a"]["active"]["threshold"] == 0.3 and v["b"]["options"] == [0] and "variants" not in v["a"]
    with pytest.raises(ConfigError):
        expand_variants({**BASE, "variants": {"bad": {"rollouts": "many"}}})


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
