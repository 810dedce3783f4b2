"""Tasks and simulator backends.

A :class:`Task` defines *what* is learned: the global and local contexts, the options, the motion parameters, the
outcome features o = phi(tau) and, for synthetic oracles and evaluation, the true reward. A :class:`Simulator` defines
*how* a rollout is executed. The ball-throwing task carries its own analytic simulator; the grasping task runs on any
registered grasp simulator backend.

Base classes own the checks in public methods and call protected hooks that a plugin implements
(``execute`` checks, then calls ``_execute``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidData, InvalidRollout
from .types import GlobalContext, LocalContext, Phase, Rollout, finite_vector

__all__ = ["Simulator", "Task", "Trajectory"]


class Trajectory(dict[str, Any]):
    """What a simulator returns for one rollout: named arrays/scalars (``dict[str, Any]``) plus ``frames``."""

    frames: Any = None


class Simulator(ABC):
    """Executes rollouts. Subclasses implement :meth:`_execute`.

    ``execute`` refuses non-finite motion parameters before the backend sees them and refuses a backend answer
    containing non-finite numbers (a diverged simulation), raising :class:`~prefgrasp_core.errors.InvalidRollout`.
    """

    name: ClassVar[str] = "simulator"

    def execute(self, setup: Any, omega: np.ndarray, *, record: bool = False, seed: int | None = None) -> Trajectory:
        omega = finite_vector(omega, "motion parameters omega")
        traj = self._execute(setup, omega, record=record, seed=seed)
        if not isinstance(traj, Trajectory):
            traj = Trajectory(traj)
        for key, value in traj.items():
            arr = np.asarray(value) if not isinstance(value, (str, bytes)) else None
            if arr is not None and arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
                raise InvalidRollout(f"simulator {self.name!r} returned non-finite {key!r}: the simulation diverged")
        return traj

    @abstractmethod
    def _execute(self, setup: Any, omega: np.ndarray, *, record: bool, seed: int | None) -> Trajectory:
        """Run one rollout; return the trajectory summary the task's outcome features need."""

    def close(self) -> None:  # noqa: B027  # pragma: no cover - backends with resources override
        """Release backend resources."""


