"""The backend-neutral grasp scene: hand, objects, grasp types and protocol, outcome features (imports no simulator).

Modules: :mod:`.hand` (the five-fingered hand as data), :mod:`.objects` (object library and table),
:mod:`.grasp` (grasp types, omega, local contexts, protocol), :mod:`.outcome` (contacts, lift flag, Eq. 4.6),
:mod:`.contacts` (contact points at the end of closing, object frame), :mod:`.contact_db` (per-type contact
databases, §3.3.1), :mod:`.mjcf` and :mod:`.urdf` (emitters). trimesh is needed for the object library and the
emitters.
"""

from .grasp import GRASP_TYPES, GraspPose, GraspProtocol, Timings, make_local_context, make_omega, parse_omega
from .hand import HandSpec, default_hand
from .outcome import GraspSummary, lift_flag, outcome_features, true_reward

__all__ = [
    "GRASP_TYPES",
    "GraspPose",
    "GraspProtocol",
    "Timings",
    "make_local_context",
    "make_omega",
    "parse_omega",
    "HandSpec",
    "default_hand",
    "GraspSummary",
    "lift_flag",
    "outcome_features",
    "true_reward",
]
