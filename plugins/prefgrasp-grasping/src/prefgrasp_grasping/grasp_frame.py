"""Motion parameters relative to the grasp location: the frame that a local context s spans.

With ``omega_frame = "grasp"`` the lower-level policies act in a frame attached to the candidate contacts instead
of the world frame: a grasp learnt on one object pose then holds at every other pose (and every candidate yaw),
because the object's translation and turn about +z move s and the frame together.

The frame G of s = [p_thumb, n_thumb, p_index, n_index] (12,):

    origin  o = (p_thumb + p_index) / 2                     the midpoint of the two contacts
    x axis  x = h / |h|,  h = (p_index - p_thumb) - ((p_index - p_thumb) . z_w) z_w
                                                            thumb -> index, made horizontal
    z axis  z = z_w = (0, 0, 1)                             the world's up: gravity and the table do not turn
    y axis  y = z x x

(x falls back to the world's x where the contacts are one above the other). For a grasp of an object lying on its side
the frame's z is the object's own axis ``up`` (horizontal) instead of the world's: x is then thumb -> index made
perpendicular to it and y = z x x points up, so that a demonstration on the standing object (palm approaching
horizontally, against y) becomes a grasp from above, across the lying object's axis. A world omega
[x_pre, x_grasp, q] (10,) has in G the parameters [R^T (x_pre - o), R^T (x_grasp - o), q_R^-1 * q] with R = [x y z];
:func:`to_world` inverts :func:`from_world` exactly (up to the quaternion's sign, which is kept in the hemisphere of
the given one).
"""

from __future__ import annotations

import numpy as np

from prefgrasp_core.errors import InvalidData
from prefgrasp_scene.grasp import make_omega, parse_omega
from prefgrasp_scene.shapes import matrix_to_quat, normalise_quat, quat_multiply

__all__ = ["grasp_frame", "from_world", "to_world", "align_quaternions"]

_UP = np.array([0.0, 0.0, 1.0])
_X = np.array([1.0, 0.0, 0.0])


def grasp_frame(s, up=None) -> tuple[np.ndarray, np.ndarray]:
    """Origin o (3,) and rotation R (3, 3) (columns: the frame's x, y, z in the world) of local context ``s``; z is
    ``up`` (3,) (unit; default the world's +z)."""
    s = np.asarray(s, float).reshape(-1)
    if s.shape != (12,) or not np.all(np.isfinite(s)):
        raise InvalidData(f"a grasp frame needs a finite local context s of 12 entries, got {s.tolist()}")
    z = _UP if up is None else np.asarray(up, float) / np.linalg.norm(up)
    thumb, index = s[0:3], s[6:9]
    h = index - thumb
    h = h - np.dot(h, z) * z
    n = float(np.linalg.norm(h))
    if n > 1e-6:
        x = h / n
    else:  # the contacts lie along z: any x perpendicular to it (the world's x where z is the world's up)
        x = np.array([1.0, 0.0, 0.0]) if up is None else np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else _X)
        x = x / np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return 0.5 * (thumb + index), R


def _quat_conj(q) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def from_world(s, omega, up=None) -> np.ndarray:
    """World omega (10,) -> omega in the grasp frame of ``s`` (with ``up``, see :func:`grasp_frame`) (10,)."""
    o, R = grasp_frame(s, up)
    pose = parse_omega(omega)
    q = quat_multiply(_quat_conj(matrix_to_quat(R)), pose.quat)
    return make_omega(R.T @ (pose.pre - o), R.T @ (pose.grasp - o), q)


def to_world(s, omega, up=None) -> np.ndarray:
    """Omega in the grasp frame of ``s`` (with ``up``) (10,) -> world omega (10,); the quaternion is normalised."""
    o, R = grasp_frame(s, up)
    pose = parse_omega(omega)
    q = quat_multiply(matrix_to_quat(R), pose.quat)
    return make_omega(o + R @ pose.pre, o + R @ pose.grasp, q)


def align_quaternions(W: np.ndarray) -> np.ndarray:
    """(n, 10) omegas with each quaternion (columns 6:10) flipped into the hemisphere of the first one's: q and -q
    are one orientation, and a Gaussian fitted to both would average them towards zero."""
    W = np.array(W, float)
    ref = normalise_quat(W[0, 6:])
    flip = W[:, 6:] @ ref < 0
    W[flip, 6:] *= -1
    return W
