"""The ``ray`` executor: an experiment's trials x variants as tasks on a Ray cluster."""

from .config import RayExecutorConfig
from .executor import RayExecutor

__all__ = ["RayExecutor", "RayExecutorConfig"]
