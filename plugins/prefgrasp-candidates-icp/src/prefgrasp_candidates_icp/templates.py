"""Contact templates C_j of Algorithm 2 (thesis §3.3.1): the contact parts of successful grasps, with the two
contacts the local context s describes.

s = [thumb contact, index contact]. In a medium wrap the thumb stays adducted and does not touch (the palm and the
curled fingertips hold the object), so where the thumb does not touch, the palm's contact takes the thumb's slot:
it is the contact that opposes the index finger's across the object, as the thumb's does in a pinch or a power
grasp. Deviation from the thesis, which describes s by thumb and index only (its medium wraps touched with the
thumb); without it no medium-wrap grasp would yield a template.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prefgrasp_scene.contact_db import ContactDatabase, ContactEntry
from prefgrasp_scene.contacts import FingerContact

from .registration import MIN_POINTS

__all__ = ["FINGERS_OF_S", "Template", "slot_contacts", "template_from_entry", "templates_from_database"]

FINGERS_OF_S = ("thumb", "index")


@dataclass(frozen=True)
class Template:
    """A contact template C_j: ``points`` (m, 3) object frame, ``finger`` (m,) index into FINGERS_OF_S (nearest
    of thumb/index contact), and those fingers' contact points (2, 3) and outward normals (2, 3). ``source`` is the
    object it was recorded on, ``rollout`` the rollout it came from (None if unknown)."""

    points: np.ndarray
    finger: np.ndarray
    contacts: np.ndarray
    normals: np.ndarray
    source: str
    rollout: int | None = None

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(self.points - self.points.mean(axis=0), axis=1).max())

    @property
    def inset(self) -> float:
        """Depth of the centroid below the template's nearest point (0 for a one-sided part)."""
        return float(np.linalg.norm(self.points - self.points.mean(axis=0), axis=1).min())


def _palm_contact(contacts) -> FingerContact | None:
    sel = np.asarray(contacts.links) == "palm"
    if not np.any(sel):
        return None
    n = contacts.normals[sel].sum(axis=0)
    nn = np.linalg.norm(n)
    return FingerContact("palm", contacts.points[sel].mean(axis=0), n / nn if nn > 1e-9 else contacts.normals[sel][0])


def slot_contacts(contacts) -> list[FingerContact | None]:
    """The contacts of the two slots of s: the thumb's (or, if the thumb does not touch, the palm's) and the
    index finger's."""
    return [contacts.finger_contact("thumb") or _palm_contact(contacts), contacts.finger_contact("index")]


def template_from_entry(e: ContactEntry) -> Template | None:
    """The template of a database entry; None unless both slots of s touch (thumb or palm, and index), the part has
    at least MIN_POINTS points and it is not (nearly) collinear."""
    fc = slot_contacts(e.contacts)
    if any(c is None for c in fc) or len(e.part_points) < MIN_POINTS:
        return None
    contacts = np.stack([c.point for c in fc])
    normals = np.stack([c.normal for c in fc])
    finger = np.argmin(np.linalg.norm(e.part_points[:, None, :] - contacts[None], axis=2), axis=1)
    spread = np.linalg.svd(e.part_points - e.part_points.mean(axis=0), compute_uv=False)
    if spread[1] < 1e-3 * spread[0]:
        return None
    return Template(e.part_points.copy(), finger, contacts, normals, e.object, e.rollout)


def templates_from_database(db: ContactDatabase) -> list[Template]:
    """Templates of the entries with both slots of s touching and at least MIN_POINTS points in the part."""
    out = []
    for e in db:
        t = template_from_entry(e)
        if t is not None:
            out.append(t)
    return out
