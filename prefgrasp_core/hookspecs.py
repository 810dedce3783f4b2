"""Every hook a prefgrasp plugin can implement: one ``prefgrasp_register_<kind>`` per component kind.

Each hook receives a :class:`Register` callback and calls it once per component it provides::

    @hookimpl
    def prefgrasp_register_tasks(register):
        register("ballthrow", "prefgrasp_ballthrow.task:BallThrowTask",
                 config="prefgrasp_ballthrow.task:BallThrowConfig")

When the hooks are called: all of them once, when the component registry is built (the first
:func:`prefgrasp_core.get_registry`, or every :func:`prefgrasp_core.testing.isolated_registry`). Registering
imports nothing: the factory is imported and called only when a component is *created* — when an experiment (or a
task, for its simulator) builds it from a config — with the arguments its kind's convention below names.

The factory receives the component's parameters as an instance of its ``config`` model (validated when the experiment
config is loaded), or ``None`` when the component has no model or the config gives no parameters. Each kind's
contract is checked by the conformance class named in its hook (see ``docs/plugins.md``).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Protocol

import pluggy

__all__ = ["KINDS", "Register", "hookimpl", "hookspec"]

hookspec = pluggy.HookspecMarker("prefgrasp")
hookimpl = pluggy.HookimplMarker("prefgrasp")


class Register(Protocol):
    """The ``register`` callback every ``prefgrasp_register_<kind>`` hook receives.

    :param name: the component's name, unique within its kind (what experiment configs write as ``type``).
    :param factory: a class or callable following its kind's convention, or a lazy ``"package.module:attr"``
        string (preferred: registering then imports nothing heavy).
    :param config: an optional pydantic model (or ``"module:attr"``) validating the component's parameters;
        without one, a config giving parameters is refused.
    :param requires: third-party requirements (``"mujoco>=3"``), checked before the factory is imported; a missing
        one raises :class:`~prefgrasp_core.errors.DependencyNotInstalled` with the pip command.
    :param summary: one line for ``prefgrasp plugins``.
    :param install_hint: the command that installs the requirements, if not ``pip install <requirement>``.
    """

    def __call__(
        self,
        name: str,
        factory: Any,
        *,
        config: Any = None,
        requires: Iterable[str] = (),
        summary: str = "",
        install_hint: str = "",
    ) -> None: ...


#: Component kinds, each with its register hook ``prefgrasp_register_<kind>``.
KINDS = (
    "tasks",
    "simulators",
    "candidate_generators",
    "reward_models",
    "lower_policies",
    "upper_policies",
    "oracles",
    "query_schemes",
    "executors",
    "kernels",
    "depth_cameras",
)


@hookspec
def prefgrasp_register_tasks(register: Register) -> None:
    """Register tasks: what defines contexts, options, outcome features and the synthetic true reward.

    Factory: ``factory(config, registry) -> Task`` (:class:`prefgrasp_core.interfaces.Task`), called when an
    experiment is set up; ``registry`` is the component registry, from which a task builds its simulator.
    Conformance: :class:`prefgrasp_core.testing.TaskChecks`.
    """


@hookspec
def prefgrasp_register_simulators(register: Register) -> None:
    """Register simulator backends that execute rollouts (e.g. a physics engine running a grasp).

    Factory: ``factory(config) -> Simulator`` (:class:`prefgrasp_core.interfaces.Simulator`), called by the task
    that uses the backend when the task is created (it looks the backend up by name in the registry).
    Conformance: :class:`prefgrasp_core.testing.SimulatorChecks` (grasp backends also
    :class:`prefgrasp_scene.testing.grasp_checks.GraspSimulatorChecks`).
    """


@hookspec
def prefgrasp_register_candidate_generators(register: Register) -> None:
    """Register candidate generators: local contexts s (e.g. grasp locations) with a matching error d.

    Factory: ``factory(config) -> CandidateGenerator`` (:class:`prefgrasp_core.interfaces.CandidateGenerator`),
    called when an experiment is set up; ``generate(task, context, option, n, rng)`` is then called before every
    rollout. Conformance: :class:`prefgrasp_core.testing.CandidateGeneratorChecks`.
    """


@hookspec
def prefgrasp_register_reward_models(register: Register) -> None:
    """Register reward models: outcome models learned from preferences, context-parameter regression models.

    Factory: ``factory(input_dim, config, **options) -> RewardModel`` — a
    :class:`~prefgrasp_core.interfaces.PreferenceRewardModel` (outcome model) or a
    :class:`~prefgrasp_core.interfaces.RegressionRewardModel` (parameter model), called when an experiment is set up
    (one parameter model per option); ``options`` is ``option_dim=True`` for the no-outcome-model variant.
    Conformance: :class:`prefgrasp_core.testing.PreferenceModelChecks` or
    :class:`prefgrasp_core.testing.RegressionModelChecks`, by the interface the model implements.
    """


@hookspec
def prefgrasp_register_lower_policies(register: Register) -> None:
    """Register lower-level policies pi(omega | s), one instance per option.

    Factory: ``factory(mean, cov, init_contexts, config, rng) -> LowerPolicy``
    (:class:`prefgrasp_core.interfaces.LowerPolicy`), called once per option after its initial rollouts, with the
    task's initial Gaussian (mean (d_omega,), cov (d_omega, d_omega)) and the initial local contexts (n, d_s).
    Conformance: :class:`prefgrasp_core.testing.LowerPolicyChecks`.
    """


@hookspec
def prefgrasp_register_upper_policies(register: Register) -> None:
    """Register upper-level policies that choose the option k and local context s before a rollout.

    Factory: ``factory(config) -> UpperPolicy`` (:class:`prefgrasp_core.interfaces.UpperPolicy`), called when an
    experiment is set up. Conformance: :class:`prefgrasp_core.testing.UpperPolicyChecks`.
    """


@hookspec
def prefgrasp_register_oracles(register: Register) -> None:
    """Register preference oracles (synthetic, terminal, web, ...).

    Factory: ``factory(task=..., config=..., seed=..., run_dir=...) -> PreferenceOracle`` (keyword arguments;
    :class:`prefgrasp_core.interfaces.PreferenceOracle`), called when a trial starts; ``seed`` is the trial's oracle
    seed, ``run_dir`` its directory (or None). Conformance: :class:`prefgrasp_core.testing.OracleChecks`.
    """


@hookspec
def prefgrasp_register_query_schemes(register: Register) -> None:
    """Register query schemes: what the person is asked after each rollout — which stored rollout the newest one is
    compared with (``partner``), or which k >= 2 stored items are shown together (``question``).

    Factory: ``factory(config) -> QueryScheme`` (:class:`prefgrasp_core.interfaces.QueryScheme`), called when an
    experiment is set up. Conformance: :class:`prefgrasp_core.testing.QuerySchemeChecks`.
    """


@hookspec
def prefgrasp_register_executors(register: Register) -> None:
    """Register executors that run independent trials (local process pool, cluster engines).

    Factory: ``factory(config) -> Executor`` (:class:`prefgrasp_core.interfaces.Executor`), called once per
    ``run_experiment`` / ``resume_experiment`` before the trials start.
    Conformance: :class:`prefgrasp_core.testing.ExecutorChecks`.
    """


@hookspec
def prefgrasp_register_kernels(register: Register) -> None:
    """Register GP covariance functions (kernels), selected by a reward model's ``kernel = {type = name, ...}``.

    Factory: ``factory(input_dim, config) -> prefgrasp_core.gp.kernels.Kernel``, called when a reward model is
    built (once per model, before any data), with the model's input dimension and the kernel's validated config
    model (``None`` if it registered none). The kernel it returns is the prior whose ``theta`` starts the
    hyperparameter fit; it must honour the :class:`~prefgrasp_core.gp.kernels.Kernel` contract.
    Conformance: :class:`prefgrasp_core.testing.kernel_checks.KernelChecks`.
    """


@hookspec
def prefgrasp_register_depth_cameras(register: Register) -> None:
    """Register simulated depth cameras, selected by a component's nested ``camera = {type = name, ...}``.

    Factory: ``factory(config) -> camera``, called once when the component that uses it is built, with the
    camera's validated config model (``None`` if it registered none). The camera's
    ``cloud(obj, object_pos, object_yaw) -> (points, normals)`` returns the partial cloud it sees of the object
    spec ``obj`` standing at ``object_pos`` (3,) with ``object_yaw`` (rad): points (n, 3) and outward unit normals
    (n, 3), both in the object's frame, the same for the same object, config and pose.
    Conformance: :class:`prefgrasp_core.testing.camera_checks.DepthCameraChecks`.
    """
