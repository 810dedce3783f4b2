"""The hierarchical learner (thesis Algorithm 1); it lives in :mod:`prefgrasp_core.learner`."""

from .learner import HierarchicalLearner, Streams

__all__ = ["HierarchicalLearner", "Streams"]
