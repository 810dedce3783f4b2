"""One exception hierarchy for everything prefgrasp raises on purpose.

Every error says what went wrong *and* what to do about it. Catch :class:`PrefGraspError`
to handle all of them.
"""

from __future__ import annotations

__all__ = [
    "PrefGraspError",
    "PluginNotFound",
    "DependencyNotInstalled",
    "ConfigError",
    "BackendError",
    "ExecutorUnavailable",
    "ModelFittingError",
    "InvalidPreference",
    "InvalidData",
    "InvalidRollout",
    "NoCandidates",
    "RunDirectoryError",
    "RunLocked",
    "RunLogDamaged",
    "ConformanceUnavailable",
]


class PrefGraspError(Exception):
    """Base class of every error raised deliberately by prefgrasp.

    ``exit_code``: the status ``prefgrasp`` exits with when the error ends a command (table in the README)."""

    exit_code = 2


class PluginNotFound(PrefGraspError, LookupError):
    """A component name that no installed plugin registers."""


class DependencyNotInstalled(PrefGraspError, ImportError):
    """A registered component whose third-party requirement is missing."""


class PluginNotInstalled(PluginNotFound, DependencyNotInstalled):
    """A component that a known plugin (registry.toml) provides, whose distribution is not installed: both a name
    that no installed plugin registers and a missing dependency, with the pip command that installs it."""


class ConfigError(PrefGraspError, ValueError):
    """An experiment configuration that does not validate."""


class BackendError(PrefGraspError, RuntimeError):
    """A simulator backend failed, diverged or was asked something it cannot do."""


class ExecutorUnavailable(PrefGraspError, ConnectionError):
    """An executor that cannot reach (or start) the cluster it is configured with, or whose workers were lost."""


class ModelFittingError(PrefGraspError, RuntimeError):
    """A reward model or policy could not be fitted to the data it was given."""


class InvalidData(PrefGraspError, ValueError):
    """Empty, non-finite, mis-shaped or degenerate numerical data."""


class InvalidPreference(InvalidData):
    """A preference that cannot be a data point (self-comparison, unknown item, bad label)."""


class InvalidRollout(InvalidData):
    """A rollout whose motion parameters or outcome cannot be used."""


class NoCandidates(InvalidData):
    """A candidate generator found no local context for an option at a global context (e.g. no antipodal pair on a
    thin object for one grasp type). The learner leaves that option out there; an object for which no option has a
    candidate is refused before learning."""


class RunDirectoryError(PrefGraspError, OSError):
    """A run directory that is missing, foreign, or inconsistent with its event log."""

    exit_code = 4


class RunLocked(RunDirectoryError):
    """A run directory that another live process is writing (it holds the directory's lock)."""

    exit_code = 3


class RunLogDamaged(RunDirectoryError):
    """An event log whose lines were edited, deleted, duplicated or reordered after they were written, or whose
    recorded config differs from the config the run is resumed with."""

    exit_code = 5


class ConformanceUnavailable(PrefGraspError, LookupError):
    """A component that cannot be run through its kind's conformance checks from the registry alone (its kind has no
    conformance class, or the checks need something only its plugin's own tests can provide)."""
