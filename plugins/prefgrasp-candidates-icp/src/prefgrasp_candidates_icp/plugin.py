"""Entry point: registers the ``icp`` candidate generator (imports nothing heavy)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_candidate_generators(register):
    register(
        "icp",
        "prefgrasp_candidates_icp.generator:ICPCandidates",
        config="prefgrasp_candidates_icp.generator:ICPConfig",
        requires=["kiss-icp"],
        install_hint="pip install prefgrasp-candidates-icp",
        summary="grasp locations by ICP of object patches against the grasp type's contact templates "
        "(thesis Algorithm 2); d = matching error",
    )
