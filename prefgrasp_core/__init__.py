"""prefgrasp: learn versatile robot grasps from human pairwise preferences.

Public API: :data:`hookimpl` for plugins, the interfaces, :func:`load_plugins` / :func:`get_registry`,
:func:`run_experiment` and :func:`resume_experiment`. Importing this package imports no simulator.
"""

from __future__ import annotations

from .errors import (
    BackendError,
    ConfigError,
    DependencyNotInstalled,
    InvalidData,
    InvalidPreference,
    InvalidRollout,
    ModelFittingError,
    PluginNotFound,
    PrefGraspError,
    RunDirectoryError,
)
from .hookspecs import hookimpl, hookspec
from .interfaces import (
    CandidateGenerator,
    GlobalContext,
    LocalContext,
    LowerPolicy,
    PreferenceOracle,
    PreferenceRewardModel,
    Query,
    QueryScheme,
    RegressionRewardModel,
    RewardModel,
    Rollout,
    Simulator,
    Task,
    Trajectory,
    UpperPolicy,
)

__version__ = "0.1.0"


def get_registry():
    """The component registry: built-ins plus installed plugins (see :mod:`prefgrasp_core.plugins`)."""
    from .plugins import get_registry as _get

    return _get()


def load_plugins():
    """(Re)load built-ins and entry-point plugins; returns the registry."""
    from .plugins import get_registry as _get, reset

    reset()
    return _get()


def run_experiment(*args, **kwargs):
    from .experiment import run_experiment as _run

    return _run(*args, **kwargs)


def resume_experiment(*args, **kwargs):
    from .experiment import resume_experiment as _resume

    return _resume(*args, **kwargs)


__all__ = [
    "BackendError",
    "CandidateGenerator",
    "ConfigError",
    "DependencyNotInstalled",
    "GlobalContext",
    "InvalidData",
    "InvalidPreference",
    "InvalidRollout",
    "LocalContext",
    "LowerPolicy",
    "ModelFittingError",
    "PluginNotFound",
    "PrefGraspError",
    "PreferenceOracle",
    "PreferenceRewardModel",
    "Query",
    "QueryScheme",
    "RegressionRewardModel",
    "RewardModel",
    "Rollout",
    "RunDirectoryError",
    "Simulator",
    "Task",
    "Trajectory",
    "UpperPolicy",
    "get_registry",
    "hookimpl",
    "hookspec",
    "load_plugins",
    "resume_experiment",
    "run_experiment",
]
