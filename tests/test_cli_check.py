"""``prefgrasp check NAME``: a component's conformance checks outside a test suite."""

import numpy as np
import pytest

from prefgrasp_core import QueryScheme, hookimpl
from prefgrasp_core.cli import main


class OutsiderScheme(QueryScheme):
    """Breaks the contract: its partner is never one of the candidates."""

    def __init__(self, config=None):
        pass

    def partner(self, new, candidates, view, rng: np.random.Generator):
        return min(candidates) - 1 if len(candidates) else None


class Broken:
    @hookimpl
    def prefgrasp_register_query_schemes(register):
        register("outsider", OutsiderScheme)


def test_passing_component(prefgrasp_use_registry, capsys):
    prefgrasp_use_registry()
    assert main(["check", "query_schemes:best"]) == 0
    out = capsys.readouterr().out
    assert "query_schemes:best" in out and "passed   test_partner_is_a_candidate" in out
    assert "4 passed" in out


def test_failing_component_prints_the_failure_and_exits_non_zero(prefgrasp_use_registry, capsys):
    prefgrasp_use_registry(Broken)
    assert main(["check", "outsider"]) == 1
    out = capsys.readouterr().out
    assert "failed   test_partner_is_a_candidate" in out and "passed   test_no_candidates" in out
    assert "assert p in (0, 1, 2, 3, 4)" in out  # the failing line of the check
    assert "1 passed, 3 failed" in out  # the question check fails with the partner


def test_unknown_name_lists_installed_components(prefgrasp_use_registry, capsys):
    prefgrasp_use_registry()
    assert main(["check", "no-such-thing"]) == 2
    err = capsys.readouterr().err
    assert "no installed component or plugin is named 'no-such-thing'" in err and "query_schemes:best" in err
    assert main(["check", "query_schemes:bets"]) == 2
    assert "Did you mean 'best'" in capsys.readouterr().err


def test_a_whole_plugin_and_a_component_that_only_its_plugin_can_check(capsys):
    pytest.importorskip("prefgrasp_ballthrow")
    from prefgrasp_core import plugins

    plugins.reset()
    try:
        assert main(["check", "ballthrow"]) == 0
    finally:
        plugins.reset()
    out = capsys.readouterr().out
    assert "tasks:ballthrow" in out and "passed   test_rollout_types_and_determinism" in out
    assert "simulators:ballthrow-analytic\n  not checked:" in out and "1 unavailable" in out


def test_nothing_checkable_is_a_failure(capsys):
    pytest.importorskip("prefgrasp_ballthrow")
    assert main(["check", "simulators:ballthrow-analytic"]) == 1
    assert "no conformance check could run" in capsys.readouterr().err
