"""Experiment configuration: TOML files validated by pydantic.

Every component is a table ``{type = "name", ...params}``; its params are validated by the config model its plugin
registered, so an error names the component, the field and the reason. Components nested in a component's params
(``task.simulator``, a reward model's ``kernel``, ...) are declared with :class:`ComponentOf` and resolved the
same way, with the same errors (:mod:`prefgrasp_core.component_spec`). Unknown keys, NaN and inf are refused
(``extra="forbid"``, ``allow_inf_nan=False``); cross-field checks raise instead of repairing anything.
"""

from __future__ import annotations

import copy
import json
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .component_spec import ComponentOf, ComponentSpec, component_field, format_validation_error, resolve_component
from .errors import ConfigError

__all__ = [
    "StrictModel",
    "Component",
    "ComponentSpec",
    "ComponentOf",
    "component_field",
    "InitConfig",
    "ScheduleConfig",
    "ActiveConfig",
    "StableStop",
    "EvaluationConfig",
    "ReportConfig",
    "ExperimentConfig",
    "COMPONENT_KINDS",
    "load_config",
    "parse_config",
    "apply_overrides",
    "resolve_components",
    "dump_toml",
]


class StrictModel(BaseModel):
    """Base of every config model: unknown keys and non-finite floats are errors."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True)


class Component(BaseModel):
    """``{type = "name", ...params}``; params are checked later against the plugin's own model."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)

    type: str = Field(min_length=1)

    @property
    def params(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class InitConfig(StrictModel):
    """How the policies and reward models start (Algorithm 1, initialisation)."""

    type: Literal["random", "demonstrations"] = "random"
    rollouts: int = Field(25, ge=2, description="random initial rollouts per option")


class ScheduleConfig(StrictModel):
    policy_update_every: int = Field(5, ge=1, description="n: update pi^k after every n rollouts of option k")
    model_update_every: int = Field(50, ge=1, description="m: refit reward-model hyperparameters every m rollouts")
    policy_window: int = Field(100, ge=2, description="most recent samples of an option used by a policy update")
    max_resample: int = Field(50, ge=1, description="§3.3.2: attempts to draw a feasible omega before giving up")
    screen_candidates: bool = Field(
        True,
        description="§3.3.2 before the upper-level choice: leave out candidates "
        "for which the option's policy has no feasible motion (its "
        "mean, or while learning one of screen_samples samples)",
    )
    screen_samples: int = Field(5, ge=0, description="policy samples tried per candidate when its mean is infeasible")


class StableStop(StrictModel):
    """When the outcome model's ranking of the newest items has stopped changing, the gate stops asking.

    A check follows every learning-phase answer that changed the model: the W items that were the newest at the
    previous check are ranked by the model's predicted mean reward then and now, and Kendall's tau (tau-b) between
    the two rankings is compared with ``tau``. After ``checks`` consecutive checks at or above it the gate asks no
    more. Without ``max_rollouts_between`` that is for good (no answer, no new check); with it, the forced questions
    keep checking, and a check below ``tau`` resumes asking.
    """

    window: int = Field(10, ge=3, description="W: how many of the newest items are ranked at each check")
    tau: float = Field(
        0.9, gt=-1.0, le=1.0, description="Kendall's tau between the rankings at two checks that counts as stable"
    )
    checks: int = Field(3, ge=1, description="c: consecutive stable checks before the gate stops asking")


class ActiveConfig(StrictModel):
    """When to ask (Eq. 3.7): a question is asked when its expected information exceeds ``threshold`` lambda.

    Criteria: ``mutual-information`` — the mutual information between the answer and the latent rewards in bits
    (BALD / ln 2): at most 1 bit per pairwise question, so lambda in [0, 1) is a calibrated "how sure must the model
    be unsure"; ``laplace-kl`` — the thesis's Eq. 3.7 (expected KL between the Laplace posteriors, nats, not bounded;
    the thesis's lambda = 0.3 / 0.5 / 0.9 are in these units); ``bald`` — the mutual information in nats (< ln 2);
    ``always`` — every question.

    Optional limits on the learning-phase questions (all off by default; the initial questions are not limited),
    applied by :class:`prefgrasp_core.learner.gate.QueryGate` in this order: ``budget`` (then never ask),
    ``max_rollouts_between`` (ask regardless of the threshold), ``stop_when_stable``, ``min_rollouts_between``,
    then the criterion. Gaps count learning rollouts (invalid ones too) since the last learning-phase question, or
    since the learning phase began.
    """

    criterion: Literal["always", "laplace-kl", "bald", "mutual-information"] = "laplace-kl"
    threshold: float = Field(0.0, ge=0.0)
    during_init: Literal["always", "criterion"] = Field(
        "always",
        description="initial rollouts: ask every consecutive pair (the outcome model starts from nothing: "
        "under the prior a single answer carries too little information to pass any useful threshold)",
    )
    min_rollouts_between: int | None = Field(
        None, ge=1, description="n: at most one learning-phase question per n learning rollouts; None: no limit"
    )
    max_rollouts_between: int | None = Field(
        None,
        ge=1,
        description="m: at least one learning-phase question per m learning rollouts: after m - 1 rollouts without "
        "one, the next rollout is asked about whatever its information (keeps the model learning); None: no limit",
    )
    budget: int | None = Field(
        None, ge=0, description="at most this many learning-phase questions (asked, skips included); None: no limit"
    )
    stop_when_stable: StableStop | None = Field(
        None,
        description="stop asking once the outcome model's ranking of the newest items is stable "
        "(a table of window, tau, checks; true: the defaults); None or false: never stop",
    )

    @field_validator("stop_when_stable", mode="before")
    @classmethod
    def _stable_switch(cls, v):
        if v is True:
            return {}
        return None if v is False else v

    @model_validator(mode="after")
    def _check(self):
        if self.criterion == "bald" and self.threshold >= 0.6931471805599453:
            raise ValueError("threshold: BALD information is at most ln 2 = 0.693 nats, so this threshold never asks")
        if self.criterion == "mutual-information" and self.threshold >= 1.0:
            raise ValueError(
                "threshold: a pairwise answer carries at most 1 bit of mutual information, so a threshold of 1 bit "
                "or more never asks; use a value in [0, 1), e.g. 0.05"
            )
        n, m = self.min_rollouts_between, self.max_rollouts_between
        if n is not None and m is not None and m < n:
            raise ValueError(
                f"max_rollouts_between ({m}) must be at least min_rollouts_between ({n}): a question cannot be forced "
                "before one is allowed"
            )
        return self

    @property
    def limited(self) -> bool:
        """Whether any optional limit is set."""
        limits = (self.min_rollouts_between, self.max_rollouts_between, self.budget, self.stop_when_stable)
        return any(v is not None for v in limits)


class LearnerConfig(StrictModel):
    incremental: bool = Field(
        False,
        description="update the reward models incrementally between the scheduled hyperparameter refits: after an "
        "answer the preference model keeps its hyperparameters and input scaling, extends its prior covariance "
        "and the factor of its Laplace system by the new rows and finds the MAP by chord steps (no "
        "refactorisation); the gate reuses that solution; after the first model update the refit after an answer "
        "is deferred until the preference model is next read (a policy update, the gate, a query scheme), so that "
        "the answers between two reads are added in one solve. Faster at many rollouts; results differ from false "
        "within run-to-run noise",
    )
    policy_contexts: Literal["initial", "task"] = Field(
        "initial",
        description="the contexts each lower-level policy's context features are built from (the RBF centres and the "
        "per-dimension scale of Eq. 3.12): 'initial', the initial rollouts' or demonstrations' (as the thesis); "
        "'task', those and every candidate location of the task's objects (tried once before learning), so that "
        "the features' scale is the spread of the contexts the policy meets, not of a few demonstrations (which "
        "can be fractions of a millimetre in a contact coordinate, making the features indicators of the "
        "demonstration objects' exact sizes)",
    )
    matching_prior: Literal["fixed", "evidence"] = Field(
        "fixed",
        description="how the candidates' matching error d weighs in the upper-level choice (Eq. 3.17): 'fixed', "
        "gamma d at every rollout (the thesis); 'evidence', gamma d scaled by the least share of prior variance "
        "that the options' reward models leave at the context's candidates, so that the prior decides where "
        "nothing is known and the learned rewards where an option has been tried (prefgrasp_core.learner."
        "matching_prior)",
    )
    omega_choice: Literal["policy", "ucb"] = Field(
        "policy",
        description="how a learning rollout's motion parameters are drawn: 'policy', one sample of the lower-level "
        "policy (Algorithm 1); 'ucb', the best of omega_samples draws from the policy widened by omega_widen, scored "
        "by the option's context-parameter GP (Eq. 3.2) as mu + sqrt(omega_beta) sigma, so that what the reward "
        "model has learnt at other contexts (with reward_view: other poses) steers where the policy explores "
        "(prefgrasp_core.learner.omega_choice)",
    )
    omega_samples: int = Field(8, ge=2, le=256, description="draws scored per rollout with omega_choice = 'ucb'")
    omega_widen: float = Field(
        1.5, gt=0, le=10, description="factor on the draws' deviations from the policy mean (omega_choice = 'ucb')"
    )
    omega_beta: float = Field(
        4.0, ge=0, description="exploration weight beta of the draws' scores (omega_choice = 'ucb')"
    )
    reward_view: bool = Field(
        False,
        description="whether each option's context-parameter model (Eq. 3.1–3.2) regresses on the task's view of the "
        "local context (Task.policy_view, what the lower-level policies condition on) instead of s itself: for a task "
        "whose s holds coordinates the reward does not depend on (a grasp's contacts in the world at random object "
        "poses), so that what is learnt at one pose holds at the others (prefgrasp_core.learner.viewed_regression)",
    )
    refit_growth: float = Field(
        0.0,
        ge=0.0,
        le=10.0,
        description="re-optimise the reward models' hyperparameters at a scheduled update only once the stored "
        "items have grown by this fraction since the last optimisation (0.25: at 100, 125, 157, ... items); the "
        "updates between refit the models with their hyperparameters and input scaling kept. 0: at every update, "
        "as the thesis does. Hyperparameters settle as data accumulate, so a geometric schedule keeps the cost of "
        "refits per rollout flat",
    )
    refit_subset: int | None = Field(
        None,
        ge=16,
        description="optimise hyperparameters on the evidence of at most this many data (points of a GP "
        "regression, comparisons of a preference GP), evenly spread over the data, then fit every datum at the "
        "optimum (subset of data for the hyperparameters only). None: all data",
    )


class EvaluationConfig(StrictModel):
    every: int = Field(25, ge=1, description="evaluate after every `every` learning rollouts")
    contexts: int = Field(25, ge=1, description="number of fixed test contexts")
    seed: int = Field(2017, ge=0, description="seed of the fixed test contexts (shared by all trials)")


class ReportConfig(StrictModel):
    """What ``prefgrasp plot`` puts in ``figures/table.md``: metrics at given rollout counts, next to reference figures.

    ``reference`` maps a variant name to {column: value}, columns named like ``mean_reward@175``,
    ``correct_option_rate@150`` or ``queries@200`` (values may be numbers or short strings such as "≈ 0.8").
    """

    marks: list[int] = Field(default_factory=list)
    metrics: list[str] = Field(default_factory=lambda: ["mean_reward", "regret", "correct_option_rate", "queries"])
    reference: dict[str, dict[str, float | str]] = Field(default_factory=dict)
    reference_name: str = "thesis"


COMPONENT_KINDS = {
    "task": "tasks",
    "candidates": "candidate_generators",
    "outcome_model": "reward_models",
    "parameter_model": "reward_models",
    "lower_policy": "lower_policies",
    "upper_policy": "upper_policies",
    "oracle": "oracles",
    "query": "query_schemes",
    "executor": "executors",
}


class ExperimentConfig(StrictModel):
    """One experiment: a learner on a task, repeated over seeded trials and optional variants."""

    name: str = "experiment"
    config_dir: str | None = Field(
        None,
        description="directory that file paths in component params are relative to; load_config sets it to the "
        "config file's directory (kept when the run's copy of the config is resumed)",
    )
    seed: int = Field(0, ge=0)
    trials: int = Field(1, ge=1)
    workers: int = Field(1, ge=1, description="parallel trial processes (results do not depend on it)")
    rollouts: int = Field(500, ge=0, description="learning rollouts after initialisation")
    options: list[int] | None = Field(None, description="subset of the task's options to learn (K = 1 baseline: [0])")
    use_outcome_model: bool = Field(True, description="False: the thesis's no-ORM baseline")
    reward_source: Literal["preferences", "true-reward"] = Field(
        "preferences",
        description='what the policies and the parameter models learn from: "preferences" (the answers, through '
        'the reward models) or "true-reward" (a reference: the task\'s true reward of each rollout, e.g. Eq. 4.6, '
        "in place of the outcome model; no question is asked)",
    )
    candidates_per_option: int = Field(1, ge=1)
    checkpoint_every: int = Field(100, ge=1)

    task: Component
    candidates: Component = Component(type="task")
    outcome_model: Component = Component(type="gp-preference")
    parameter_model: Component = Component(type="gp-regression")
    lower_policy: Component = Component(type="creps")
    upper_policy: Component = Component(type="gp-ucb")
    oracle: Component = Component(type="synthetic")
    query: Component = Component(type="consecutive")
    executor: Component = Component(type="local")

    init: InitConfig = InitConfig()
    learner: LearnerConfig = LearnerConfig()
    schedule: ScheduleConfig = ScheduleConfig()
    active: ActiveConfig = ActiveConfig()
    evaluation: EvaluationConfig = EvaluationConfig()
    report: ReportConfig = ReportConfig()
    variants: dict[str, dict[str, Any]] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _default_component_types(cls, data):
        """``--set lower_policy.epsilon=0.3`` on a config without a [lower_policy] table keeps the default type."""
        if isinstance(data, dict):
            for name in COMPONENT_KINDS:
                value = data.get(name)
                default = cls.model_fields[name].default
                if isinstance(value, dict) and "type" not in value and isinstance(default, Component):
                    data = {**data, name: {"type": default.type, **value}}
        return data

    @field_validator("options")
    @classmethod
    def _options(cls, v):
        if v is not None:
            if not v:
                raise ValueError("must name at least one option")
            if len(set(v)) != len(v) or min(v) < 0:
                raise ValueError(f"must be distinct non-negative option indices, got {v}")
        return v

    @model_validator(mode="after")
    def _reward_source(self):
        if self.reward_source == "true-reward" and not self.use_outcome_model:
            raise ValueError(
                "reward_source: 'true-reward' replaces the outcome model by the true reward, so use_outcome_model = "
                "false (the no-ORM baseline) has no meaning with it; set one of the two"
            )
        return self

    @field_validator("variants")
    @classmethod
    def _variants(cls, v):
        for name in v:
            if not name or "/" in name or name.startswith("."):
                raise ValueError(f"variant name {name!r} must be a plain directory name")
        return v


def parse_config(data: Mapping[str, Any], source: str = "config") -> ExperimentConfig:
    try:
        return ExperimentConfig.model_validate(dict(data))
    except ValidationError as exc:
        raise ConfigError(f"{source} is invalid:\n" + "\n".join(format_validation_error(exc, data))) from None


def _coerce(value: str) -> Any:
    try:
        return tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return value


def apply_overrides(data: dict[str, Any], overrides: list[str] | Mapping[str, Any]) -> dict[str, Any]:
    """Apply ``dotted.key=value`` overrides (values parsed as TOML, else kept as strings) to a raw config dict.

    A key that a variant sets is overridden in that variant too: an override holds in every variant it runs, where
    the variant's own value would otherwise win over it when the variant is merged into the base."""
    data = copy.deepcopy(data)
    items = overrides.items() if isinstance(overrides, Mapping) else [_split(o) for o in overrides]
    for key, value in items:
        value = _coerce(value) if isinstance(value, str) and not isinstance(overrides, Mapping) else value
        _set_dotted(data, key, value)
        if key.split(".")[0] != "variants":
            for table in (data.get("variants") or {}).values():
                if isinstance(table, dict) and _sets(table, key):
                    _set_dotted(table, key, copy.deepcopy(value))
    return data


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"override {key!r}: {part!r} is not a table")
        node = nxt
    node[parts[-1]] = value


