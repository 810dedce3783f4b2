"""Helpers shared by the learner's tests."""

import numpy as np

from prefgrasp_core.config import parse_config, resolve_components
from prefgrasp_core.learner import HierarchicalLearner
from prefgrasp_core.runs.events import EventLog
from prefgrasp_core.testing import isolated_registry, toy


def toy_learner(tmp_path, cfg) -> HierarchicalLearner:
    """A learner on the toy task (registered in isolation) for config dict ``cfg``, logging to ``tmp_path``."""
    registry = isolated_registry([toy])
    parsed = parse_config(cfg)
    log = EventLog(tmp_path / "events.jsonl")
    return HierarchicalLearner(
        parsed, resolve_components(parsed, registry), registry, log, np.random.SeedSequence([0, 0])
    )
