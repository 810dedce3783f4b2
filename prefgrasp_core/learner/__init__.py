"""The hierarchical learner (thesis Algorithm 1) and its parts: random streams, preference data, reward estimation
strategies and rollout planning."""

from .estimation import DualEstimation, JointPreferenceEstimation, RewardEstimation
from .learner import HierarchicalLearner
from .streams import Streams

__all__ = ["HierarchicalLearner", "Streams", "RewardEstimation", "DualEstimation", "JointPreferenceEstimation"]
