"""Every hook a prefgrasp plugin can implement.

Each hook receives a ``register`` callback and calls it once per component it provides::

    @hookimpl
    def prefgrasp_register_tasks(register):
        register("ballthrow", "prefgrasp_ballthrow.task:BallThrowTask",
                 config="prefgrasp_ballthrow.task:BallThrowConfig")

``register(name, factory, *, config=None, requires=(), summary="")`` takes the component's name, its factory (a class
or callable, or a lazy ``"module:attr"`` string so that registering imports nothing heavy), an optional pydantic
model (or ``"module:attr"``) that validates the component's parameters, and the distributions it needs, which are
checked before the factory is imported (see :mod:`prefgrasp_core.registry`).
"""

from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("prefgrasp")
hookimpl = pluggy.HookimplMarker("prefgrasp")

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
def prefgrasp_register_tasks(register):
    """Register tasks: what defines contexts, options, outcome features and the synthetic true reward."""


@hookspec
def prefgrasp_register_simulators(register):
    """Register simulator backends that execute rollouts (e.g. a physics engine running a grasp)."""


@hookspec
def prefgrasp_register_candidate_generators(register):
    """Register candidate generators: local contexts s (e.g. grasp locations) with a matching error d."""


@hookspec
def prefgrasp_register_reward_models(register):
    """Register reward models: outcome models learned from preferences, context-parameter regression models."""


@hookspec
def prefgrasp_register_lower_policies(register):
    """Register lower-level policies pi(omega | s), one instance per option."""


@hookspec
def prefgrasp_register_upper_policies(register):
    """Register upper-level policies that choose the option k and local context s before a rollout."""


@hookspec
def prefgrasp_register_oracles(register):
    """Register preference oracles (synthetic, terminal, web, ...)."""


@hookspec
def prefgrasp_register_query_schemes(register):
    """Register query schemes: which stored rollout the newest one is compared with."""


@hookspec
def prefgrasp_register_executors(register):
    """Register executors that run independent trials (local process pool, cluster engines)."""


@hookspec
def prefgrasp_register_kernels(register):
    """Register GP covariance functions (kernels), selected by a reward model's ``kernel = {type = name, ...}``.

    Factory: ``factory(input_dim, config) -> prefgrasp_core.gp.kernels.Kernel``, called when a reward model is
    built (once per model, before any data), with the model's input dimension and the kernel's validated config
    model (``None`` if it registered none). The kernel it returns is the prior whose ``theta`` starts the
    hyperparameter fit; it must honour the :class:`~prefgrasp_core.gp.kernels.Kernel` contract, which
    :class:`prefgrasp_core.testing.kernel_checks.KernelChecks` tests.
    """


@hookspec
def prefgrasp_register_depth_cameras(register):
    """Register simulated depth cameras, selected by a component's nested ``camera = {type = name, ...}``.

    Factory: ``factory(config) -> camera``, called once when the component that uses it is built, with the
    camera's validated config model (``None`` if it registered none). The camera's
    ``cloud(obj, object_pos, object_yaw) -> (points, normals)`` returns the partial cloud it sees of the object
    spec ``obj`` standing at ``object_pos`` (3,) with ``object_yaw`` (rad): points (n, 3) and outward unit normals
    (n, 3), both in the object's frame, the same for the same object, config and pose;
    :class:`prefgrasp_core.testing.camera_checks.DepthCameraChecks` tests it.
    """
