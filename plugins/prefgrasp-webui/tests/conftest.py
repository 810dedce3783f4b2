"""Fixtures of the web oracle's tests: an isolated registry (ball throwing + web oracle), runs in a thread."""

from __future__ import annotations

import threading

import pytest


def pytest_configure(config):
    config.addinivalue_line("markers", "browser: drives headless Chromium (skipped when it is not installed)")


def small_config(rollouts: int = 2, **oracle) -> dict:
    """Ball throwing, 2 initial rollouts per option, a question after every rollout: 3 + rollouts questions."""
    return {
        "name": "webui-test",
        "seed": 5,
        "rollouts": rollouts,
        "task": {"type": "ballthrow"},
        "init": {"type": "random", "rollouts": 2},
        "schedule": {"policy_update_every": 5, "model_update_every": 50},
        "active": {"criterion": "always"},
        "evaluation": {"every": 1, "contexts": 2},
        "outcome_model": {"type": "gp-preference", "n_restarts": 0},
        "parameter_model": {"type": "gp-regression", "n_restarts": 0},
        "upper_policy": {"type": "gp-ucb", "samples": 5},
        "oracle": {"type": "web", "port": 0, **oracle},
    }


class BackgroundRun:
    """``fn()`` in a daemon thread; ``join()`` re-raises its exception."""

    def __init__(self, fn):
        self.result = None
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, args=(fn,), daemon=True)
        self.thread.start()

    def _run(self, fn):
        try:
            self.result = fn()
        except BaseException as exc:  # handed to the test thread
            self.error = exc

    @property
    def done(self) -> bool:
        return not self.thread.is_alive()

    def join(self, timeout: float = 60.0):
        self.thread.join(timeout)
        if self.thread.is_alive():
            raise AssertionError(f"the run did not finish within {timeout} s")
        if self.error is not None:
            raise self.error
        return self.result


@pytest.fixture
def webui_registry(prefgrasp_use_registry):
    import prefgrasp_ballthrow.plugin as ballthrow_plugin
    import prefgrasp_webui.plugin as webui_plugin

    return prefgrasp_use_registry(ballthrow_plugin, webui_plugin)


@pytest.fixture
def live_oracles(monkeypatch):
    """Every WebOracle created during the test; all are closed at teardown, so no run can hang the suite."""
    from prefgrasp_webui.oracle import WebOracle

    created = []
    original = WebOracle.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        created.append(self)

    monkeypatch.setattr(WebOracle, "__init__", init)
    yield created
    for oracle in created:
        oracle.close()


@pytest.fixture
def make_config():
    return small_config


@pytest.fixture
def in_background():
    return BackgroundRun
