"""Bad Ray addresses and a missing plugin fail at once, naming what to do; no cluster is started here."""

from __future__ import annotations

import os
import socket
import time

import pytest

from prefgrasp_core import plugins
from prefgrasp_core.config import parse_config, resolve_components
from prefgrasp_core.errors import ConfigError, DependencyNotInstalled, ExecutorUnavailable, PluginNotInstalled
from prefgrasp_core.testing.executor_checks import scaled_sum
from prefgrasp_executor_ray import RayExecutor, RayExecutorConfig

BASE = {"task": {"type": "ballthrow"}}


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_address_fails_within_seconds_naming_it():
    address = f"ray://127.0.0.1:{_closed_port()}"
    t0 = time.monotonic()
    with pytest.raises(ExecutorUnavailable, match=f"executor.address = '{address}'"):
        RayExecutor({"address": address}).map(scaled_sum, [(1, 2)], 1)
    assert time.monotonic() - t0 < 5


def test_an_address_that_is_not_a_ray_client_server_fails_after_the_timeout():
    """Something accepts TCP connections there but never speaks gRPC: refused after connect_timeout_s."""
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        address = f"ray://127.0.0.1:{server.getsockname()[1]}"
        t0 = time.monotonic()
        with pytest.raises(ExecutorUnavailable, match=f"executor.address = '{address}'.*no Ray Client server"):
            RayExecutor({"address": address, "connect_timeout_s": 1.0}).map(scaled_sum, [(1, 2)], 1)
        assert time.monotonic() - t0 < 5


def test_auto_without_a_cluster_on_this_machine_fails_within_seconds(monkeypatch, tmp_path):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    t0 = time.monotonic()
    with pytest.raises(ExecutorUnavailable, match="executor.address = 'auto'.*ray start --head"):
        RayExecutor({"address": "auto"}).map(scaled_sum, [(1, 2)], 1)
    assert time.monotonic() - t0 < 10


@pytest.mark.parametrize("address", ["10.0.0.1:6379", "ray://host", "http://host:10001", "ray://h:0", ""])
def test_a_malformed_address_is_refused_by_the_config(address):
    cfg = parse_config({**BASE, "executor": {"type": "ray", "address": address}})
    with pytest.raises(ConfigError, match="executor.address"):
        resolve_components(cfg, plugins.get_registry())


def test_the_config_keeps_good_addresses():
    assert RayExecutorConfig(address="ray://head.example:10001").client_host_port() == ("head.example", 10001)
    assert RayExecutorConfig(address="ray://[::1]:10001").client_host_port() == ("::1", 10001)
    assert RayExecutorConfig(address="auto").client_host_port() is None


def test_the_ray_executor_without_its_plugin_names_the_install(monkeypatch):
    monkeypatch.setenv("PREFGRASP_DISABLE_PLUGINS", "ray")
    plugins.reset()
    try:
        cfg = parse_config({**BASE, "executor": {"type": "ray"}})
        with pytest.raises(PluginNotInstalled) as exc:
            resolve_components(cfg, plugins.get_registry())
    finally:
        monkeypatch.delenv("PREFGRASP_DISABLE_PLUGINS")
        plugins.reset()
    assert "pip install plugins/prefgrasp-executor-ray" in str(exc.value)


def test_without_ray_the_executor_names_the_install(monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(DependencyNotInstalled, match="pip install 'ray==2.60.0'"):
        RayExecutor().map(scaled_sum, [(1, 2)], 1)


def test_without_an_address_a_local_cluster_is_started_for_the_run_and_stopped(monkeypatch):
    """Token authentication on, no dashboard, this machine's CPUs as asked, nothing left running after the run."""
    ray = pytest.importorskip("ray")
    monkeypatch.delenv("RAY_AUTH_MODE", raising=False)  # unset: ray.init turns token authentication on
    assert not ray.is_initialized()
    seen = []

    def inspect_cluster(result):  # runs in this process while the cluster is up
        node = ray._private.worker._global_node  # Ray's own record of the cluster it started
        seen.append((os.environ.get("RAY_AUTH_MODE"), node.webui_url, ray.cluster_resources()["CPU"]))

    assert RayExecutor({"num_cpus": 1}).map(scaled_sum, [(1, 2), (3, 4)], 2, on_done=inspect_cluster) == [12, 34]
    auth, dashboard_url, cpus = seen[0]
    assert auth == "token" and cpus == 1
    assert dashboard_url == ""  # no dashboard served (Ray keeps a minimal API process for its job and state APIs)
    assert not ray.is_initialized()
