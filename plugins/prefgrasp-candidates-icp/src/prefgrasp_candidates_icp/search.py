"""How Algorithm 2 finds j* = argmin_j d_ij and H_ij* for one patch p_i (thesis §3.3.1): ``search = "coarse"``
(default) or ``"exhaustive"``, or a table ``{type = "coarse", ...its settings}`` (a discriminated union on ``type``).

* ``exhaustive``: the engine registers every template from every starting pose (``n_yaw_starts`` rotations about
  the vertical + 4 principal-axis alignments) and keeps the lowest d -- H engine runs per template and patch (the
  search of earlier versions: seconds per patch).
* ``coarse``: one batched, vectorised trimmed ICP of all templates from all starting poses at once on a
  farthest-point subsample of each template (:mod:`.coarse`), then the engine refines the ``refine`` templates of
  lowest coarse d from their coarse pose only (kiss-icp: its finest level, :meth:`~.registration.Registrar.refine`);
  j* is the argmin over the refined d's (a refinement that scores worse than its coarse pose keeps the coarse pose)
  and, for the templates not refined, their coarse d's. The refinement gives the engine's accuracy; the coarse stage
  only has to land in the right basin. What it gives up: the exhaustive search keeps the best of H full runs per
  template, a lottery over the many shallow minima of d on a 3 mm sampled cloud, so its d is lower by a fraction of
  a millimetre on most patches (``benchmarks/bench_candidates.py`` prints the paired difference).

A matcher is built once per template set (``matcher(registrar, templates)`` of the search config) and reused for
every patch of every object.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field

from prefgrasp_core.config import StrictModel

from .coarse import CoarseTemplates, coarse_align
from .engines import shorthand
from .registration import Match, check_cloud, matching_error, refined_match, transform
from .templates import Template

__all__ = ["CoarseSearch", "ExhaustiveSearch", "Search", "CoarseMatcher", "ExhaustiveMatcher"]


class ExhaustiveMatcher:
    """Every template from every starting pose with the engine (``registrar.register``)."""

    def __init__(self, registrar, templates: Sequence[Template]):
        self.registrar, self.templates = registrar, list(templates)

    def best(self, target) -> tuple[int, Match]:
        """(j*, its Match) on a prepared target (ties: the first template)."""
        matches = [self.registrar.register(t.points, target) for t in self.templates]
        j = int(np.argmin([m.error for m in matches]))
        return j, matches[j]


class CoarseMatcher:
    """Coarse stage for all templates, engine refinement of the ``refine`` best (see the module docstring)."""

    def __init__(self, registrar, templates: Sequence[Template], *, points: int, iterations: int, refine: int):
        self.registrar, self.templates = registrar, list(templates)
        self.sources = [check_cloud(t.points, f"template {j}") for j, t in enumerate(self.templates)]
        self.prepared = CoarseTemplates.prepare(self.templates, points)
        self.iterations, self.refine = int(iterations), int(refine)

    def best(self, target) -> tuple[int, Match]:
        reg = self.registrar
        poses, errors = coarse_align(
            self.prepared,
            self.sources,
            target.points,
            target.tree,
            reg.inlier_radius,
            n_yaw=reg.n_yaw,
            principal=reg.principal,
            iterations=self.iterations,
        )
        refined = {}
        for j in np.argsort(errors, kind="stable")[: self.refine]:
            refined[int(j)] = refined_match(reg, self.sources[j], target, poses[j])
            errors[j] = refined[int(j)].error
        j = int(np.argmin(errors))  # a refined template: refinement never raises d above the others' coarse d
        if j not in refined:  # only on a tie with a template of lower index
            refined[j] = Match(
                poses[j], *matching_error(transform(poses[j], self.sources[j]), target.tree, reg.inlier_radius)
            )
        return j, refined[j]


class ExhaustiveSearch(StrictModel):
    """The engine from every starting pose for every template (slow: H engine runs per template and patch)."""

    type: Literal["exhaustive"] = "exhaustive"

    def matcher(self, registrar, templates: Sequence[Template]) -> ExhaustiveMatcher:
        return ExhaustiveMatcher(registrar, templates)


class CoarseSearch(StrictModel):
    """Batched coarse alignment of every template and start, then the engine refines the best few."""

    type: Literal["coarse"] = "coarse"
    points: int = Field(
        32, ge=3, le=1000, description="template points (farthest-point subsample) the coarse stage uses"
    )
    iterations: int = Field(10, ge=1, le=200, description="trimmed-ICP iterations of the coarse stage")
    refine: int = Field(2, ge=1, description="templates of lowest coarse d that the engine refines")

    def matcher(self, registrar, templates: Sequence[Template]) -> CoarseMatcher:
        return CoarseMatcher(registrar, templates, points=self.points, iterations=self.iterations, refine=self.refine)


Search = Annotated[CoarseSearch | ExhaustiveSearch, Field(discriminator="type"), BeforeValidator(shorthand)]
