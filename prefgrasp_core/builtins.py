"""The core's own components, registered through the same hooks as any plugin.

Factory conventions (what the learner passes), per kind (documented per hook in :mod:`prefgrasp_core.hookspecs`):

=====================  ==================================================================
tasks                  ``factory(config, registry)`` -> Task
candidate_generators   ``factory(config)`` -> CandidateGenerator
reward_models          ``factory(input_dim, config, **options)`` -> RewardModel
lower_policies         ``factory(mean, cov, init_contexts, config, rng)`` -> LowerPolicy
upper_policies         ``factory(config)`` -> UpperPolicy
oracles                ``factory(task=..., config=..., seed=..., run_dir=...)`` -> PreferenceOracle
query_schemes          ``factory(config)`` -> QueryScheme
executors              ``factory(config)`` -> Executor
kernels                ``factory(input_dim, config)`` -> Kernel
depth_cameras          ``factory(config)`` -> camera with ``cloud(obj, object_pos, object_yaw)``
=====================  ==================================================================
"""

from __future__ import annotations

from .hookspecs import hookimpl

C = "prefgrasp_core.components"


@hookimpl
def prefgrasp_register_candidate_generators(register):
    register("task", f"{C}.candidates:TaskCandidates", summary="the task's own local contexts")


@hookimpl
def prefgrasp_register_reward_models(register):
    register(
        "gp-preference",
        f"{C}.reward_models:GPPreferenceModel",
        config=f"{C}.reward_models:GPPreferenceConfig",
        summary="GP preference learning with Laplace approximation (outcome reward model)",
    )
    register(
        "gp-regression",
        f"{C}.reward_models:GPRegressionModel",
        config=f"{C}.reward_models:GPRegressionConfig",
        summary="GP regression with evidence maximisation (context-parameter reward model)",
    )


@hookimpl
def prefgrasp_register_lower_policies(register):
    register(
        "creps",
        f"{C}.lower:CREPSPolicy",
        config=f"{C}.lower:CREPSConfig",
        summary="contextual REPS with RBF context features and CECER",
    )


@hookimpl
def prefgrasp_register_upper_policies(register):
    register(
        "gp-ucb",
        f"{C}.upper:GPUCB",
        config=f"{C}.upper:GPUCBConfig",
        summary="expected contextual GP-UCB with matching-error term",
    )


@hookimpl
def prefgrasp_register_oracles(register):
    register(
        "synthetic",
        f"{C}.oracles:SyntheticOracle",
        config=f"{C}.oracles:SyntheticOracleConfig",
        summary="noisy true reward (thesis §4)",
    )
    register(
        "terminal",
        f"{C}.terminal_oracle:TerminalOracle",
        config=f"{C}.terminal_oracle:TerminalOracleConfig",
        summary="a person at the terminal answers with one key (1/2/e/s)",
    )


@hookimpl
def prefgrasp_register_query_schemes(register):
    register("consecutive", f"{C}.queries:ConsecutiveScheme", summary="compare with the previous rollout (thesis)")
    register("best", f"{C}.queries:BestScheme", summary="compare with the best stored outcome")
    register(
        "most-informative",
        f"{C}.queries:MostInformativeScheme",
        config=f"{C}.queries:MostInformativeConfig",
        summary="compare with the stored outcome of largest expected information gain",
    )
    register(
        "bald-pair",
        f"{C}.queries:BaldPairScheme",
        config=f"{C}.queries:PairSearchConfig",
        summary="ask about the pair of recent outcomes of largest mutual information (BALD)",
    )
    register(
        "eubo-pair",
        f"{C}.queries:EuboPairScheme",
        config=f"{C}.queries:PairSearchConfig",
        summary="ask about the pair of recent outcomes of largest expected utility of the better one (EUBO)",
    )
    register(
        "best-of-k",
        f"{C}.queries:BestOfKScheme",
        config=f"{C}.queries:BestOfKConfig",
        summary="show the newest and k - 1 informative stored outcomes; the person picks the best",
    )


@hookimpl
def prefgrasp_register_executors(register):
    register("local", f"{C}.executors:LocalExecutor", summary="process pool on this machine")


@hookimpl
def prefgrasp_register_kernels(register):
    register(
        "se",
        "prefgrasp_core.gp.kernels.se:se_kernel",
        config="prefgrasp_core.gp.kernels.se:SEKernelConfig",
        summary="squared exponential with one lengthscale per input dimension (ARD, Eq. 2.2)",
    )
