"""The hierarchical learner with dual reward estimation from preferences (thesis Algorithm 1).

Per learning rollout: observe the global context; generate local contexts per option; the upper-level policy picks
(s*, k*) by expected CGP-UCB (Eq. 3.9–3.11, 3.17); the lower-level policy of k* samples omega, resampled while the task
says it is infeasible (§3.3.2); the rollout is executed and its outcome o = phi(tau) stored; the query scheme picks a
stored outcome to compare with, and the person (oracle) is asked only if the expected information gain exceeds
lambda (Eq. 3.7); each answer updates the outcome reward model's MAP. Every n rollouts of option k its policy is
updated by contextual REPS on rewards predicted by the outcome model; every m rollouts all reward models are refitted
with their hyperparameters (the outcome model's predicted means become the targets of the per-option
context-parameter GPs, Eq. 3.1–3.2).

With ``use_outcome_model = false`` (the thesis's no-ORM baseline) one preference GP is learned directly over
z = (k, s, omega), with a kernel that is zero across options (independent latent rewards per option, tied to each
other only by cross-option preferences); it serves as the context-parameter reward model and its posterior mean
gives the policies' rewards.

This module imports no backend: everything task-specific comes through the interfaces.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .config import ExperimentConfig
from .errors import InvalidData, ModelFittingError, RunDirectoryError
from .interfaces import EvaluationResult, GlobalContext, LocalContext, Query, Rollout
from .runs.events import EventLog
from .runs.serialize import from_json_floats

__all__ = ["HierarchicalLearner", "Streams"]


@dataclass
class Streams:
    """Independent seeded random streams of one trial (spawned from one SeedSequence)."""

    plan: np.random.Generator
    fit: np.random.Generator
    policy: np.random.Generator
    oracle_seed: int
    sim_seed: int
    eval_seed: int

    @classmethod
    def from_seed(cls, seed_seq: np.random.SeedSequence, eval_seed: int) -> "Streams":
        plan, fit, policy, oracle, sim = seed_seq.spawn(5)
        return cls(
            plan=np.random.default_rng(plan), fit=np.random.default_rng(fit), policy=np.random.default_rng(policy),
            oracle_seed=int(oracle.generate_state(1)[0]), sim_seed=int(sim.generate_state(1)[0]), eval_seed=eval_seed,
        )


@dataclass
class _Item:
    """A valid rollout as an item of the preference model."""

    rollout: int
    option: int
    features: np.ndarray


class HierarchicalLearner:
    """Algorithm 1. ``components`` is the output of :func:`prefgrasp_core.config.resolve_components`."""

    def __init__(self, cfg: ExperimentConfig, components: dict[str, tuple[Any, Any]], registry, log: EventLog,
                 seed_seq: np.random.SeedSequence, run_dir=None, progress: Callable[[dict], None] | None = None):
        self.cfg = cfg
        self.log = log
        self.progress = progress
        self.streams = Streams.from_seed(seed_seq, cfg.evaluation.seed)
        make = lambda key, *a, **kw: components[key][0].load()(*a, **kw)  # noqa: E731
        params = lambda key: components[key][1] if not isinstance(components[key][1], dict) else None  # noqa: E731

        self.task = make("task", params("task"), registry)
        self.options = list(cfg.options) if cfg.options is not None else list(range(self.task.n_options))
        bad = [k for k in self.options if k >= self.task.n_options]
        if bad:
            raise InvalidData(f"options {bad} do not exist: task {self.task.name!r} has options "
                              f"{list(enumerate(self.task.option_names))}")
        self.generator = make("candidates", params("candidates"))
        self.upper = make("upper_policy", params("upper_policy"))
        self.query_scheme = make("query", params("query"))
        self.oracle = make("oracle", task=self.task, config=params("oracle"), seed=self.streams.oracle_seed,
                           run_dir=run_dir)
        self._components = components
        self._params = params
        self._make = make

        ds, dw = self.task.context_dim, self.task.param_dim
        self.use_orm = cfg.use_outcome_model
        if self.use_orm:
            self.pref_model = make("outcome_model", self.task.outcome_dim, params("outcome_model"))
            self.param_models = {k: make("parameter_model", ds + dw, params("parameter_model")) for k in self.options}
        else:
            self.pref_model = make("outcome_model", 1 + ds + dw, params("outcome_model"), option_dim=True)
            self.param_models = {}
        self.policies: dict[int, Any] = {}
        self._z_scale: tuple[np.ndarray, np.ndarray] | None = None

        self.rollouts: list[Rollout] = []
        self.items: list[_Item] = []
        self.pairs: list[tuple[int, int]] = []
        self.ties: list[tuple[int, int]] = []
        self.n_queries = 0  # questions asked (answered or skipped)
        self.n_skipped = 0
        self.counts = {k: 0 for k in self.options}
        self.valid_since_update = {k: 0 for k in self.options}
        self.evaluations: list[EvaluationResult] = []
        self.learning_rollouts = 0
        self.timing: list[dict[str, float]] = []
        self._eval_contexts = self.task.evaluation_contexts(
            cfg.evaluation.contexts, np.random.default_rng(cfg.evaluation.seed))

    # ------------------------------------------------------------------------------------------------ public --
    def run(self) -> list[EvaluationResult]:
        self.initialise()
        self.evaluate()
        for _ in range(self.cfg.rollouts):
            self.step()
        return self.evaluations

    def initialise(self) -> None:
        """Random initial rollouts (or demonstrations) per option, then a full model and policy update."""
        init = self.cfg.init
        plans: dict[int, list[tuple[GlobalContext, LocalContext, np.ndarray | None]]] = {}
        for k in self.options:
            if init.type == "demonstrations":
                plans[k] = [(c, l, np.asarray(w, float)) for c, l, w in self.task.demonstrations(k)]
            else:
                ctxs = self.task.initial_contexts(k, init.rollouts, self.streams.plan, self.options)
                plans[k] = []
                for c in ctxs:
                    cands = self.generator.generate(self.task, c, k, self.cfg.candidates_per_option, self.streams.plan)
                    plans[k].append((c, cands[int(self.streams.plan.integers(len(cands)))], None))
        for k in self.options:
            S0 = np.stack([local.s for _, local, _ in plans[k]])
            mean, cov = self.task.initial_policy(k)
            self.policies[k] = self._make("lower_policy", np.asarray(mean, float), np.asarray(cov, float), S0,
                                          self._params("lower_policy"), self.streams.policy)
        longest = max(len(p) for p in plans.values())
        for i in range(longest):  # interleave options so consecutive comparisons span them, as during learning
            for k in self.options:
                if i < len(plans[k]):
                    ctx, local, omega = plans[k][i]
                    if omega is None:
                        omega = self._feasible_omega(k, ctx, local, self.streams.plan)
                    self._do_rollout(ctx, local, k, omega, phase="init")
        self._update_models(optimize=True)
        for k in self.options:
            self._update_policy(k)

    def step(self) -> Rollout:
        """One learning rollout of Algorithm 1."""
        t0 = time.perf_counter()
        rng = self.streams.plan
        ctx = self.task.sample_global_context(rng)
        cands = {k: self.generator.generate(self.task, ctx, k, self.cfg.candidates_per_option, rng) for k in self.options}
        cands = self._screen(ctx, cands, rng)
        sel = self.upper.select(cands, self.predict_reward, self._sample_omegas, self.counts, rng, explore=True)
        local = cands[sel.option][sel.candidate]
        omega = self._feasible_omega(sel.option, ctx, local, rng)
        t_plan = time.perf_counter() - t0
        rollout = self._do_rollout(ctx, local, sel.option, omega, phase="learn")
        t1 = time.perf_counter()
        self.learning_rollouts += 1
        k = sel.option
        if self.valid_since_update[k] >= self.cfg.schedule.policy_update_every:
            self._update_policy(k)
        t = self.learning_rollouts
        if t % self.cfg.schedule.model_update_every == 0:
            self._update_models(optimize=True)
        t_update = time.perf_counter() - t1 - rollout.info.get("query_wait_s", 0.0)
        t2 = time.perf_counter()
        if t % self.cfg.evaluation.every == 0 or t == self.cfg.rollouts:
            self.evaluate()
        self.timing.append({"rollout": t, "plan_s": t_plan, "update_s": t_update,
                            "eval_s": time.perf_counter() - t2})
        return rollout

    # ------------------------------------------------------------------------------------------- rewards --
    def _z(self, k: int, S: np.ndarray, W: np.ndarray) -> np.ndarray:
        X = np.hstack([S, W])
        if self._z_scale is not None:
            X = (X - self._z_scale[0]) / self._z_scale[1]
        return np.hstack([np.full((X.shape[0], 1), float(k)), X])

    def predict_reward(self, k: int, S: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Context-parameter reward model of option k: mean and variance of R_{s omega} at rows of (S, W)."""
        if self.use_orm:
            return self.param_models[k].predict(np.hstack([S, W]))
        return self.pref_model.predict(self._z(k, S, W))

    def outcome_reward(self, items: list[int]) -> np.ndarray:
        """Predicted mean reward of stored items (outcome model, or the joint model without one)."""
        X = self._item_matrix()[items]
        return self.pref_model.predict(X)[0]

    def information_gain(self, a: int, b: int) -> float:
        return self.pref_model.information_gain(self._item_matrix(), np.asarray(self.pairs, dtype=np.int64).reshape(-1, 2), (a, b))

    def _item_matrix(self) -> np.ndarray:
        return np.stack([it.features for it in self.items])

    def _item_features(self, r: Rollout) -> np.ndarray:
        if self.use_orm:
            return r.outcome.copy()
        return self._z(r.option, r.local.s[None], r.omega[None])[0]

    def _sample_omegas(self, k: int, S: np.ndarray, m: int, rng) -> np.ndarray:
        return self.policies[k].sample(S, rng)

    # ------------------------------------------------------------------------------------------ rollouts --
    def _screen(self, ctx, cands: dict[int, list[LocalContext]], rng) -> dict[int, list[LocalContext]]:
        """§3.3.2 at the upper level: the candidates for which option k's policy has a feasible motion -- its mean
        action, or (``rng`` given, while learning) one of ``screen_samples`` samples. Options left with none are
        dropped; if no candidate of any option passes, all are kept (the rollout is then logged as infeasible)."""
        if not self.cfg.schedule.screen_candidates:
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
        return any(self.task.is_feasible(ctx, local, k, self.policies[k].sample(local.s[None], rng)[0])
                   for _ in range(self.cfg.schedule.screen_samples))

    def _feasible_omega(self, k: int, ctx, local, rng) -> np.ndarray | None:
        """§3.3.2: draw omega ~ pi^k(.|s) until the task accepts it; then the policy mean; None if neither is."""
        for _ in range(self.cfg.schedule.max_resample):
            omega = self.policies[k].sample(local.s[None], rng)[0]
            if self.task.is_feasible(ctx, local, k, omega):
                return omega
        mean = self.policies[k].mean_action(local.s[None])[0]
        if self.task.is_feasible(ctx, local, k, mean):
            return mean
        self.log.append("infeasible", option=k, context=ctx.key, attempts=self.cfg.schedule.max_resample)
        return None

    def _do_rollout(self, ctx: GlobalContext, local: LocalContext, k: int, omega: np.ndarray | None,
                    phase: str) -> Rollout:
        index = len(self.rollouts)
        logged = self.log.rollouts.get(index)
        if omega is None:  # nothing feasible was found: nothing is executed, and nothing is learned from it
            omega = self.policies[k].mean_action(local.s[None])[0]
            rollout = Rollout(index=index, option=k, context=ctx, local=local, omega=omega,
                              outcome=np.full(self.task.outcome_dim, np.nan), valid=False, phase=phase,
                              success=False, info={"error": "no feasible motion parameters found; not executed"})
        elif logged is not None:
            rollout = self._replayed_rollout(logged, index, ctx, local, k, omega, phase)
        else:
            seed = int(np.random.SeedSequence([self.streams.sim_seed, index]).generate_state(1)[0])
            rollout = self.task.execute(index, ctx, local, k, omega, phase=phase, seed=seed)
            rollout.true_reward = float(self.task.true_reward(rollout)) if rollout.valid else None
        self.log.append("rollout", index=index, phase=phase, option=k, context=ctx.key,
                        context_features=ctx.features, s=local.s, matching_error=local.matching_error,
                        omega=omega, outcome=rollout.outcome, valid=rollout.valid, true_reward=rollout.true_reward,
                        success=rollout.success, info=_plain_info(rollout.info))
        self.rollouts.append(rollout)
        self.counts[k] += 1
        if not rollout.valid:
            return rollout
        self.generator.observe(self.task, rollout)
        self.valid_since_update[k] += 1
        if not self.use_orm and self._z_scale is None:
            self._fix_z_scale()
        self.items.append(_Item(index, k, self._item_features(rollout)))
        self._maybe_query(len(self.items) - 1, rollout)
        return rollout

    def _replayed_rollout(self, ev, index, ctx, local, k, omega, phase) -> Rollout:
        same = ev["option"] == k and np.array_equal(from_json_floats(ev["omega"]), omega) and ev["phase"] == phase
        if not same:
            raise RunDirectoryError(
                f"rollout {index} in the event log (option {ev['option']}) differs from the resumed run's "
                f"(option {k}); the run cannot be resumed with this code, config or seed")
        return Rollout(index=index, option=k, context=ctx, local=local, omega=omega,
                       outcome=from_json_floats(ev["outcome"]), valid=bool(ev["valid"]), phase=phase,
                       true_reward=ev.get("true_reward"), success=ev.get("success"), info=dict(ev.get("info") or {}))

    def _fix_z_scale(self) -> None:
        """No-ORM inputs are scaled once by the initial policies' spread so that one kernel fits all options."""
        stds, means = [], []
        for k in self.options:
            mean, cov = self.task.initial_policy(k)
            means.append(np.asarray(mean, float))
            stds.append(np.sqrt(np.diag(np.asarray(cov, float))))
        ctx_scale = np.ones(self.task.context_dim)
        pol = self.policies[self.options[0]]
        feats = getattr(getattr(pol, "reps", None), "features", None)
        if feats is not None and getattr(feats, "scale", None) is not None:
            ctx_scale = np.asarray(feats.scale, float)
        centre = np.concatenate([np.zeros(self.task.context_dim), np.mean(means, axis=0)])
        scale = np.concatenate([ctx_scale, np.maximum(np.mean(stds, axis=0), 1e-12)])
        self._z_scale = (centre, scale)

    # ------------------------------------------------------------------------------------------- queries --
    def _maybe_query(self, new: int, rollout: Rollout) -> None:
        earlier = list(range(new))
        partner = self.query_scheme.partner(new, earlier, self, self.streams.plan) if earlier else None
        if partner is None:
            return
        gain = None
        always = self.cfg.active.criterion == "always" or (
            rollout.phase == "init" and self.cfg.active.during_init == "always")
        if not always:
            gain = self.information_gain(new, partner)
            if not gain > self.cfg.active.threshold:
                self.log.append("no_query", item=new, partner=partner, info_gain=gain)
                return
        qid = self.n_queries
        first, second = self.rollouts[self.items[new].rollout], self.rollouts[self.items[partner].rollout]
        durable = getattr(self.oracle, "durable_answers", True)
        self.log.append("query", query=qid, first=first.index, second=second.index, info_gain=gain, sync=durable)
        logged = self.log.answers.get(qid)
        t0 = time.perf_counter()
        if logged is not None:
            answer = logged["answer"]
        else:
            answer = self.oracle.ask(Query(id=qid, first=first, second=second, info_gain=gain))
        rollout.info["query_wait_s"] = time.perf_counter() - t0
        self.log.append("answer", query=qid, answer=answer, sync=durable)
        self.n_queries += 1
        if answer == "skip":
            self.n_skipped += 1
            return
        if answer == "equal":  # recorded, left out of the model (the probit likelihood has no tie outcome)
            self.ties.append((new, partner))
            return
        self.pairs.append((new, partner) if answer == "first" else (partner, new))
        self._refit_preferences(optimize=False)

    # -------------------------------------------------------------------------------------------- updates --
    def _refit_preferences(self, optimize: bool) -> None:
        if not self.items:
            return
        pairs = np.asarray(self.pairs, dtype=np.int64).reshape(-1, 2)
        self.pref_model.fit(self._item_matrix(), pairs, rng=self.streams.fit, optimize=optimize)

    def _option_items(self, k: int) -> list[int]:
        return [i for i, it in enumerate(self.items) if it.option == k]

    def _update_models(self, optimize: bool) -> None:
        self._refit_preferences(optimize=optimize)
        if not self.use_orm:
            self.log.append("model_update", pairs=len(self.pairs), items=len(self.items),
                            fit=_plain_info(getattr(self.pref_model.model, "fit_info_", {})))
            return
        for k in self.options:
            items = self._option_items(k)
            if not items:
                continue
            X = np.stack([np.concatenate([self.rollouts[self.items[i].rollout].local.s,
                                          self.rollouts[self.items[i].rollout].omega]) for i in items])
            self.param_models[k].fit(X, self.outcome_reward(items), rng=self.streams.fit)
        self.log.append("model_update", pairs=len(self.pairs), items=len(self.items),
                        fit=_plain_info(getattr(self.pref_model.model, "fit_info_", {})))

    def _update_policy(self, k: int) -> None:
        items = self._option_items(k)[-self.cfg.schedule.policy_window:]
        self.valid_since_update[k] = 0
        if len(items) < 2:
            return
        S = np.stack([self.rollouts[self.items[i].rollout].local.s for i in items])
        W = np.stack([self.rollouts[self.items[i].rollout].omega for i in items])
        try:
            info = self.policies[k].update(S, W, self.outcome_reward(items))
        except ModelFittingError as exc:
            info = {"error": str(exc)}
        self.log.append("policy_update", option=k, samples=len(items), info=_plain_info(info))

    # ------------------------------------------------------------------------------------------ evaluation --
    def evaluate(self) -> EvaluationResult:
        """Learning-free evaluation on the fixed test contexts (greedy option, policy mean action)."""
        rng = np.random.default_rng(np.random.SeedSequence([self.streams.eval_seed, len(self.evaluations)]))
        rewards, regrets, correct, success, chosen = [], [], [], [], []
        for j, ctx in enumerate(self._eval_contexts):
            cands = {k: self.generator.generate(self.task, ctx, k, self.cfg.candidates_per_option, rng)
                     for k in self.options}
            cands = self._screen(ctx, cands, None)
            sel = self.upper.select(cands, self.predict_reward, self._sample_omegas, self.counts, rng, explore=False)
            local = cands[sel.option][sel.candidate]
            omega = self.policies[sel.option].mean_action(local.s[None])[0]
            r = self.task.execute(-1 - j, ctx, local, sel.option, omega, phase="eval", seed=j)
            reward = float(self.task.true_reward(r)) if r.valid else float("nan")
            rewards.append(reward)
            chosen.append(sel.option)
            best = self.task.best_rewards(ctx)
            if best is not None:
                regrets.append(float(np.max(best)) - reward)
            ok = self.task.correct_options(ctx)
            if ok is not None:
                correct.append(sel.option in ok)
            if r.success is not None or not r.valid:
                success.append(bool(r.success) and r.valid)  # a diverged or refused rollout is a failure
        finite = [x for x in rewards if np.isfinite(x)]
        res = EvaluationResult(
            rollouts=self.learning_rollouts, queries=self.n_queries - self.n_skipped,
            mean_reward=float(np.mean(finite)) if finite else float("nan"),
            regret=float(np.nanmean(regrets)) if regrets else None,
            correct_option_rate=float(np.mean(correct)) if correct else None,
            success_rate=float(np.mean(success)) if success else None,
            chosen_options=tuple(chosen), rewards=tuple(rewards),
        )
        self.evaluations.append(res)
        self.log.append("evaluation", **{k: v for k, v in vars(res).items()})
        if self.progress:
            self.progress({"rollouts": res.rollouts, "queries": res.queries, "reward": res.mean_reward,
                           "correct": res.correct_option_rate})
        return res

    # ------------------------------------------------------------------------------------------ checkpoint --
    def state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(JSON-safe state, arrays) describing the learner now: for inspection and exporting trained policies."""
        meta = {
            "learning_rollouts": self.learning_rollouts, "queries": self.n_queries, "skipped": self.n_skipped,
            "counts": self.counts, "options": self.options,
            "policies": {str(k): p.to_dict() for k, p in self.policies.items()},
            "outcome_model": self.pref_model.to_dict(),
            "parameter_models": {str(k): m.to_dict() for k, m in self.param_models.items()},
        }
        arrays = {
            "items": self._item_matrix() if self.items else np.zeros((0, 0)),
            "item_rollouts": np.array([it.rollout for it in self.items], dtype=np.int64),
            "pairs": np.asarray(self.pairs, dtype=np.int64).reshape(-1, 2),
            "ties": np.asarray(self.ties, dtype=np.int64).reshape(-1, 2),
        }
        return meta, arrays


def _plain_info(info: Any) -> Any:
    if isinstance(info, dict):
        return {str(k): _plain_info(v) for k, v in info.items() if not callable(v)}
    if isinstance(info, (list, tuple)):
        return [_plain_info(v) for v in info]
    if isinstance(info, np.ndarray):
        return info.tolist()
    if isinstance(info, (np.floating, np.integer, np.bool_)):
        return info.item()
    return info

