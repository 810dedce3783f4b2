"""Abstract interfaces and the plain data types they exchange."""

from .components import (
    CandidateGenerator,
    LowerPolicy,
    PreferenceOracle,
    PreferenceRewardModel,
    QueryScheme,
    QueryView,
    RegressionRewardModel,
    RewardModel,
    Selection,
    UpperPolicy,
    as_matrix,
    as_pairs,
)
from .executor import Executor
from .task import Simulator, Task, Trajectory
from .types import (
    ANSWERS,
    Answer,
    EvaluationResult,
    GlobalContext,
    LocalContext,
    Query,
    Rollout,
    checked_answer,
    finite_vector,
    winner_index,
)

__all__ = [
    "ANSWERS",
    "Answer",
    "CandidateGenerator",
    "EvaluationResult",
    "Executor",
    "GlobalContext",
    "LocalContext",
    "LowerPolicy",
    "PreferenceOracle",
    "PreferenceRewardModel",
    "Query",
    "QueryScheme",
    "QueryView",
    "RegressionRewardModel",
    "RewardModel",
    "Rollout",
    "Selection",
    "Simulator",
    "Task",
    "Trajectory",
    "UpperPolicy",
    "as_matrix",
    "as_pairs",
    "checked_answer",
    "finite_vector",
    "winner_index",
]
