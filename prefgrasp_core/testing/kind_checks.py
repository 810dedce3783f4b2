"""Which conformance class checks each component kind, and how to bind a registered component to it.

:data:`CONFORMANCE_BY_KIND` is the one table to extend when a kind is added: its conformance class(es), a ``bind``
function that builds the class's ``make_*`` methods from a registry entry (with the entry's default parameters and
its kind's factory convention), and ``partner``: what the checks need besides the component —

* ``None``: nothing; every registered component of the kind is checked from the registry alone;
* ``"toy task"``: a task, for which the small :class:`~prefgrasp_core.testing.toy.ToyTask` stands in (fits
  task-agnostic components such as the core's; a component tied to its own task is checked by its plugin's tests);
* ``"plugin"``: something only the component's plugin can make (a simulator's setup); ``bind`` is None and the
  plugin's own tests subclass the conformance class.

:func:`conformance_class` returns a ready test class for one entry (collected by pytest like any ``Test*`` class);
``prefgrasp check`` and the core's meta-tests use it.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import ConformanceUnavailable
from ..registry import Entry

__all__ = [
    "CONFORMANCE_BY_KIND",
    "KindConformance",
    "UNCHECKED_CORE",
    "conformance_class",
    "default_params",
    "kind_conformance",
    "unchecked_reason",
]


@dataclass(frozen=True)
class KindConformance:
    #: names in :mod:`prefgrasp_core.testing`; ``bind`` picks one of them for a given component
    checks: tuple[str, ...]
    #: entry, registry -> (check class name, {method name: function}), or None when only the plugin can bind
    bind: Callable[[Entry, Any], tuple[str, dict[str, Callable]]] | None
    partner: str | None = None


def default_params(entry: Entry) -> Any:
    """What the learner passes a component configured without parameters: its config model's defaults, or None."""
    model = entry.config_model()
    return model.model_validate({}) if model is not None else None


def _toy_task():
    from .toy import ToyTask

    return ToyTask()


def _bind_task(entry, registry):
    return "TaskChecks", {"make_task": lambda self: entry.load()(default_params(entry), registry)}


def _bind_generator(entry, registry):
    return "CandidateGeneratorChecks", {
        "make_generator": lambda self: entry.load()(default_params(entry)),
        "make_task": lambda self: _toy_task(),
    }


def _bind_reward_model(entry, registry):
    from ..interfaces import PreferenceRewardModel, RegressionRewardModel

    make = lambda self, input_dim: entry.load()(input_dim, default_params(entry))  # noqa: E731
    probe = make(None, 2)
    for interface, checks in (
        (PreferenceRewardModel, "PreferenceModelChecks"),
        (RegressionRewardModel, "RegressionModelChecks"),
    ):
        if isinstance(probe, interface):
            return checks, {"make_model": make}
    raise ConformanceUnavailable(
        f"reward model {entry.name!r} ({entry.distribution}) is neither a PreferenceRewardModel nor a "
        "RegressionRewardModel; derive it from one of the two interfaces in prefgrasp_core.interfaces"
    )


def _bind_lower(entry, registry):
    return "LowerPolicyChecks", {
        "make_policy": lambda self, mean, cov, init_contexts, rng: entry.load()(
            mean, cov, init_contexts, default_params(entry), rng
        )
    }


def _bind_upper(entry, registry):
    return "UpperPolicyChecks", {"make_upper": lambda self: entry.load()(default_params(entry))}


def _bind_oracle(entry, registry):
    from .toy import toy_query

    return "OracleChecks", {
        "make_oracle": lambda self: entry.load()(task=_toy_task(), config=default_params(entry), seed=3, run_dir=None),
        "make_query": lambda self, query_id: toy_query(query_id),
    }


def _bind_query_scheme(entry, registry):
    return "QuerySchemeChecks", {"make_scheme": lambda self: entry.load()(default_params(entry))}


