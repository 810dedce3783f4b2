"""Choosing a rollout: the upper-level choice of (s*, k*) and a feasible omega from the lower-level policy.

Thesis §3.2.1 (expected CGP-UCB over every option's candidates, Eq. 3.9–3.11, 3.17) and §3.3.2 (infeasible motion
parameters are resampled; candidates for which an option's policy has no feasible motion are left out). An option
for which the candidate generator finds nothing at a context (:class:`~prefgrasp_core.errors.NoCandidates`) is left
out there, logged once per (context, option) as a ``no_candidates`` event.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..config import ScheduleConfig
from ..errors import NoCandidates
from ..interfaces import CandidateGenerator, GlobalContext, LocalContext, LowerPolicy, UpperPolicy
from ..interfaces.components import Predictor
from ..runs.events import EventLog
from .matching_prior import PriorVariance, evidence_weight, tempered_candidates
from .omega_choice import ucb_omega

__all__ = ["Planner"]


class Planner:
    """Plans rollouts with the learner's current policies and context-parameter reward models.

    ``policies`` and ``counts`` (rollouts per option) are the learner's own, read when a plan is made.
    """

    def __init__(
        self,
        task,
        options: Sequence[int],
        generator: CandidateGenerator,
        upper: UpperPolicy,
        n_candidates: int,
        schedule: ScheduleConfig,
        policies: Mapping[int, LowerPolicy],
        predict_reward: Predictor,
        counts: Mapping[int, int],
        log: EventLog,
        prior_variance: PriorVariance | None = None,
        omega_choice: dict | None = None,
    ):
        self.task = task
        self.options = list(options)
        self.generator = generator
        self.upper = upper
        self.n_candidates = n_candidates
        self.schedule = schedule
        self.policies = policies
        self.predict_reward = predict_reward
        self.counts = counts
        self.log = log
        self._missing: set[tuple[str, int]] = set()  # (context key, option) already logged without candidates
        self.prior_variance = prior_variance  # given: the matching error yields to evidence (.matching_prior)
        self.matching_weight = 1.0  # the weight of d at the last choice (1 without prior_variance)
        self.omega_choice = omega_choice  # {samples, widen, beta}: learning omegas picked by the reward model

    def choose(self, ctx: GlobalContext, rng: np.random.Generator, explore: bool) -> tuple[int, LocalContext]:
        """(option k*, local context s*) for ``ctx``: exploring (learning) or greedy (evaluation)."""
        cands = self.candidates(ctx, rng)
        cands = self.screen(ctx, cands, rng if explore else None)
        shown = cands
        if self.prior_variance is not None:
            self.matching_weight = evidence_weight(cands, self.policies, self.predict_reward, self.prior_variance)
            shown = tempered_candidates(cands, self.matching_weight)
        sel = self.upper.select(shown, self.predict_reward, self._sample_omegas, self.counts, rng, explore=explore)
        return sel.option, cands[sel.option][sel.candidate]

    def candidates(self, ctx: GlobalContext, rng: np.random.Generator) -> dict[int, list[LocalContext]]:
        """Every option's candidates at ``ctx``; options without any are left out (NoCandidates if all are)."""
        cands: dict[int, list[LocalContext]] = {}
        for k in self.options:
            try:
                cands[k] = self.generator.generate(self.task, ctx, k, self.n_candidates, rng)
            except NoCandidates as exc:
                if (ctx.key, k) not in self._missing:
                    self._missing.add((ctx.key, k))
                    self.log.append("no_candidates", context=ctx.key, option=k, reason=str(exc))
        if not cands:
            names = [self.task.option_names[k] for k in self.options]
            raise NoCandidates(
                f"no candidate for any option {names} at {ctx.key!r}: the candidate generator finds no grasp "
                f"location on it; leave {ctx.key!r} out of the task's contexts (objects) or use another generator"
            )
        return cands

    def check_contexts(self, contexts, rng: np.random.Generator) -> dict[str, dict[int, list[np.ndarray]]]:
        """Before learning: every context has a candidate for some option (NoCandidates naming the first that has
        none); options without candidates at a context are logged (``no_candidates``) and left out there. Returns
        the candidates' local contexts s, ``{context key: {option: [s, ...]}}``."""
        return {
            ctx.key: {k: [np.asarray(c.s, float) for c in cands] for k, cands in self.candidates(ctx, rng).items()}
            for ctx in contexts
        }

    def _sample_omegas(self, k: int, S: np.ndarray, m: int, rng) -> np.ndarray:
        return self.policies[k].sample(S, rng)

    def screen(self, ctx, cands: dict[int, list[LocalContext]], rng) -> dict[int, list[LocalContext]]:
        """§3.3.2 at the upper level: the candidates for which option k's policy has a feasible motion -- its mean
        action, or (``rng`` given, while learning) one of ``screen_samples`` samples. Options left with none are
        dropped; if no candidate of any option passes, all are kept (the rollout is then logged as infeasible)."""
        if not self.schedule.screen_candidates:
            return cands
        out = {}
        for k, cs in cands.items():
            keep = [c for c in cs if self._has_feasible_motion(k, ctx, c, rng)]
            if keep:
                out[k] = keep
        return out or cands

    def _has_feasible_motion(self, k: int, ctx, local, rng) -> bool:
        if self.task.is_feasible(ctx, local, k, self.policies[k].mean_action(local.s[None])[0]):
            return True  # no random draw: tasks without infeasible motions keep their random streams
        if rng is None:
            return False
        return any(
            self.task.is_feasible(ctx, local, k, self.policies[k].sample(local.s[None], rng)[0])
            for _ in range(self.schedule.screen_samples)
        )

    def feasible_omega(self, k: int, ctx, local, rng, choose: bool = False) -> np.ndarray | None:
        """§3.3.2: draw omega ~ pi^k(.|s) until the task accepts it; then the policy mean; None if neither is.
        ``choose`` (a learning rollout) with ``omega_choice`` set: the reward model's pick among draws
        (:mod:`.omega_choice`), falling back to the above if none of them is feasible."""
        if choose and self.omega_choice is not None:
            picked = ucb_omega(
                self.policies[k],
                self.predict_reward,
                k,
                local.s,
                lambda w: self.task.is_feasible(ctx, local, k, w),
                rng,
                **self.omega_choice,
            )
            if picked is not None:
                return picked
        for _ in range(self.schedule.max_resample):
            omega = self.policies[k].sample(local.s[None], rng)[0]
            if self.task.is_feasible(ctx, local, k, omega):
                return omega
        mean = self.policies[k].mean_action(local.s[None])[0]
        if self.task.is_feasible(ctx, local, k, mean):
            return mean
        self.log.append("infeasible", option=k, context=ctx.key, attempts=self.schedule.max_resample)
        return None
