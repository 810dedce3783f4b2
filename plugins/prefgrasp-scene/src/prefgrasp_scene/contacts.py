"""Contacts between hand links and the object at the end of closing, in the object's frame (backend-neutral).

What every grasp backend reports in its trajectory, at the instant gamma_grasp is counted (end of the squeeze
phase, i.e. with the fingers closed and settled, before the lift):

========================  =========  ==================================================================
key                       shape      meaning
========================  =========  ==================================================================
``contact_links_grasp``   (n,) int   index into :attr:`~.hand.HandSpec.link_names` of the touching link
``contact_points_grasp``  (n, 3)     contact point *on the object's surface*, world frame (m)
``contact_normals_grasp`` (n, 3)     outward unit normal of the object's surface there, world frame
========================  =========  ==================================================================

Engines place a contact point differently (MuJoCo: midway between the two penetrating surfaces), so a backend
shifts it onto the object's surface before reporting it. The points are thinned by :func:`compact_contacts`
(at most :data:`MAX_PER_LINK` per link, :data:`MAX_POINTS` in all), so a rollout's record stays small.

:func:`contacts_from_trajectory` turns them into :class:`GraspContacts` in the *object's* frame using the object
pose at the same instant (``object_pos_grasp``, ``object_quat_grasp``):

    p_obj = R(q)^T (p_world - t),     n_obj = R(q)^T n_world

Finger contact (what the local context s of §4.2.1 describes for thumb and index): the mean point and the
normalised mean normal of the finger's distal phalanx's contacts; if the distal phalanx does not touch, those of
the finger's most distal touching phalanx; None if the finger does not touch at all.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from prefgrasp_core.errors import InvalidData

from .hand import FINGERS, PHALANGES
from .shapes import quat_to_matrix

__all__ = [
    "CONTACT_KEYS",
    "MAX_PER_LINK",
    "MAX_POINTS",
    "FingerContact",
    "GraspContacts",
    "compact_contacts",
    "to_object_frame",
    "contacts_from_trajectory",
]

CONTACT_KEYS = ("contact_links_grasp", "contact_points_grasp", "contact_normals_grasp")
MAX_PER_LINK = 3
MAX_POINTS = 32
_POINT_DECIMALS = 5  # 0.01 mm: far below contact-model error, keeps the JSON record short
_NORMAL_DECIMALS = 4


def _unit_rows(normals: np.ndarray, what: str) -> np.ndarray:
    norm = np.linalg.norm(normals, axis=1)
    if np.any(~np.isfinite(norm)) or np.any(norm < 1e-9):
        raise InvalidData(f"{what}: every contact normal needs a finite, non-zero direction")
    off = np.abs(norm - 1.0) > 1e-12  # rows already of unit length stay bit-identical (records round-trip)
    out = normals.copy()
    out[off] /= norm[off, None]
    return out


def _check_arrays(links, points, normals, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    links = np.asarray(links).reshape(-1)
    points = np.asarray(points, float).reshape(-1, 3) if np.size(points) else np.zeros((0, 3))
    normals = np.asarray(normals, float).reshape(-1, 3) if np.size(normals) else np.zeros((0, 3))
    if not (len(links) == len(points) == len(normals)):
        raise InvalidData(
            f"{what}: {len(links)} links, {len(points)} points and {len(normals)} normals; "
            "each contact needs one of each"
        )
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(normals))):
        raise InvalidData(f"{what}: contact points or normals contain NaN or inf")
    return links, points, normals


@dataclass(frozen=True)
class FingerContact:
    """One finger's contact: the link it comes from, point (3,) and unit outward normal (3,), object frame."""

    link: str
    point: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class GraspContacts:
    """Contacts of hand links with the object, in the object's frame.

    ``links`` (n,) link names; ``points`` (n, 3) on the object's surface (m); ``normals`` (n, 3) outward, unit.
    """

    links: tuple[str, ...]
    points: np.ndarray
    normals: np.ndarray

    def __post_init__(self):
        links, points, normals = _check_arrays(self.links, self.points, self.normals, "grasp contacts")
        object.__setattr__(self, "links", tuple(str(x) for x in links))
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "normals", _unit_rows(normals, "grasp contacts") if len(normals) else normals)

    def __len__(self) -> int:
        return len(self.links)

    @property
    def touching_links(self) -> tuple[str, ...]:
        return tuple(sorted(set(self.links)))

    def finger_contact(self, finger: str) -> FingerContact | None:
        """The finger's contact (see the module docstring), or None if no phalanx of it touches."""
        if finger not in FINGERS:
            raise InvalidData(f"unknown finger {finger!r}; use one of {FINGERS}")
        links = np.asarray(self.links)
        for phalanx in reversed(PHALANGES):
            name = f"{finger}_{phalanx}"
            sel = links == name
            if np.any(sel):
                n = self.normals[sel].sum(axis=0)
                nn = np.linalg.norm(n)
                normal = n / nn if nn > 1e-9 else self.normals[sel][0]
                return FingerContact(name, self.points[sel].mean(axis=0), normal)
        return None

    def finger_mask(self) -> np.ndarray:
        """(n,) mask of the contacts made by finger phalanges (not the palm)."""
        return np.array([any(link.startswith(f + "_") for f in FINGERS) for link in self.links], bool)

    def to_json(self) -> dict[str, Any]:
        """JSON-safe record (rounded to 0.01 mm and 1e-4), with thumb and index contacts identified."""

        def finger(f):
            c = self.finger_contact(f)
            if c is None:
                return None
            return {
                "link": c.link,
                "point": np.round(c.point, _POINT_DECIMALS).tolist(),
                "normal": np.round(c.normal, _NORMAL_DECIMALS).tolist(),
            }

        return {
            "frame": "object",
            "links": list(self.links),
            "points": np.round(self.points, _POINT_DECIMALS).tolist(),
            "normals": np.round(self.normals, _NORMAL_DECIMALS).tolist(),
            "thumb": finger("thumb"),
            "index": finger("index"),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> GraspContacts:
        if not isinstance(data, Mapping) or data.get("frame") != "object":
            raise InvalidData("a contact record must be a mapping with frame = 'object' (from GraspContacts.to_json)")
        try:
            return cls(tuple(data["links"]), np.asarray(data["points"], float), np.asarray(data["normals"], float))
        except KeyError as exc:
            raise InvalidData(f"contact record lacks {exc.args[0]!r}") from None


def compact_contacts(
    links, points, normals, *, per_link: int = MAX_PER_LINK, max_points: int = MAX_POINTS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thin contacts to at most ``per_link`` per link and ``max_points`` in all (deterministic).

    Per link, points are kept by farthest-point order starting from the first (so the kept ones span the link's
    contact patch); if more than ``max_points`` remain, links take turns (round robin over the farthest-point
    orders) until the budget is spent. Returns (links (m,), points (m, 3), normals (m, 3)) in the input order.
    """
    links, points, normals = _check_arrays(links, points, normals, "contacts")
    orders = {}
    for link in dict.fromkeys(links.tolist()):
        idx = np.flatnonzero(links == link)
        chosen = [idx[0]]
        dist = np.linalg.norm(points[idx] - points[idx[0]], axis=1)
        while len(chosen) < min(per_link, len(idx)):
            j = int(np.argmax(dist))
            if dist[j] <= 0.0:
                break  # the rest coincide with kept points
            chosen.append(idx[j])
            dist = np.minimum(dist, np.linalg.norm(points[idx] - points[idx[j]], axis=1))
        orders[link] = chosen
    keep: list[int] = []
    rank = 0
    while len(keep) < max_points and any(rank < len(o) for o in orders.values()):
        for o in orders.values():
            if rank < len(o) and len(keep) < max_points:
                keep.append(int(o[rank]))
        rank += 1
    keep.sort()
    return links[keep], points[keep], normals[keep]


def to_object_frame(link_names: Sequence[str], points_world, normals_world, object_pos, object_quat) -> GraspContacts:
    """World-frame contacts -> :class:`GraspContacts` in the frame of an object at pose (object_pos (3,), quat)."""
    names, points, normals = _check_arrays(link_names, points_world, normals_world, "world-frame contacts")
    R = quat_to_matrix(object_quat)
    t = np.asarray(object_pos, float).reshape(3)
    return GraspContacts(tuple(str(n) for n in names), (points - t) @ R, normals @ R)


def contacts_from_trajectory(traj: Mapping[str, Any], link_names: Sequence[str]) -> GraspContacts | None:
    """The object-frame contacts at the end of closing from a backend's trajectory; None if it reports none
    (a backend without :data:`CONTACT_KEYS`)."""
    if not all(k in traj for k in CONTACT_KEYS):
        return None
    idx = np.asarray(traj["contact_links_grasp"]).reshape(-1)
    if idx.size and (idx.dtype.kind not in "iu" or idx.min() < 0 or idx.max() >= len(link_names)):
        raise InvalidData(f"contact_links_grasp must index the hand's {len(link_names)} links, got {idx.tolist()}")
    names = [link_names[int(i)] for i in idx]
    return to_object_frame(
        names,
        traj["contact_points_grasp"],
        traj["contact_normals_grasp"],
        traj["object_pos_grasp"],
        traj["object_quat_grasp"],
    )
