"""Hand-object contacts from PhysX's contact report, as :mod:`prefgrasp_scene.contacts` asks for them.

PhysX convention (of each reported pair ``bodies = (A, B)``): a point's ``position`` lies on the surface of B, its
``normal`` points from B to A and ``separation`` is the signed gap along it (negative: penetration). So with the
object as B the point is on the object and the normal is the object's outward normal; with the object as A the
point on the object's surface is ``position + separation * normal`` and the outward normal is ``-normal``.

PhysX reports points up to the shapes' contact offset before they touch; only points with a separation of at most
``max_separation`` count as touching.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

import numpy as np

__all__ = ["hand_pairs", "touching_contacts", "max_penetration"]


def hand_pairs(contacts: Iterable, hand_links: Mapping, other) -> Iterator[tuple[int, list, bool]]:
    """(hand link index, contact points, ``other`` is the pair's second body) of every reported pair between a
    hand link (a key of ``hand_links``, mapping PhysX link components to link indices) and the body ``other``."""
    for c in contacts:
        a, b = c.bodies
        if b is other and a in hand_links:
            yield hand_links[a], c.points, True
        elif a is other and b in hand_links:
            yield hand_links[b], c.points, False


def touching_contacts(
    contacts: Iterable, hand_links: Mapping, body, max_separation: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Touching hand-``body`` contacts: link indices (n,), points on ``body``'s surface (n, 3) and its outward unit
    normals (n, 3), world frame, sorted by link, then point, then normal.

    The sort makes the result independent of the order in which pairs are reported, which varies from run to run
    (a link touching several convex pieces of the object); the thinning of :func:`compact_contacts` depends on it."""
    links, points, normals = [], [], []
    for link, pts, body_second in hand_pairs(contacts, hand_links, body):
        for p in pts:
            sep = float(p.separation)
            if sep > max_separation:
                continue
            n = np.asarray(p.normal, float)
            pos = np.asarray(p.position, float)
            if not body_second:
                pos, n = pos + sep * n, -n
            links.append(link)
            points.append(pos)
            normals.append(n / np.linalg.norm(n))
    links = np.array(links, dtype=np.int64)
    points, normals = np.array(points, float).reshape(-1, 3), np.array(normals, float).reshape(-1, 3)
    order = np.lexsort((*normals.T[::-1], *points.T[::-1], links))  # the last key is the primary one
    return links[order], points[order], normals[order]


def max_penetration(contacts: Iterable, hand_links: Mapping, other) -> float:
    """The deepest penetration (m, >= 0) of any hand link into ``other`` among the reported points."""
    return max(
        (-float(p.separation) for _, pts, _ in hand_pairs(contacts, hand_links, other) for p in pts), default=0.0
    )
