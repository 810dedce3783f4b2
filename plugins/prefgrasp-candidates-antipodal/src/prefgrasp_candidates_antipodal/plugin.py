"""Entry point: registers the ``antipodal`` candidate generator (imports nothing heavy)."""

from prefgrasp_core import hookimpl


@hookimpl
def prefgrasp_register_candidate_generators(register):
    register(
        "antipodal",
        "prefgrasp_candidates_antipodal.generator:AntipodalCandidates",
        config="prefgrasp_candidates_antipodal.generator:AntipodalConfig",
        requires=(),
        install_hint="pip install prefgrasp-candidates-antipodal",
        summary="template-free grasp locations: antipodal thumb-index pairs on the object's surface cloud; "
        "d = friction-cone, width and approach mismatch",
    )
