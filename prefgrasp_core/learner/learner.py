"""The hierarchical learner with dual reward estimation from preferences (thesis Algorithm 1).

Per learning rollout: observe the global context; generate local contexts per option; the upper-level policy picks
(s*, k*) by expected CGP-UCB (Eq. 3.9–3.11, 3.17); the lower-level policy of k* samples omega, resampled while the task
says it is infeasible (§3.3.2) — both in :mod:`.planning`; the rollout is executed and its outcome o = phi(tau)
stored; the query scheme picks a stored outcome to compare with, and the person (oracle) is asked only if the gate
says so (:mod:`.gate`: the expected information gain exceeds lambda, Eq. 3.7, within optional limits); each answer
updates the preference model's MAP. Every n rollouts of option k its policy is updated by contextual REPS on rewards
predicted by the reward model; every m rollouts all reward models are refitted with their hyperparameters
(``learner.refit_growth``: only once the data grew by that fraction since the last optimisation; in between they are
refitted with the hyperparameters kept). How
rewards are estimated from preferences — with an outcome reward model (the thesis) or without one (its no-ORM
baseline) — is the :mod:`.estimation` strategy.

On resume, rollouts and answers already in the event log are taken from it (:mod:`prefgrasp_core.runs.replay`).
This module imports no backend: everything task-specific comes through the interfaces.

Undo: an oracle may report answers the person withdrew (``PreferenceOracle.retractions``). Before its next question
the learner logs a ``retraction`` event for each, drops that answer's pairs or ties (and its count), refits the
preference model and asks about the same rollouts again (a new question, logged with ``reask_of``). On resume the
``retraction`` events are replayed from the log at the same point, so the continuation is the same.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from ..config import ExperimentConfig
from ..errors import InvalidData, ModelFittingError
from ..evaluation import RECENT_ITEMS, Evaluator, ranking_concordance
from ..interfaces import EvaluationResult, GlobalContext, LocalContext, Query, QueryView, Rollout, winner_index
from ..interfaces.types import Phase
from ..policies.viewed import ViewedPolicy
from ..runs.events import EventLog
from ..runs.replay import check_logged_query, logged_answer, logged_rollout
from ..runs.serialize import plain_info
from .data import Item, PreferenceData
from .estimation import make_estimation
from .gate import QueryGate
from .guards import Guards
from .planning import Planner
from .streams import Streams

__all__ = ["HierarchicalLearner"]

Plan = tuple[GlobalContext, LocalContext, "np.ndarray | None"]


class _Components:
    """The resolved components of a config: ``make(key, *args, **kw)`` calls the factory registered under ``key``;
    ``params(key)`` is its validated config model (None for a component without one)."""

    def __init__(self, components: dict[str, tuple[Any, Any]]):
        self._components = components

    def make(self, key: str, *args, **kw) -> Any:
        return self._components[key][0].load()(*args, **kw)

    def params(self, key: str) -> Any:
        params = self._components[key][1]
        return None if isinstance(params, dict) else params

    def reward_model(self, key: str, input_dim: int, **options) -> Any:
        return self.make(key, input_dim, self.params(key), **options)


class HierarchicalLearner:
    """Algorithm 1. ``components`` is the output of :func:`prefgrasp_core.config.resolve_components`."""

    def __init__(
        self,
        cfg: ExperimentConfig,
        components: dict[str, tuple[Any, Any]],
        registry,
        log: EventLog,
        seed_seq: np.random.SeedSequence,
        run_dir=None,
    ):
        self.cfg = cfg
        self.log = log
        self.streams = Streams.from_seed(seed_seq, cfg.evaluation.seed)
        self._components = c = _Components(components)
        self.task = c.make("task", c.params("task"), registry)
        self.options = self._checked_options()
        self.generator = c.make("candidates", c.params("candidates"))
        self.upper = c.make("upper_policy", c.params("upper_policy"))
        self.query_scheme = c.make("query", c.params("query"))
        self.oracle = c.make(
            "oracle", task=self.task, config=c.params("oracle"), seed=self.streams.oracle_seed, run_dir=run_dir
        )
        self.policies: dict[int, Any] = {}
        self.data = PreferenceData()
        self.estimation = make_estimation(
            cfg.use_outcome_model,
            c.reward_model,
            self.task,
            self.options,
            self.policies,
            self.data,
            self.streams.fit,
            reward_source=cfg.reward_source,
            incremental=cfg.learner.incremental,
            evidence_subset=cfg.learner.refit_subset,
            reward_view=cfg.learner.reward_view,
        )
        self.items_at_optimisation = 0  # stored items at the last hyperparameter optimisation (refit_growth)
        self.gate = QueryGate(
            cfg.active, self.estimation.information_gain, self.estimation.outcome_reward, lambda: len(self.data.items)
        )
        self.rollouts: list[Rollout] = []
        self.guards = Guards(log, run_dir)
        self.answers: list[Any] = []  # every answer, in order (for the guards)
        self.n_queries = 0  # questions asked (answered or skipped)
        self.n_skipped = 0
        self.n_withdrawn = 0  # answered questions whose answer the person withdrew (undo)
        self._answer_effects: dict[int, tuple[tuple[int, ...], Any, Phase, list, list]] = {}
        self._pending_retractions: list[int] = []
        self.answered = {"init": 0, "learn": 0}  # answered questions by the phase of the newer rollout
        self.counts = {k: 0 for k in self.options}
        self.valid_since_update = {k: 0 for k in self.options}
        self.evaluations: list[EvaluationResult] = []
        self.learning_rollouts = 0
        self.timing: list[dict[str, float]] = []
        self._weighs_evidence = cfg.learner.matching_prior == "evidence"
        self.planner = Planner(
            self.task,
            self.options,
            self.generator,
            self.upper,
            cfg.candidates_per_option,
            cfg.schedule,
            self.policies,
            self.estimation.predict_reward,
            self.counts,
            log,
            prior_variance=self.estimation.reward_prior_variance if self._weighs_evidence else None,
            omega_choice=None
            if cfg.learner.omega_choice == "policy"
            else {
                "samples": cfg.learner.omega_samples,
                "widen": cfg.learner.omega_widen,
                "beta": cfg.learner.omega_beta,
            },
        )
        if self._weighs_evidence:  # refused now, not after the first answers
            for k in self.options:
                self.estimation.reward_prior_variance(
                    k, np.zeros((1, self.task.context_dim)), np.zeros((1, self.task.param_dim))
                )
        contexts = self.task.evaluation_contexts(cfg.evaluation.contexts, np.random.default_rng(cfg.evaluation.seed))
        self.evaluator = Evaluator(
            self.task,
            self.planner,
            self.policies,
            contexts,
            self.streams.eval_seed,
            per_context=self.task.global_contexts() is not None,
        )

    def _checked_options(self) -> list[int]:
        options = list(self.cfg.options) if self.cfg.options is not None else list(range(self.task.n_options))
        bad = [k for k in options if k >= self.task.n_options]
        if bad:
            raise InvalidData(
                f"options {bad} do not exist: task {self.task.name!r} has options "
                f"{list(enumerate(self.task.option_names))}"
            )
        return options

    @property
    def ties(self) -> list[tuple[int, int]]:
        return self.data.ties

    # ------------------------------------------------------------------------------------------ initialisation --
    def initialise(self) -> None:
        """Random initial rollouts (or demonstrations) per option, then a full model and policy update."""
        plans = {k: self._initial_plans(k) for k in self.options}
        contexts = self.task.global_contexts()
        by_task = contexts is not None and self.cfg.learner.policy_contexts == "task"
        task_contexts = self._presented_candidates(contexts) if by_task else {k: [] for k in self.options}
        for k in self.options:
            S0 = np.stack([local.s for _, local, _ in plans[k]] + task_contexts[k])
            mean, cov = self.task.initial_policy(k)
            view = self.task.policy_view(k)
            policy = self._components.make(
                "lower_policy",
                np.asarray(mean, float),
                np.asarray(cov, float),
                S0 if view is None else np.asarray(view(S0), float),
                self._components.params("lower_policy"),
                self.streams.policy,
            )
            self.policies[k] = policy if view is None else ViewedPolicy(policy, view, self.task.context_dim)
        # Demonstrations are all executed and checked before the first question about them: a person is never
        # asked about demonstrations that the task then refuses. Random initial rollouts are asked about as they come.
        demonstrations = self.cfg.init.type == "demonstrations"
        longest = max(len(p) for p in plans.values())
        for i in range(longest):  # interleave options so consecutive comparisons span them, as during learning
            for k in self.options:
                if i < len(plans[k]):
                    ctx, local, omega = plans[k][i]
                    if omega is None:
                        omega = self.planner.feasible_omega(k, ctx, local, self.streams.plan)
                    self._do_rollout(ctx, local, k, omega, phase="init", store=not demonstrations)
        if demonstrations:  # the rollouts just executed: nothing is simulated twice
            executed = [r for r in self.rollouts if r.phase == "init"]
            self.task.check_demonstrations(executed)
            for rollout in executed:
                if rollout.valid:
                    self._store(rollout)
        if contexts is not None and not by_task:
            self._check_contexts(contexts)
        self._update_models()
        for k in self.options:
            self._update_policy(k)

    def _check_contexts(self, contexts) -> dict[str, dict[int, list[np.ndarray]]]:
        """Every context's candidates tried once, in a stream of their own (the learner's streams are not touched)."""
        return self.planner.check_contexts(contexts, np.random.default_rng([self.streams.sim_seed, 2**32 - 1]))

    def _presented_candidates(self, contexts) -> dict[int, list[np.ndarray]]:
        """Each option's candidate local contexts over the task's learning contexts (never the evaluation-only ones):
        those among ``contexts`` (all checked) from the check, the others (e.g. a rest pose of their own) drawn in a
        stream of their own."""
        found = self._check_contexts(contexts)
        checked = {(c.key, tuple(np.asarray(c.features, float))) for c in contexts}
        others = np.random.default_rng([self.streams.sim_seed, 2**32 - 2])
        out: dict[int, list[np.ndarray]] = {k: [] for k in self.options}
        for ctx in self.task.learning_contexts() or []:
            if (ctx.key, tuple(np.asarray(ctx.features, float))) in checked:
                by_option = found.get(ctx.key, {})
            else:
                by_option = {
                    k: [np.asarray(c.s, float) for c in cs] for k, cs in self.planner.candidates(ctx, others).items()
                }
            for k, ss in by_option.items():
                out[k].extend(ss)
        return out

    def _initial_plans(self, k: int) -> list[Plan]:
        """(context, local context, omega or None: drawn from the initial policy) of option k's initial rollouts."""
        if self.cfg.init.type == "demonstrations":
            return [(c, loc, np.asarray(w, float)) for c, loc, w in self.task.demonstrations(k)]
        rng = self.streams.plan
        plans: list[Plan] = []
        for c in self.task.initial_contexts(k, self.cfg.init.rollouts, rng, self.options):
            cands = self.generator.generate(self.task, c, k, self.cfg.candidates_per_option, rng)
            plans.append((c, cands[int(rng.integers(len(cands)))], None))
        return plans

    # ---------------------------------------------------------------------------------------------- learning --
    def step(self) -> Rollout:
        """One learning rollout of Algorithm 1."""
        t0 = time.perf_counter()
        rng = self.streams.plan
        ctx = self.task.sample_global_context(rng)
        k, local = self.planner.choose(ctx, rng, explore=True)
        omega = self.planner.feasible_omega(k, ctx, local, rng, choose=True)
        t1 = time.perf_counter()
        rollout = self._do_rollout(ctx, local, k, omega, phase="learn")
        t2 = time.perf_counter()
        self.learning_rollouts += 1
        if self.valid_since_update[k] >= self.cfg.schedule.policy_update_every:
            self._update_policy(k)
        t = self.learning_rollouts
        if t % self.cfg.schedule.model_update_every == 0:
            self._update_models()
        t3 = time.perf_counter()
        if t % self.cfg.evaluation.every == 0 or t == self.cfg.rollouts:
            self.evaluate()
        wait = rollout.info.get("query_wait_s", 0.0)
        # rollout_s: the execution, storing, the question, the gate and the refit after an answer (the oracle's
        # wait excluded); the part-by-part split is prefgrasp_core.learner.profile's (benchmarks/bench_learner.py)
        self.timing.append(
            {
                "rollout": t,
                "plan_s": t1 - t0,
                "rollout_s": t2 - t1 - wait,
                "oracle_s": wait,
                "update_s": t3 - t2,
                "eval_s": time.perf_counter() - t3,
            }
        )
        return rollout

    # ---------------------------------------------------------------------------------------------- rollouts --
    def _choice_fields(self, phase: Phase) -> dict[str, Any]:
        """Extra fields of a learning rollout's event: the weight of the matching error at its choice."""
        return {"matching_weight": self.planner.matching_weight} if self._weighs_evidence and phase == "learn" else {}

    def _do_rollout(
        self,
        ctx: GlobalContext,
        local: LocalContext,
        k: int,
        omega: np.ndarray | None,
        phase: Phase,
        store: bool = True,
    ) -> Rollout:
        """Execute (or replay) a rollout and log it; a valid one is stored (and maybe asked about) unless ``store``
        is False, when the caller stores it later."""
        index = len(self.rollouts)
        rollout = self._obtain_rollout(index, ctx, local, k, omega, phase)
        self.log.append(
            "rollout",
            index=index,
            phase=phase,
            option=k,
            context=ctx.key,
            context_features=ctx.features,
            s=local.s,
            matching_error=local.matching_error,
            omega=rollout.omega if omega is None else omega,
            outcome=rollout.outcome,
            valid=rollout.valid,
            true_reward=rollout.true_reward,
            success=rollout.success,
            info=plain_info(rollout.info),
            **self._choice_fields(phase),
        )
        self.rollouts.append(rollout)
        self.counts[k] += 1
        self.gate.rollout_done(phase)
        if rollout.valid and store:
            self._store(rollout)
        return rollout

    def _obtain_rollout(self, index: int, ctx, local, k: int, omega: np.ndarray | None, phase: Phase) -> Rollout:
        """The rollout not executed (no feasible omega), taken from the event log (resume), or executed."""
        if omega is None:  # nothing feasible was found: nothing is executed, and nothing is learned from it
            mean = self.policies[k].mean_action(local.s[None])[0]
            error = "no feasible motion parameters found; not executed"
            return Rollout.without_outcome(index, k, ctx, local, mean, self.task.outcome_dim, phase, error, False)
        logged = logged_rollout(self.log, index, ctx, local, k, omega, phase)
        if logged is not None:
            return logged
        seed = int(np.random.SeedSequence([self.streams.sim_seed, index]).generate_state(1)[0])
        rollout = self.task.execute(index, ctx, local, k, omega, phase=phase, seed=seed)
        rollout.true_reward = float(self.task.true_reward(rollout)) if rollout.valid else None
        return rollout

    def _store(self, rollout: Rollout) -> None:
        """A valid rollout: observed by the candidate generator, stored as an item, maybe compared."""
        self.guards.check_outcomes(rollout.outcome[None], [rollout.index])  # an overflowing scale, before any fit
        self.generator.observe(self.task, rollout)
        self.valid_since_update[rollout.option] += 1
        self.data.items.append(Item.of(rollout, self.estimation.item_features(rollout)))
        self._maybe_query(len(self.data.items) - 1, rollout)

    # ----------------------------------------------------------------------------------------------- queries --
    def _query_view(self) -> QueryView:
        return QueryView(
            item_options=tuple(it.option for it in self.data.items),
            outcome_reward=self.estimation.outcome_reward,
            information_gain=self.estimation.information_gain,
            predictive=self.estimation.predictive,
            answer_noise=self.estimation.answer_noise,
        )

    def _maybe_query(self, new: int, rollout: Rollout) -> None:
        if not self.estimation.asks_questions:
            return
        earlier = list(range(new))
        question = self.query_scheme.question(new, earlier, self._query_view(), self.streams.plan) if earlier else None
        if question is None:
            return
        items = self._checked_question(question, new)
        decision = self.gate.decide(items, rollout.phase)
        why: dict[str, Any] = {"reason": decision.reason} if self.gate.limited else {}
        if not decision.ask:
            more: dict[str, Any] = {"items": list(items)} if len(items) > 2 else {}
            self.log.append("no_query", item=items[0], partner=items[1], info_gain=decision.info_gain, **more, **why)
            return
        answer = self._ask(items, decision.info_gain, rollout, why)
        self._record_answer(items, answer, rollout.phase, self.n_queries - 1)

    def _checked_question(self, question, new: int) -> tuple[int, ...]:
        """The scheme's items as ints: k >= 2 distinct stored items (indices 0 .. new)."""
        try:
            items = tuple(int(i) for i in question)
        except (TypeError, ValueError) as exc:
            raise InvalidData(f"query scheme {type(self.query_scheme).__name__} returned {question!r}") from exc
        if len(items) < 2 or len(set(items)) != len(items) or not all(0 <= i <= new for i in items):
            raise InvalidData(
                f"query scheme {type(self.query_scheme).__name__} returned {question!r}: a question needs k >= 2 "
                f"distinct stored items (indices 0 .. {new})"
            )
        return items

    def _ask(
        self,
        items: tuple[int, ...],
        gain: float | None,
        rollout: Rollout,
        why: dict[str, Any],
        reask_of: int | None = None,
    ):
        """Ask the oracle (or take the logged answer) which of ``items`` is best (k = 2: is ``items[0]`` better
        than ``items[1]``?); withdrawn answers are dealt with first (:meth:`apply_retractions`)."""
        self.apply_retractions(rollout)
        qid = self.n_queries
        shown = [self.rollouts[self.data.items[i].rollout] for i in items]
        durable = getattr(self.oracle, "durable_answers", True)
        more: dict[str, Any] = {"items": [r.index for r in shown]} if len(shown) > 2 else {}
        if reask_of is not None:
            more["reask_of"] = reask_of
        event = self.log.append(
            "query", query=qid, first=shown[0].index, second=shown[1].index, info_gain=gain, **more, **why, sync=durable
        )
        check_logged_query(event, [r.index for r in shown])
        self.gate.asked(rollout.phase)
        t0 = time.perf_counter()
        answer = logged_answer(self.log, qid, len(shown))
        details: dict[str, Any] = {}
        if answer is None:
            query = Query.of(qid, shown, info_gain=gain, learned=self._learned_view(), reask_of=reask_of)
            answer = self.oracle.ask(query)
            extra: dict[str, Any] = getattr(self.oracle, "answer_details", lambda _: {})(qid)
            details = {k: v for k, v in dict(extra).items() if k not in ("query", "answer", "seq", "type", "time")}
        rollout.info["query_wait_s"] = rollout.info.get("query_wait_s", 0.0) + time.perf_counter() - t0
        self.log.append("answer", query=qid, answer=answer, **details, sync=durable)
        self.answers.append(answer)
        self.n_queries += 1
        return answer

    def _learned_view(self) -> tuple[tuple[Rollout, float], ...]:
        """The stored rollouts ranked by the learner's reward estimate, best first (only for an oracle that shows
        it: ``wants_learner_view``)."""
        if not getattr(self.oracle, "wants_learner_view", False) or not self.data.items:
            return ()
        estimate = np.asarray(self.estimation.outcome_reward(list(range(len(self.data.items)))), float)
        order = np.argsort(-estimate, kind="stable")
        return tuple((self.rollouts[self.data.items[i].rollout], float(estimate[i])) for i in order)

    def _record_answer(self, items: tuple[int, ...], answer, phase: Phase, qid: int) -> None:
        """A best answer becomes the k - 1 pairs best > each other item; "equal" the k - 1 ties of ``items[0]``
        with the others; a skip nothing. What was added is kept per question, for an undo."""
        pairs: list[tuple[int, int]] = []
        ties: list[tuple[int, int]] = []
        self._answer_effects[qid] = (items, answer, phase, pairs, ties)
        if answer == "skip":
            self.n_skipped += 1
            return
        self.answered[phase] += 1
        if answer == "equal":
            ties.extend((items[0], other) for other in items[1:])
            self.data.ties.extend(ties)
            if self.estimation.models_ties:  # outcome_model.ties = "model": an "equal" is data
                self.estimation.refit_preferences(optimize=False)
            return
        winner = winner_index(answer)
        assert winner is not None  # the oracle's and the log's answers are checked for k
        best = items[winner]
        pairs.extend((best, other) for other in items if other != best)
        self.data.pairs.extend(pairs)
        self.estimation.refit_preferences(optimize=False)
        self.gate.model_changed(phase)

    def _next_retraction(self) -> int | None:
        """The next withdrawn question id: from the log while replaying it (at the same point), else the oracle's."""
        if self.log.replaying:
            event = self.log.logged[self.log.seq]
            return int(event["query"]) if event.get("type") == "retraction" else None
        if not self._pending_retractions:
            self._pending_retractions.extend(int(q) for q in getattr(self.oracle, "retractions", list)())
        return self._pending_retractions.pop(0) if self._pending_retractions else None

    def apply_retractions(self, rollout: Rollout | None = None) -> None:
        """Withdrawn answers (see the module docstring): each is logged, its pairs or ties leave the data, the
        preference model is refitted, and its rollouts are asked about again (``rollout``: the newest one, whose
        wait the question adds to; None at the end of a run)."""
        while (qid := self._next_retraction()) is not None:
            effect = self._answer_effects.pop(qid, None)
            if effect is None:
                raise InvalidData(f"the oracle withdrew the answer to question {qid}, which has no answer to withdraw")
            items, answer, phase, pairs, ties = effect
            self.log.append("retraction", query=qid, answer=answer, sync=getattr(self.oracle, "durable_answers", True))
            self.n_withdrawn += 1
            if answer == "skip":
                self.n_skipped -= 1
            else:
                self.answered[phase] -= 1
            for pair in pairs:
                self.data.pairs.remove(pair)
            for tie in ties:
                self.data.ties.remove(tie)
            if pairs or (ties and self.estimation.models_ties):
                self.estimation.refit_preferences(optimize=False)
                self.gate.model_changed(phase)
            newest = rollout if rollout is not None else self.rollouts[self.data.items[items[0]].rollout]
            again = self._ask(items, None, newest, {}, reask_of=qid)
            self._record_answer(items, again, phase, self.n_queries - 1)

    # ----------------------------------------------------------------------------------------------- updates --
    def _update_models(self) -> None:
        stored = [self.rollouts[it.rollout] for it in self.data.items]
        if stored:
            self.guards.check_outcomes(np.stack([r.outcome for r in stored]), [r.index for r in stored])
        growth, n = self.cfg.learner.refit_growth, len(self.data.items)
        optimize = growth == 0.0 or self.items_at_optimisation == 0 or n >= (1.0 + growth) * self.items_at_optimisation
        if optimize:
            self.items_at_optimisation = n
        schedule = {} if growth == 0.0 else {"optimised": optimize}  # the thesis's schedule logs as before
        self.log.append("model_update", **self.estimation.update_models(optimize), **schedule)
        self.guards.check_bounds(getattr(self.estimation, "preference_model", None), len(self.data.pairs))
        self.guards.check_answers(self.answers)

    def _update_policy(self, k: int) -> None:
        items = self.data.option_items(k)[-self.cfg.schedule.policy_window :]
        self.valid_since_update[k] = 0
        if len(items) < 2:
            return
        S, W = self.data.contexts_and_motions(items)
        try:
            info = self.policies[k].update(S, W, self.estimation.outcome_reward(items))
        except ModelFittingError as exc:
            info = {"error": str(exc)}
        self.log.append("policy_update", option=k, samples=len(items), info=plain_info(info))

    # -------------------------------------------------------------------------------------------- evaluation --
    def evaluate(self) -> EvaluationResult:
        """Learning-free evaluation on the fixed test contexts (:mod:`prefgrasp_core.evaluation`)."""
        res = self.evaluator.evaluate(
            len(self.evaluations),
            self.learning_rollouts,
            self.n_queries - self.n_skipped - self.n_withdrawn,
            self.answered["learn"],
        )
        overall, recent = self._reward_model_concordance()
        res = dataclasses.replace(res, reward_model_concordance=overall, recent_reward_model_concordance=recent)
        self.evaluations.append(res)
        fields = vars(res)
        if res.per_context is None:  # tasks without a finite set of contexts log what they always did
            fields = {k: v for k, v in fields.items() if k != "per_context"}
        self.log.append("evaluation", **fields)
        return res

    def _reward_model_concordance(self) -> tuple[float | None, float | None]:
        """How the reward model ranks the stored rollouts against their true rewards: all, and the newest ones."""
        items = [i for i, it in enumerate(self.data.items) if self.rollouts[it.rollout].true_reward is not None]
        if len(items) < 2:
            return None, None
        predicted = np.asarray(self.estimation.outcome_reward(items), float)
        truth = np.array([self.rollouts[self.data.items[i].rollout].true_reward for i in items], float)
        return ranking_concordance(predicted, truth), ranking_concordance(
            predicted[-RECENT_ITEMS:], truth[-RECENT_ITEMS:]
        )

    # ------------------------------------------------------------------------------------------- checkpoint --
    def state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(JSON-safe state, arrays) describing the learner now: for inspection and exporting trained policies."""
        meta = {
            "learning_rollouts": self.learning_rollouts,
            "queries": self.n_queries,
            "skipped": self.n_skipped,
            "counts": self.counts,
            "options": self.options,
            "policies": {str(k): p.to_dict() for k, p in self.policies.items()},
            "gate": self.gate.to_dict(),
            **self.estimation.to_dict(),
        }
        arrays = {
            "items": self.data.item_matrix() if self.data.items else np.zeros((0, 0)),
            "item_rollouts": np.array([it.rollout for it in self.data.items], dtype=np.int64),
            "pairs": self.data.pair_array(),
            "ties": self.data.tie_array(),
        }
        return meta, arrays
