"""Generated shape families: many members of the shapes the known objects stand for, to learn on some and test on
others never presented (examples/grasp_unseen.toml).

Six families, two per grasp type, each a parametric shape whose dimensions are drawn uniformly from a range around
(and wider than) its known object's; a member's mass is its volume times the family's density, clipped to
[0.02, 0.6] kg. Members are fixed: family f's member i is drawn from ``np.random.default_rng([FAMILY_SEED, f, i])``,
so every process and every run builds the same objects. Member names are ``<family>_<i>`` (i = 0 ..
``MEMBERS`` - 1).

=================  ============  =========================================================================
family             grasp type    dimensions (m)
=================  ============  =========================================================================
``box_pinch``      pinch         square box, side 0.026-0.044, height 0.03-0.055
``cyl_pinch``      pinch         cylinder, radius 0.012-0.022, height 0.03-0.06
``can_power``      power         cylinder, radius 0.028-0.040, height 0.10-0.15
``bottle_power``   power         bottle: body radius 0.028-0.038 up to 0.55-0.7 of its height 0.17-0.24,
                                 shoulder, neck radius 0.011-0.016
``rod_wrap``       medium_wrap   cylinder, radius 0.012-0.019, height 0.13-0.19
``bar_wrap``       medium_wrap   box, side 0.022-0.034 by 0.022-0.04, height 0.13-0.19
=================  ============  =========================================================================
"""

from __future__ import annotations

import functools

import numpy as np

from .objects import ObjectSpec, box, cylinder, revolved

__all__ = ["FAMILIES", "MEMBERS", "family_members", "members_of"]

FAMILY_SEED = 20171
MEMBERS = 8
_DENSITY = {"box_pinch": 500.0, "cyl_pinch": 600.0, "can_power": 550.0, "bottle_power": 450.0}
_DENSITY |= {"rod_wrap": 700.0, "bar_wrap": 600.0}


def _mass(family: str, volume: float) -> float:
    return float(np.clip(_DENSITY[family] * volume, 0.02, 0.6))


def _box_pinch(name, rng):
    side, h = rng.uniform(0.026, 0.044), rng.uniform(0.03, 0.055)
    return box(name, "pinch", (side, side, h), _mass("box_pinch", side * side * h), source="family")


def _cyl_pinch(name, rng):
    r, h = rng.uniform(0.012, 0.022), rng.uniform(0.03, 0.06)
    return cylinder(name, "pinch", r, h, _mass("cyl_pinch", np.pi * r * r * h), source="family")


def _can_power(name, rng):
    r, h = rng.uniform(0.028, 0.04), rng.uniform(0.10, 0.15)
    return cylinder(name, "power", r, h, _mass("can_power", np.pi * r * r * h), source="family")


def _bottle_power(name, rng):
    r, h = rng.uniform(0.028, 0.038), rng.uniform(0.17, 0.24)
    body, neck = rng.uniform(0.55, 0.7) * h, rng.uniform(0.011, 0.016)
    profile = [(0.0, r), (body, r), (body + 0.03, 0.5 * (r + neck)), (body + 0.05, neck), (h, neck)]
    volume = np.pi * (r * r * body + neck * neck * (h - body))
    return revolved(name, "power", profile, _mass("bottle_power", volume), source="family")


def _rod_wrap(name, rng):
    r, h = rng.uniform(0.012, 0.019), rng.uniform(0.13, 0.19)
    return cylinder(name, "medium_wrap", r, h, _mass("rod_wrap", np.pi * r * r * h), source="family")


def _bar_wrap(name, rng):
    a, b, h = rng.uniform(0.022, 0.034), rng.uniform(0.022, 0.04), rng.uniform(0.13, 0.19)
    return box(name, "medium_wrap", (a, b, h), _mass("bar_wrap", a * b * h), source="family")


FAMILIES = {
    "box_pinch": _box_pinch,
    "cyl_pinch": _cyl_pinch,
    "can_power": _can_power,
    "bottle_power": _bottle_power,
    "rod_wrap": _rod_wrap,
    "bar_wrap": _bar_wrap,
}


@functools.lru_cache(maxsize=1)
def family_members() -> tuple[ObjectSpec, ...]:
    """Every member of every family (``MEMBERS`` each), in family order."""
    return tuple(
        make(f"{family}_{i}", np.random.default_rng([FAMILY_SEED, f, i]))
        for f, (family, make) in enumerate(FAMILIES.items())
        for i in range(MEMBERS)
    )


def members_of(family: str) -> list[ObjectSpec]:
    """The members of one family."""
    return [o for o in family_members() if o.name.rsplit("_", 1)[0] == family]