class Task(ABC):
    """A learning task: contexts, options, motion parameters, outcomes, and the synthetic true reward.

    Class attributes describe dimensions: ``option_names`` (K,), ``context_dim`` d_s (local context), ``param_dim``
    d_omega, ``outcome_dim`` d_o with ``outcome_names`` and their ``outcome_units`` (e.g. "m", "rad"; "" unitless).

    For a person (the terminal and web oracles) a task may also say what a rollout was in words —
    :meth:`context_words`, :meth:`rollout_summary` — and draw it, :meth:`picture`; the defaults say nothing more
    than the numbers.
    """

    name: ClassVar[str] = "task"
    option_names: tuple[str, ...] = ()
    context_dim: int = 0
    param_dim: int = 0
    outcome_dim: int = 0
    outcome_names: tuple[str, ...] = ()
    outcome_units: tuple[str, ...] = ()

    @property
    def n_options(self) -> int:
        return len(self.option_names)

    # -- for a person --------------------------------------------------------------------------------------------
    def context_words(self, context: GlobalContext) -> str:
        """The global context in words with units (default: its key)."""
        return str(context.key)

    def rollout_summary(self, rollout: Rollout) -> list[str]:
        """A few lines saying what happened in ``rollout``, with units (default: none)."""
        return []

    def picture(self, rollout: Rollout, directory: Path) -> tuple[Path | None, str]:
        """(path of a picture of ``rollout`` written under ``directory``, or None; why there is none, or "")."""
        return None, "this task draws no pictures"

    # -- contexts --------------------------------------------------------------------------------------------
    @abstractmethod
    def sample_global_context(self, rng: np.random.Generator) -> GlobalContext:
        """Draw the global context s~ ~ mu(s~) presented before a learning rollout."""

    @abstractmethod
    def evaluation_contexts(self, n: int, rng: np.random.Generator) -> list[GlobalContext]:
        """The fixed test contexts of learning-free evaluations."""

    def global_contexts(self) -> list[GlobalContext] | None:
        """Every global context the task can present, when they are a finite set (the objects of a grasping task);
        None (the default) for a continuum. With a finite set the learner checks before learning that each has a
        candidate for some option, and evaluations report their results per context key."""
        return None

    def learning_contexts(self) -> list[GlobalContext] | None:
        """The global contexts presented while learning, when they are a finite set: those of
        :meth:`global_contexts` that :meth:`sample_global_context` can draw (default: all of them). A task with
        contexts used only in evaluations (held-out objects) leaves those out, so that nothing learnt is built on
        them (``learner.policy_contexts = "task"``)."""
        return self.global_contexts()

    @abstractmethod
    def candidates(self, context: GlobalContext, option: int, n: int, rng: np.random.Generator) -> list[LocalContext]:
        """The task's own local-context candidates (used by the built-in ``task`` candidate generator); an empty list
        or :class:`~prefgrasp_core.errors.NoCandidates` (saying why) where the option has none at the context."""

    def policy_view(self, option: int) -> Callable[[np.ndarray], np.ndarray] | None:
        """What ``option``'s lower-level policy conditions on: a map of local contexts S (n, d_s) to the inputs of
        its context features (n, d_v) (:mod:`prefgrasp_core.policies.viewed`), or None for s itself (the thesis;
        default). For a task whose s holds coordinates that omega does not depend on. With ``learner.reward_view``
        the option's context-parameter model regresses on it too (:mod:`prefgrasp_core.learner.viewed_regression`)."""
        return None

    # -- initialisation --------------------------------------------------------------------------------------
    @abstractmethod
    def initial_policy(self, option: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean (d_omega,) and covariance (d_omega, d_omega) of the lower-level policy before learning."""

    @abstractmethod
    def initial_contexts(
        self, option: int, n: int, rng: np.random.Generator, options: Sequence[int]
    ) -> list[GlobalContext]:
        """Global contexts of the random initial rollouts of ``option`` when ``options`` are learned."""

    def demonstrations(self, option: int) -> list[tuple[GlobalContext, LocalContext, np.ndarray]]:
        """Hand-made (context, local context, omega) demonstrations; tasks without any raise."""
        raise InvalidData(f"task {self.name!r} provides no demonstrations; use init = {{type = 'random'}}")

    def check_demonstrations(self, rollouts: Sequence[Rollout]) -> None:  # noqa: B027  (optional hook)
        """Called once with the executed demonstrations (phase "init", in execution order) before anything is learned
        from them; raise :class:`~prefgrasp_core.errors.InvalidData` to refuse them (e.g. a grasping task whose
        demonstrations lift nothing on an object). Default: accept."""

    # -- execution ---------------------------------------------------------------------------------------------
    def is_feasible(self, context: GlobalContext, local: LocalContext, option: int, omega: np.ndarray) -> bool:
        """Thesis §3.3.2: False for motion parameters whose approach collides or is infeasible (resampled)."""
        return True

    def execute(
        self,
        index: int,
        context: GlobalContext,
        local: LocalContext,
        option: int,
        omega: np.ndarray,
        *,
        phase: Phase = "learn",
        record: bool = False,
        seed: int | None = None,
    ) -> Rollout:
        """Execute one rollout. Invalid outcomes come back with ``valid=False`` (logged, never modelled)."""
        if not 0 <= option < self.n_options:
            raise InvalidData(f"option {option} out of range: task {self.name!r} has options {self.option_names}")
        omega = finite_vector(omega, "motion parameters omega", self.param_dim)
        try:
            rollout = self._execute(index, context, local, option, omega, phase=phase, record=record, seed=seed)
        except InvalidRollout as exc:
            return Rollout.without_outcome(index, option, context, local, omega, self.outcome_dim, phase, str(exc))
        if rollout.outcome.shape != (self.outcome_dim,) or not np.all(np.isfinite(rollout.outcome)):
            rollout.valid = False
            rollout.info.setdefault("error", f"non-finite or mis-shaped outcome {rollout.outcome.tolist()}")
        return rollout

    @abstractmethod
    def _execute(
        self,
        index: int,
        context: GlobalContext,
        local: LocalContext,
        option: int,
        omega: np.ndarray,
        *,
        phase: Phase,
        record: bool,
        seed: int | None,
    ) -> Rollout:
        """Run the rollout and compute its outcome features."""

    # -- synthetic reward and evaluation ---------------------------------------------------------------------
    @abstractmethod
    def true_reward(self, rollout: Rollout) -> float:
        """The hidden reward the synthetic oracle answers from (never shown to a model)."""

    def best_rewards(self, context: GlobalContext) -> np.ndarray | None:
        """Best reward each option can reach at ``context`` (K,), for regret and the correct option; None if unknown."""
        return None

    def correct_options(self, context: GlobalContext) -> set[int] | None:
        """The options counted as correct at ``context``; default: argmax of :meth:`best_rewards`."""
        best = self.best_rewards(context)
        if best is None:
            return None
        return {int(np.argmax(best))}

    def describe(self) -> dict[str, Any]:
        return {
            "task": self.name,
            "options": list(self.option_names),
            "context_dim": self.context_dim,
            "param_dim": self.param_dim,
            "outcome_dim": self.outcome_dim,
            "outcomes": list(self.outcome_names),
        }