def _bind_executor(entry, registry):
    return "ExecutorChecks", {"make_executor": lambda self: entry.load()(default_params(entry))}


def _bind_kernel(entry, registry):
    return "KernelChecks", {"make_kernel": lambda self: entry.load()(self.input_dim, default_params(entry))}


CONFORMANCE_BY_KIND: dict[str, KindConformance] = {
    "tasks": KindConformance(("TaskChecks",), _bind_task),
    "simulators": KindConformance(("SimulatorChecks",), None, partner="plugin"),
    "candidate_generators": KindConformance(("CandidateGeneratorChecks",), _bind_generator, partner="toy task"),
    "reward_models": KindConformance(("PreferenceModelChecks", "RegressionModelChecks"), _bind_reward_model),
    "lower_policies": KindConformance(("LowerPolicyChecks",), _bind_lower),
    "upper_policies": KindConformance(("UpperPolicyChecks",), _bind_upper),
    "oracles": KindConformance(("OracleChecks",), _bind_oracle, partner="toy task"),
    "query_schemes": KindConformance(("QuerySchemeChecks",), _bind_query_scheme),
    "executors": KindConformance(("ExecutorChecks",), _bind_executor),
    "kernels": KindConformance(("KernelChecks",), _bind_kernel),
    "depth_cameras": KindConformance(("DepthCameraChecks",), None, partner="plugin"),
}

#: core components that need a person or a device: "kind:name" -> why, and where they are checked instead
#: (plugins declare theirs in registry.toml's ``unchecked``)
UNCHECKED_CORE = {
    "oracles:terminal": "answers come from a person at an interactive terminal; "
    "tests/test_plugin_contract.py runs OracleChecks on it with scripted keys",
}


def kind_conformance(kind: str) -> KindConformance:
    try:
        return CONFORMANCE_BY_KIND[kind]
    except KeyError:
        raise ConformanceUnavailable(
            f"component kind {kind!r} has no conformance class: write one (a ConformanceBase subclass in "
            "prefgrasp_core.testing) and add a row for it to CONFORMANCE_BY_KIND in "
            "prefgrasp_core/testing/kind_checks.py"
        ) from None


def unchecked_reason(entry: Entry) -> str | None:
    """Why ``entry`` is declared not to run through its kind's checks (core table or registry.toml), else None."""
    from ..known_plugins import load_known_plugins

    key = f"{entry.kind}:{entry.name}"
    if entry.distribution == "prefgrasp-core":
        return UNCHECKED_CORE.get(key)
    for plugin in load_known_plugins():
        if plugin.distribution == entry.distribution:
            return plugin.unchecked.get(key)
    return None


def conformance_class(entry: Entry, registry: Any = None) -> type:
    """A pytest test class running ``entry``'s kind's conformance checks on it (default parameters).

    ``registry`` is what a task's factory receives (default: the process-wide registry). Raises
    :class:`~prefgrasp_core.errors.ConformanceUnavailable` when the registry alone cannot bind the component.
    """
    from .. import testing

    contract = kind_conformance(entry.kind)
    reason = unchecked_reason(entry)
    if reason:
        raise ConformanceUnavailable(f"{entry.kind}:{entry.name} ({entry.distribution}) is not checked here: {reason}")
    if contract.bind is None:
        raise ConformanceUnavailable(
            f"{entry.kind}:{entry.name} ({entry.distribution}): {', '.join(contract.checks)} need something only "
            "its plugin can make (e.g. a simulator's setup); the plugin's own tests subclass the conformance class"
        )
    if registry is None:
        from ..plugins import get_registry

        registry = get_registry()
    check_name, methods = contract.bind(entry, registry)
    base = getattr(testing, check_name)
    name = "Test_" + re.sub(r"\W+", "_", f"{entry.kind}_{entry.name}")
    return type(
        name,
        (base,),
        {
            **methods,
            "__doc__": f"{check_name} on {entry.kind}:{entry.name} ({entry.distribution})",
            "_checked_entry": entry,
        },
    )
