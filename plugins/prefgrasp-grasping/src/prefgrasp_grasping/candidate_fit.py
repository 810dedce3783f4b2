"""Whether a candidate's contacts s are a pair the hand can close on with a grasp type.

A side grasp (power, medium wrap) squeezes the object between thumb and fingers, horizontally; it holds when

* both normals are nearly horizontal: |n . z| <= sin(:data:`MAX_NORMAL_TILT`) (on a tilted face -- a bottle's
  shoulder, a ball away from its equator -- the lift slides the hand along the face and off the object),
* the two contact normals are nearly opposed: n_thumb . n_index <= -cos(:data:`MAX_OPPOSITION_ANGLE`) (at an edge
  or a handle the squeeze pushes the object out of the hand),
* the contact width |p_index - p_thumb| lies in the type's :data:`APERTURE_RANGE`.

The aperture ranges are the widths on which the scripted side grasps lift (measured on MuJoCo on cylinders of
0.16 m height and 0.15 kg, three demonstration variants each): the power grasp lifts diameters of 0.052 to 0.16 m
(not 0.048 and less: the fingers close before they reach it), the medium wrap 0.012 to 0.104 m (not 0.008, nor 0.12
and more). Each bound lies between the last diameter that lifted and the first that did not (the power grasp's upper
bound is the largest diameter tried).
"""

from __future__ import annotations

import numpy as np

__all__ = ["APERTURE_RANGE", "MAX_OPPOSITION_ANGLE", "MAX_NORMAL_TILT", "side_pair_misfit"]

APERTURE_RANGE = {"power": (0.05, 0.16), "medium_wrap": (0.01, 0.11)}  # m, contact widths a side grasp lifts
MAX_OPPOSITION_ANGLE = np.deg2rad(20.0)  # rad, largest angle between n_thumb and -n_index
MAX_NORMAL_TILT = np.deg2rad(10.0)  # rad, largest angle of a contact normal from the horizontal


def side_pair_misfit(s, grasp_type: str) -> str | None:
    """Why the contacts ``s`` (12,) are not a graspable pair for side grasp ``grasp_type`` (a short phrase naming
    the failed condition), or None if they are."""
    s = np.asarray(s, float)
    n_thumb, n_index = s[3:6], s[9:12]
    if max(abs(n_thumb[2]), abs(n_index[2])) > np.sin(MAX_NORMAL_TILT):
        return "normals not horizontal"
    if float(n_thumb @ n_index) > -np.cos(MAX_OPPOSITION_ANGLE):
        return "normals not opposed"
    lo, hi = APERTURE_RANGE[grasp_type]
    width = float(np.linalg.norm(s[6:9] - s[0:3]))
    if not lo <= width <= hi:
        return f"width outside [{lo}, {hi}] m"
    return None
