"""Test kit for prefgrasp and its plugins: conformance base classes and pytest fixtures.

A plugin's conformance test is a few lines::

    from prefgrasp_core.testing import TaskChecks

    class TestMyTask(TaskChecks):
        def make_task(self):
            return MyTask(MyTaskConfig())

The fixtures (``prefgrasp_registry``, ``prefgrasp_plugin_registry``) come from the pytest plugin
:mod:`prefgrasp_core.testing.pytest_plugin`, installed with the core as a ``pytest11`` entry point.
Grasp simulator backends subclass ``GraspSimulatorChecks`` of the grasp scene's own test kit
(``prefgrasp_scene.testing.grasp_checks``, distribution ``prefgrasp-scene``): the core knows nothing about grasping.
Which class checks which component kind: :data:`CONFORMANCE_BY_KIND`
(:mod:`prefgrasp_core.testing.kind_checks`); :func:`conformance_class` binds a registered component to it.
Expected failures are declared in ``expected_failures = {"test_name": "reason"}`` and become xfail, never skips.
"""

from .camera_checks import DepthCameraChecks
from .conformance import (
    CandidateGeneratorChecks,
    ConformanceBase,
    LowerPolicyChecks,
    OracleChecks,
    PreferenceModelChecks,
    QuerySchemeChecks,
    RegressionModelChecks,
    SimulatorChecks,
    TaskChecks,
    UpperPolicyChecks,
)
from .executor_checks import ExecutorChecks
from .kernel_checks import KernelChecks
from .kind_checks import CONFORMANCE_BY_KIND, conformance_class
from .registries import isolated_registry

__all__ = [
    "CONFORMANCE_BY_KIND",
    "CandidateGeneratorChecks",
    "DepthCameraChecks",
    "ExecutorChecks",
    "KernelChecks",
    "OracleChecks",
    "ConformanceBase",
    "conformance_class",
    "LowerPolicyChecks",
    "PreferenceModelChecks",
    "QuerySchemeChecks",
    "RegressionModelChecks",
    "SimulatorChecks",
    "TaskChecks",
    "UpperPolicyChecks",
    "isolated_registry",
]
