"""A policy over a task's view of the local context (``Task.policy_view``, ``ViewedPolicy``)."""

import numpy as np
import pytest

from prefgrasp_core.components.lower import CREPSConfig, CREPSPolicy
from prefgrasp_core.errors import InvalidData
from prefgrasp_core.policies.viewed import ViewedPolicy


def _inner(S0):
    return CREPSPolicy(np.zeros(2), np.eye(2), S0, CREPSConfig(), np.random.default_rng(0))


def test_every_call_goes_through_the_view():
    """s = (where, what): the view keeps what; contexts that differ only in where get one action."""
    view = lambda S: S[:, 1:]  # noqa: E731
    S0 = np.array([[0.0, 0.0], [5.0, 1.0], [-3.0, 2.0]])
    policy = ViewedPolicy(_inner(view(S0)), view, context_dim=2)
    S = np.array([[0.0, 1.0], [100.0, 1.0]])
    mean = policy.mean_action(S)
    assert mean[0] == pytest.approx(mean[1]) and policy.context_dim == 2 and policy.param_dim == 2
    info = policy.update(np.array([[0.0, 0.0], [9.0, 1.0], [1.0, 2.0], [7.0, 1.5]]), np.ones((4, 2)), np.arange(4.0))
    assert isinstance(info, dict) and policy.sample(S, np.random.default_rng(1)).shape == (2, 2)
    assert policy.to_dict()["viewed"] is True and policy.context_scale is None


def test_a_view_of_the_wrong_shape_is_refused():
    policy = ViewedPolicy(_inner(np.zeros((3, 1)) + [[0.0], [1.0], [2.0]]), lambda S: S, context_dim=2)
    with pytest.raises(InvalidData, match="policy view"):
        policy.mean_action(np.zeros((1, 2)))
