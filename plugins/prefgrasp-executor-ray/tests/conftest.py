"""Ray for the plugin's tests: one authentication token for the session, one local cluster per module that asks."""

import os
import secrets

import pytest


@pytest.fixture(scope="session", autouse=True)
def ray_auth_token():
    """A token of the tests' own in ``RAY_AUTH_TOKEN``, for the whole session.

    Ray enables token authentication for a cluster that ``ray.init`` starts and, without a token, writes one to
    ``~/.ray/auth_token``; a process also keeps the first token it read, so every cluster it starts must share it.
    """
    saved = {name: os.environ.get(name) for name in ("RAY_AUTH_TOKEN", "RAY_AUTH_MODE")}
    os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(32))
    yield os.environ["RAY_AUTH_TOKEN"]
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


@pytest.fixture(scope="module")
def ray_cluster():
    """A local Ray cluster of 2 CPUs without a dashboard, for the whole module; the ray executor without an address
    uses it (this process's connection) instead of starting its own."""
    ray = pytest.importorskip("ray")
    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        object_store_memory=100 * 2**20,
        log_to_driver=False,
        logging_level="warning",
    )
    yield ray
    ray.shutdown()