def _sets(table: Mapping[str, Any], key: str) -> bool:
    """Whether a variant's table sets dotted ``key`` (nested tables, or the dotted key itself)."""
    if key in table:
        return True
    head, _, rest = key.partition(".")
    return bool(rest) and isinstance(table.get(head), Mapping) and _sets(table[head], rest)


def _split(item: str) -> tuple[str, str]:
    key, sep, value = item.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"override {item!r} must look like dotted.key=value")
    return key.strip(), value.strip()


def load_config(path: str | Path, overrides: list[str] | None = None) -> tuple[ExperimentConfig, dict[str, Any]]:
    """Read a TOML config, apply overrides, validate; returns the model and the raw dict."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except IsADirectoryError:
        raise ConfigError(f"config {path} is a directory; give the path of a TOML file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"config {path} is not a text file (not UTF-8); give the path of a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML: {exc}") from None
    raw = apply_overrides(raw, overrides or [])
    raw.setdefault("config_dir", str(path.resolve().parent))
    return parse_config(raw, source=str(path)), raw


def resolve_components(cfg: ExperimentConfig, registry) -> dict[str, tuple[Any, Any]]:
    """Validate every component's params with its plugin's model: {field: (Entry, params model or dict)}."""
    out: dict[str, tuple[Any, Any]] = {}
    for field_name, kind in COMPONENT_KINDS.items():
        comp: Component = getattr(cfg, field_name)
        spec = resolve_component(
            kind, {"type": comp.type, **comp.params}, registry=registry, path=field_name, config_dir=cfg.config_dir
        )
        out[field_name] = (spec.entry, spec.config if spec.config is not None else {})
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise ConfigError(f"cannot write {v!r} to TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def dump_toml(data: Mapping[str, Any]) -> str:
    """Write a resolved config dict as TOML (scalars first, then one table per section)."""
    lines, tables = [], []
    for k, v in data.items():
        if v is None:
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{_key(k)} = {_toml_value(v)}")
    for name, table in tables:
        lines.append(f"\n[{_key(name)}]")
        for k, v in table.items():
            if v is not None:
                lines.append(f"{_key(k)} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"
