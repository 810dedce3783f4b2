"""Shared by the grasping tests: one isolated registry (mujoco + grasping) and cached tasks per config."""

import numpy as np

import prefgrasp_grasping.plugin as grasping_plugin
import prefgrasp_sim_mujoco.plugin as mujoco_plugin
from prefgrasp_core.testing import isolated_registry
from prefgrasp_grasping.task import GraspingConfig

REGISTRY = isolated_registry([mujoco_plugin, grasping_plugin])
_TASK = {}


def make_task(**cfg):
    key = tuple(sorted((k, str(v)) for k, v in cfg.items()))
    if key not in _TASK:
        _TASK[key] = REGISTRY["tasks"].get("grasping").load()(GraspingConfig(**cfg), REGISTRY)
    return _TASK[key]


def point_triangle_distance(points, triangles) -> np.ndarray:
    """(n,) distance of each point (n, 3) to the nearest of ``triangles`` (m, 3, 3) (closest point, Ericson)."""
    P = np.asarray(points, float)[:, None, :]
    a, b, c = (np.asarray(triangles, float)[None, :, i] for i in range(3))
    ab, ac = b - a, c - a
    d1, d2 = (ab * (P - a)).sum(-1), (ac * (P - a)).sum(-1)
    d3, d4 = (ab * (P - b)).sum(-1), (ac * (P - b)).sum(-1)
    d5, d6 = (ab * (P - c)).sum(-1), (ac * (P - c)).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    safe = lambda x: np.where(x == 0, 1.0, x)  # noqa: E731
    denom = safe(va + vb + vc)
    q = a + ab * (vb / denom)[..., None] + ac * (vc / denom)[..., None]  # inside the face
    regions = [  # (mask, closest point): edges, then vertices (later ones win)
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * (d1 / safe(d1 - d3))[..., None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * (d2 / safe(d2 - d6))[..., None]),
        ((va <= 0) & (d4 >= d3) & (d5 >= d6), b + (c - b) * ((d4 - d3) / safe(d4 - d3 + d5 - d6))[..., None]),
        ((d1 <= 0) & (d2 <= 0), np.broadcast_to(a, q.shape)),
        ((d3 >= 0) & (d4 <= d3), np.broadcast_to(b, q.shape)),
        ((d6 >= 0) & (d5 <= d6), np.broadcast_to(c, q.shape)),
    ]
    for mask, point in regions:
        q = np.where(mask[..., None], point, q)
    return np.linalg.norm(P - q, axis=-1).min(axis=1)
