"""The seeded random streams of one trial."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Streams"]


@dataclass
class Streams:
    """Independent seeded random streams of one trial (spawned from one SeedSequence).

    ``plan``: contexts, candidates, upper-level choices, omega draws and query schemes; ``fit``: reward-model
    optimiser restarts; ``policy``: the lower-level policies' construction. The oracle and the simulator get seeds,
    the evaluation its own fixed seed (shared by all trials).
    """

    plan: np.random.Generator
    fit: np.random.Generator
    policy: np.random.Generator
    oracle_seed: int
    sim_seed: int
    eval_seed: int

    @classmethod
    def from_seed(cls, seed_seq: np.random.SeedSequence, eval_seed: int) -> Streams:
        plan, fit, policy, oracle, sim = seed_seq.spawn(5)
        return cls(
            plan=np.random.default_rng(plan),
            fit=np.random.default_rng(fit),
            policy=np.random.default_rng(policy),
            oracle_seed=int(oracle.generate_state(1)[0]),
            sim_seed=int(sim.generate_state(1)[0]),
            eval_seed=eval_seed,
        )
