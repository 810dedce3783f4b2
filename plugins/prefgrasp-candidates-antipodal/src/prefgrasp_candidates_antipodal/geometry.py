"""Antipodal contact pairs on a surface point cloud: the opposite point along a ray, friction-cone angles, the
thumb/index labelling, and the dimensionless terms of the matching error d. numpy/scipy only, vectorised over
m pairs at once.

Notation: a pair is (p_a, n_a), (p_b, n_b) with outward unit normals; w = |p_b - p_a| is its width and
u = (p_b - p_a) / w its axis. A finger at p_a squeezes along +u, one at p_b along -u. With friction coefficient mu
the friction cone at a contact has half-angle alpha = arctan(mu) about the inward normal, so the pair holds against
any wrench along its axis (two-contact force closure) iff

    theta_a = angle(u, -n_a) <= alpha   and   theta_b = angle(-u, -n_b) = angle(u, n_b) <= alpha.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["opposite_points", "cone_angles", "opposition_angle", "thumb_first", "score_terms", "hand_opening"]


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _angle(cos: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(cos, -1.0, 1.0))


def opposite_points(
    points: np.ndarray,
    normals: np.ndarray,
    tree: cKDTree,
    origins: np.ndarray,
    directions: np.ndarray,
    radius: float,
    t_max: float,
    t_min: float = 0.0,
) -> np.ndarray:
    """For each ray origins[i] + t directions[i] (t > t_min) the cloud point where it first leaves the object.

    ``points``/``normals`` (N, 3) the cloud and its outward normals, ``tree`` its k-d tree, ``origins`` and unit
    ``directions`` (m, 3). A cloud point q is *on the ray* if its distance to the line is at most ``radius`` and
    t_q = (q - o) . dir lies in (t_min, t_max]; it is an *exit* if its normal points along the ray (n_q . dir > 0).
    The first exit is at t* = min t_q over the exits on the ray; of the exits with t_q <= t* + 2 radius (the
    surface patch the ray leaves through) the one nearest to the line is returned (ties: lower index).

    Returns (m,) int indices into ``points``, -1 where the ray finds no exit. The line's neighbourhood is covered
    by balls of radius sqrt(2) radius every 2 radius along it, so no point within ``radius`` of it is missed.
    """
    m = len(origins)
    out = np.full(m, -1, dtype=np.int64)
    if m == 0 or len(points) == 0:
        return out
    steps = np.arange(0.0, t_max + 2.0 * radius, 2.0 * radius)
    k = len(steps)
    centres = origins[:, None, :] + steps[None, :, None] * directions[:, None, :]
    hits = tree.query_ball_point(centres.reshape(-1, 3), np.sqrt(2.0) * radius)
    lengths = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
    if lengths.sum() == 0:
        return out
    flat = np.concatenate([np.asarray(h, dtype=np.int64) for h in hits if len(h)])
    ray = np.repeat(np.arange(m * k, dtype=np.int64) // k, lengths)
    key = np.unique(ray * len(points) + flat)  # a point seen by two balls of the same ray counts once
    ray, q = key // len(points), key % len(points)
    v = points[q] - origins[ray]
    t = np.einsum("ij,ij->i", v, directions[ray])
    perp = np.linalg.norm(v - t[:, None] * directions[ray], axis=1)
    facing = np.einsum("ij,ij->i", normals[q], directions[ray])
    ok = (perp <= radius) & (t > t_min) & (t <= t_max) & (facing > 0.0)
    ray, q, t, perp = ray[ok], q[ok], t[ok], perp[ok]
    if ray.size == 0:
        return out
    t_first = np.full(m, np.inf)
    np.minimum.at(t_first, ray, t)
    patch = t <= t_first[ray] + 2.0 * radius
    ray, q, perp = ray[patch], q[patch], perp[patch]
    order = np.lexsort((q, perp, ray))
    ray, q = ray[order], q[order]
    first = np.r_[True, ray[1:] != ray[:-1]]
    out[ray[first]] = q[first]
    return out


def cone_angles(p_a, n_a, p_b, n_b) -> tuple[np.ndarray, np.ndarray]:
    """(theta_a, theta_b) (m,) rad: the angle of each contact's squeezing direction from its inward normal (see the
    module docstring). Inputs (m, 3); p_a != p_b."""
    u = _unit_rows(np.asarray(p_b, float) - np.asarray(p_a, float))
    theta_a = _angle(-np.einsum("ij,ij->i", u, n_a))
    theta_b = _angle(np.einsum("ij,ij->i", u, n_b))
    return theta_a, theta_b


def opposition_angle(n_a, n_b) -> np.ndarray:
    """(m,) rad: angle between n_b and -n_a (0 for exactly opposed normals, n_a . n_b = -1)."""
    return _angle(-np.einsum("ij,ij->i", n_a, n_b))


def thumb_first(p_a, p_b, axes) -> np.ndarray:
    """(m,) bool: True where p_a is the thumb's contact, i.e. the thumb -> index vector p_b - p_a points along the
    first of the world ``axes`` (rows, (3, 3)) with a non-zero component (|component| > 1e-9 m) in the positive
    direction; a pair with p_a == p_b keeps p_a as the thumb."""
    v = np.asarray(p_b, float) - np.asarray(p_a, float)
    comp = v @ np.asarray(axes, float).T  # (m, 3)
    decided = np.abs(comp) > 1e-9
    first = np.argmax(decided, axis=1)
    sign = comp[np.arange(len(v)), first]
    return ~decided.any(axis=1) | (sign > 0)


def score_terms(
    p_thumb,
    n_thumb,
    p_index,
    n_index,
    *,
    alpha: float,
    nominal_width: float,
    axis,
    height_band,
    base_z: float,
    height: float,
) -> dict[str, np.ndarray]:
    """The four dimensionless terms of d (each (m,), world frame, labelled pairs):

    * ``antipodal`` = max(theta_thumb, theta_index) / alpha: the larger friction-cone angle relative to the cone's
      half-angle; 0 for an exactly antipodal pair, 1 on the cone's boundary (accepted pairs lie in [0, 1]);
    * ``width`` = |w - w_0| / w_0: relative mismatch of the width with the type's nominal aperture w_0 (the
      grasping task's placeholder d);
    * ``direction`` = angle(thumb -> index, ``axis``) / (pi / 2): how far the pair's axis turns from the type's
      canonical thumb -> index direction (0 along it, 1 perpendicular); the labelling keeps the angle <= pi / 2;
    * ``height`` = distance of the contacts' mean height above ``base_z``, as a fraction of the object's
      ``height``, to the band [lo, hi] of fractions the type's approach holds an object at (0 inside it).
    """
    v = np.asarray(p_index, float) - np.asarray(p_thumb, float)
    w = np.linalg.norm(v, axis=1)
    theta_t, theta_i = cone_angles(p_thumb, n_thumb, p_index, n_index)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    lo, hi = height_band
    frac = (0.5 * (np.asarray(p_thumb, float)[:, 2] + np.asarray(p_index, float)[:, 2]) - base_z) / height
    return {
        "antipodal": np.maximum(theta_t, theta_i) / alpha,
        "width": np.abs(w - nominal_width) / nominal_width,
        "direction": _angle((v / w[:, None]) @ axis) / (0.5 * np.pi),
        "height": np.maximum(lo - frac, 0.0) + np.maximum(frac - hi, 0.0),
    }


def _fingertip(hand, transforms, finger: str) -> tuple[np.ndarray, float]:
    """World position of the far end of ``finger``'s distal capsule axis and its radius."""
    from prefgrasp_scene.shapes import quat_to_matrix

    link = hand.link(f"{finger}_distal")
    (capsule,) = link.shapes
    radius, half = capsule.size
    axis = quat_to_matrix(capsule.quat)[:, 2]
    ends = [np.asarray(capsule.pos, float) + s * half * axis for s in (-1.0, 1.0)]
    tip = max(ends, key=np.linalg.norm)  # the end away from the joint (the link origin)
    T = transforms[link.name]
    return T[:3, :3] @ tip + T[:3, 3], float(radius)


def hand_opening(hand, preshape) -> float:
    """Widest object (m) the pre-shaped thumb and index can straddle: the distance between the ends of their
    distal capsules' axes at joint angles ``preshape`` (n_joints,), less both capsule radii."""
    from prefgrasp_scene.hand import forward_kinematics

    T = forward_kinematics(hand, preshape, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    (tip_t, r_t), (tip_i, r_i) = _fingertip(hand, T, "thumb"), _fingertip(hand, T, "index")
    return float(np.linalg.norm(tip_t - tip_i) - r_t - r_i)
