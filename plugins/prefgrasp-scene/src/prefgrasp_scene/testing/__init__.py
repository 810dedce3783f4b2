"""Test kit of the grasp scene: conformance checks every grasp backend subclasses, the cross-backend comparison and
the hand-fixed grasps they run.

* :class:`~.grasp_checks.GraspSimulatorChecks` — one backend against the scene's contract and physics sanity;
* :class:`~.differential.CrossBackendChecks` — one backend against the ``mujoco`` reference on a grid of grasps;
* :mod:`.grasps` — ``side_omega``, ``top_omega`` and ``grasp`` (run one grasp and summarise it).

Each module is imported explicitly (``from prefgrasp_scene.testing.grasp_checks import GraspSimulatorChecks``).
"""
