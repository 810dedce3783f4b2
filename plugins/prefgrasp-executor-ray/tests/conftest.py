"""One local Ray cluster per test module that asks for it (starting one takes seconds): loopback, no dashboard."""

import os
import secrets

import pytest

_AUTH_VARIABLES = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN")


@pytest.fixture(scope="module")
def ray_cluster():
    """A local Ray cluster of 2 CPUs bound to 127.0.0.1 without a dashboard, for the whole module; the ray executor
    without an address uses it (this process's connection) instead of starting its own.

    Ray enables token authentication for a cluster that ``ray.init`` starts and, without a token, writes one to
    ``~/.ray/auth_token``: the tests give it a token of their own in ``RAY_AUTH_TOKEN`` instead.
    """
    ray = pytest.importorskip("ray")
    saved = {name: os.environ.get(name) for name in _AUTH_VARIABLES}
    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        object_store_memory=100 * 2**20,
        log_to_driver=False,
        logging_level="warning",
    )
    try:
        yield ray
    finally:
        ray.shutdown()
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
