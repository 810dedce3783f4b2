"""The plugin's tests: the project's conformance class, the registration, and the scheme's own behaviour."""

import pytest
from pydantic import ValidationError

from prefgrasp_core.testing import QuerySchemeChecks
from prefgrasp_worst_scheme import plugin
from prefgrasp_worst_scheme.scheme import WorstConfig, WorstScheme


class TestWorstScheme(QuerySchemeChecks):
    def make_scheme(self):
        return WorstScheme()


def test_registered_through_the_hook(prefgrasp_plugin_registry):
    entry = prefgrasp_plugin_registry(plugin)["query_schemes"].get("worst")
    assert entry.load() is WorstScheme and entry.config_model() is WorstConfig


def test_picks_the_lowest_rated_of_the_pool():
    view = QuerySchemeChecks.make_view(10)  # rates item i as i
    assert WorstScheme().partner(9, [4, 2, 7], view, None) == 2
    assert WorstScheme(WorstConfig(pool=1)).partner(9, [4, 2, 7], view, None) == 7


def test_pool_must_be_positive():
    with pytest.raises(ValidationError, match="pool"):
        WorstConfig(pool=0)
