"""The preference data of a run: stored items (valid rollouts), answered comparisons and ties."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..interfaces import Rollout

__all__ = ["Item", "PreferenceData"]


@dataclass
class Item:
    """A valid rollout as an item of the preference model.

    ``s`` (d_s,) and ``omega`` (d_omega,) are the rollout's local context and motion parameters (the inputs of the
    context-parameter models and of the policy updates); ``features`` are the preference model's inputs.
    """

    rollout: int
    option: int
    s: np.ndarray
    omega: np.ndarray
    features: np.ndarray

    @classmethod
    def of(cls, rollout: Rollout, features: np.ndarray) -> Item:
        return cls(rollout.index, rollout.option, rollout.local.s, rollout.omega, features)


@dataclass
class PreferenceData:
    """Items in the order they were stored; ``pairs`` are [winner, loser] item indices, ``ties`` answered 'equal'
    (always recorded; data for the preference model when it models them, ``outcome_model.ties = "model"``)."""

    items: list[Item] = field(default_factory=list)
    pairs: list[tuple[int, int]] = field(default_factory=list)
    ties: list[tuple[int, int]] = field(default_factory=list)

    def item_matrix(self) -> np.ndarray:
        """(n, d) preference-model inputs of every item."""
        return np.stack([it.features for it in self.items])

    def pair_array(self) -> np.ndarray:
        """(m, 2) int64 [winner, loser] item indices."""
        return np.asarray(self.pairs, dtype=np.int64).reshape(-1, 2)

    def tie_array(self) -> np.ndarray:
        """(t, 2) int64 item indices of the pairs answered 'equal'."""
        return np.asarray(self.ties, dtype=np.int64).reshape(-1, 2)

    def option_items(self, option: int) -> list[int]:
        """Indices of the items of one option, oldest first."""
        return [i for i, it in enumerate(self.items) if it.option == option]

    def contexts_and_motions(self, items: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """(len(items), d_s) local contexts and (len(items), d_omega) motion parameters of the given items."""
        return (np.stack([self.items[i].s for i in items]), np.stack([self.items[i].omega for i in items]))
