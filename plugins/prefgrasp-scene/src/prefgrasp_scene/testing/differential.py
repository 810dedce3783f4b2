"""Cross-backend differential test: one fixed grid of scripted grasps, run on a backend and on MuJoCo (the reference).

The grid (:data:`DIFFERENTIAL_CASES`, 48 grasps on the six known objects) holds for every object its own grasp type
nominally, 10 cm away, with open fingers, with ten times the mass, with friction 0.1, shifted 1 cm, and the two other
grasp types. Expectations are fixed *before* any backend is run, from the neutral scene's physics:

* clear-cut (``expect`` set): a nominal grasp of the type an object is made for lifts it; a grasp 10 cm away or
  with open fingers does not; a power grasp does not hold the thin rod. Every backend must agree with the reference
  on each of them.
* borderline (``expect`` None): heavier, slippery, shifted and other-type grasps, whose outcome depends on the
  contact model (a 1.5 kg rod can stay in a medium wrap; friction 0.1 may or may not hold a square bar). Lift
  outcomes must agree on at least :data:`MIN_AGREEMENT` of all cases.

A case whose start the protocol refuses (hand inside the object or the table) has status ``"refused"``, which must
agree too. Displacement tolerance, where both backends lift: the object's vertical rise within
:data:`RISE_TOLERANCE` and its horizontal displacement within :data:`HORIZONTAL_TOLERANCE`; where neither lifts, both
rises below 2 cm. The orientation change is reported but not compared: the rotational slip of a wrapped object
differs between contact models by tens of degrees (measured: up to 28 deg on the shifted rod wrap) without the grasp
being different.

Subclass :class:`CrossBackendChecks` with ``make_simulator()``; the reference is the ``mujoco`` backend from the
component registry (a :class:`~prefgrasp_core.errors.PluginNotInstalled` error says how to install it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from prefgrasp_core.errors import InvalidRollout
from prefgrasp_core.testing import ConformanceBase

from ..grasp import GRASP_TYPES, GraspSetup
from ..objects import default_library
from ..outcome import GraspSummary, lift_flag, outcome_features
from .grasps import side_omega, top_omega

__all__ = [
    "DifferentialCase",
    "CaseResult",
    "Comparison",
    "DIFFERENTIAL_CASES",
    "run_cases",
    "compare",
    "CrossBackendChecks",
    "MIN_AGREEMENT",
    "RISE_TOLERANCE",
    "HORIZONTAL_TOLERANCE",
]

MIN_AGREEMENT = 0.9
RISE_TOLERANCE = 0.01  # m
HORIZONTAL_TOLERANCE = 0.02  # m
KNOWN = ("small_box", "small_cylinder", "bottle", "can", "rod", "bar")


@dataclass(frozen=True)
class DifferentialCase:
    """One scripted grasp: ``variant`` in nominal | away | open | heavy | slippery | shifted | other-type."""

    obj: str
    grasp_type: str
    variant: str
    expect: str | None = None  # "lift" | "fail" for clear-cut cases

    @property
    def name(self) -> str:
        return f"{self.obj}/{self.grasp_type}/{self.variant}"

    def build(self, library=None) -> tuple[GraspSetup, np.ndarray]:
        lib = library or default_library()
        obj = lib.get(self.obj)
        top = self.grasp_type == "pinch"
        make = top_omega if top else side_omega
        omega = make(obj)
        kw = {}
        if self.variant == "away":
            omega = make(obj, shift=(0.0, 0.0, 0.1) if top else (-0.1, 0.0, 0.0))
        elif self.variant == "shifted":
            omega = make(obj, shift=(0.0, 0.01, 0.0))
        elif self.variant == "open":
            kw["open_fingers"] = True
        elif self.variant == "heavy":
            obj = obj.with_mass(10 * obj.mass)
        elif self.variant == "slippery":
            obj = obj.with_friction(0.1)
        return GraspSetup(obj, self.grasp_type, **kw), omega


def _grid() -> tuple[DifferentialCase, ...]:
    lib = default_library()
    cases = []
    for name in KNOWN:
        own = lib.get(name).grasp_type
        cases += [
            DifferentialCase(name, own, "nominal", "lift"),
            DifferentialCase(name, own, "away", "fail"),
            DifferentialCase(name, own, "open", "fail"),
            DifferentialCase(name, own, "heavy"),
            DifferentialCase(name, own, "slippery"),
            DifferentialCase(name, own, "shifted"),
        ]
        for other in GRASP_TYPES:
            if other != own:
                clear = "fail" if (name, other) == ("rod", "power") else None
                cases.append(DifferentialCase(name, other, "other-type", clear))
    return tuple(cases)


DIFFERENTIAL_CASES = _grid()


@dataclass
class CaseResult:
    case: DifferentialCase
    status: str  # "lift" | "fail" | "refused"
    outcome: np.ndarray | None = None  # o = [horizontal, vertical displacement, orientation change]
    error: str = ""


def run_cases(
    sim, cases: Sequence[DifferentialCase] = DIFFERENTIAL_CASES, progress: Callable[[int], None] | None = None
) -> list[CaseResult]:
    """Execute every case on ``sim``; a refused start is a result, any other error propagates."""
    lib = default_library()
    out = []
    for i, case in enumerate(cases):
        setup, omega = case.build(lib)
        try:
            summary = GraspSummary.from_trajectory(sim.execute(setup, omega))
        except InvalidRollout as exc:
            if "inside" not in str(exc):
                raise
            out.append(CaseResult(case, "refused", error=str(exc)))
        else:
            out.append(CaseResult(case, "lift" if lift_flag(summary) else "fail", outcome_features(summary)))
        if progress:
            progress(i + 1)
    return out


@dataclass
class Comparison:
    reference: str
    backend: str
    rows: list[tuple[CaseResult, CaseResult]]
    agree: int = 0
    clear_mismatches: list[str] = field(default_factory=list)
    displacement_mismatches: list[str] = field(default_factory=list)

    @property
    def agreement(self) -> float:
        return self.agree / max(len(self.rows), 1)

    @property
    def ok(self) -> bool:
        return self.agreement >= MIN_AGREEMENT and not self.clear_mismatches and not self.displacement_mismatches

    def table(self) -> str:
        def fmt(r: CaseResult) -> str:
            if r.outcome is None:
                return f"{r.status:7s}" + " " * 19
            o = r.outcome
            return f"{r.status:7s} {o[0] * 100:5.1f} {o[1] * 100:5.1f} {np.degrees(o[2]):5.1f}"

        head = (
            f"{'case':38s} {'expect':6s} | {self.reference + ' (cm cm deg)':26s} | "
            f"{self.backend + ' (cm cm deg)':26s} | agree"
        )
        lines = [head, "-" * len(head)]
        for a, b in self.rows:
            lines.append(
                f"{a.case.name:38s} {a.case.expect or '-':6s} | {fmt(a):26s} | {fmt(b):26s} | "
                f"{'yes' if a.status == b.status else 'NO'}"
            )
        lines.append(
            f"lift outcomes agree on {self.agree}/{len(self.rows)} = {self.agreement:.0%} "
            f"(needed {MIN_AGREEMENT:.0%}); clear-cut mismatches: {len(self.clear_mismatches)}; "
            f"displacement mismatches: {len(self.displacement_mismatches)}"
        )
        return "\n".join(lines)


def compare(reference: Sequence[CaseResult], other: Sequence[CaseResult], names=("mujoco", "backend")) -> Comparison:
    cmp = Comparison(names[0], names[1], list(zip(reference, other)))
    for a, b in cmp.rows:
        assert a.case == b.case, "both result lists must come from the same cases"
        if a.status == b.status:
            cmp.agree += 1
        for r, who in ((a, names[0]), (b, names[1])):
            if a.case.expect is not None and r.status != a.case.expect:
                cmp.clear_mismatches.append(f"{a.case.name}: {who} {r.status}, expected {a.case.expect}")
        if a.status == b.status == "lift":
            if (
                abs(a.outcome[1] - b.outcome[1]) > RISE_TOLERANCE
                or abs(a.outcome[0] - b.outcome[0]) > HORIZONTAL_TOLERANCE
            ):
                cmp.displacement_mismatches.append(f"{a.case.name}: displacement {a.outcome[:2]} vs {b.outcome[:2]}")
        elif a.status == b.status == "fail" and max(a.outcome[1], b.outcome[1]) > 0.02:
            cmp.displacement_mismatches.append(
                f"{a.case.name}: failed grasp rose {a.outcome[1]:.3f}/{b.outcome[1]:.3f} m"
            )
    return cmp


class CrossBackendChecks(ConformanceBase):
    """Needs ``make_simulator()``; ``backend_name`` labels the table. The reference runs once per process."""

    backend_name: ClassVar[str] = "backend"
    _reference_cache: ClassVar[dict[str, list[CaseResult]]] = {}

    def make_simulator(self):
        raise NotImplementedError

    def make_reference(self):
        from prefgrasp_core.plugins import get_registry

        return get_registry()["simulators"].get("mujoco").load()()

    def reference_results(self) -> list[CaseResult]:
        if "mujoco" not in self._reference_cache:
            self._reference_cache["mujoco"] = run_cases(self.make_reference())
        return self._reference_cache["mujoco"]

    def test_agrees_with_the_reference_backend(self):
        cmp = compare(self.reference_results(), run_cases(self.make_simulator()), ("mujoco", self.backend_name))
        print("\n" + cmp.table())
        assert not cmp.clear_mismatches, cmp.clear_mismatches
        assert cmp.agreement >= MIN_AGREEMENT, cmp.table()
        assert not cmp.displacement_mismatches, cmp.displacement_mismatches
