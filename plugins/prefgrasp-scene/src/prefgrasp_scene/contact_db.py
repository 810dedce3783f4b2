"""Per-grasp-type contact databases C^k (thesis §3.3.1, Fig. 3.1, Fig. 3.2a, Algorithm 2's initialisation).

After a *successful* grasp, the contacts of the fingers with the object and the object's *contact part* -- the points
of the object's point cloud within ``radius`` of a finger contact -- are added to the database of the grasp type
used. Candidate generation (Algorithm 2) later matches these contact parts to a presented object's point cloud by
ICP. Everything is stored in the object's frame (origin at the centre of its base, +z up; see :mod:`.objects`).

Point cloud: ``density`` points per m^2 of piece surface (at least 1000, at most 20000), uniform by area on the
object's outer surface (:meth:`~.objects.ObjectSpec.sample_outer_surface`). It is drawn once per object from a
generator seeded by (``seed``, the object's name), so the same object yields the same cloud in every entry, run
and process. Each contact-part point is labelled with its nearest finger contact (``part_contact``: an index into
the entry's contacts), so the parts of thumb and index -- what the local context s describes -- can be told apart.

Files (no pickle): ``<stem>.json`` holds the metadata and per entry the object, the rollout index, the contact
links and the counts; ``<stem>.npz`` the arrays, entries concatenated in order (``contact_points``,
``contact_normals`` (N, 3); ``part_points``, ``part_normals`` (M, 3); ``part_contact`` (M,) int64).

The thesis does not give the neighbourhood radius; 15 mm is about a fingertip's width (the phalanx radius is
8.5-9.5 mm), enough to capture the local shape a finger rests on.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from prefgrasp_core.errors import InvalidData

from .contacts import GraspContacts
from .grasp import GRASP_TYPES

__all__ = [
    "ContactEntry",
    "ContactDatabase",
    "databases_from_rollouts",
    "seed_from_demonstrations",
    "save_databases",
    "load_databases",
    "DEFAULT_RADIUS",
    "DEFAULT_DENSITY",
]

DEFAULT_RADIUS = 0.015
DEFAULT_DENSITY = 1.0e5  # points per m^2: ~3 mm spacing, ~70 points in a 15 mm neighbourhood
_MIN_CLOUD, _MAX_CLOUD = 1000, 20000
FORMAT = "prefgrasp-contact-db"
VERSION = 1


@dataclass(frozen=True)
class ContactEntry:
    """One successful grasp: ``contacts`` (object frame), the contact part ``part_points`` (m, 3) with outward
    ``part_normals`` (m, 3), and ``part_contact`` (m,): the index of each part point's nearest finger contact."""

    object: str
    contacts: GraspContacts
    part_points: np.ndarray
    part_normals: np.ndarray
    part_contact: np.ndarray
    rollout: int | None = None

    def finger_part(self, finger: str) -> np.ndarray:
        """(m_f, 3) contact-part points nearest to a contact of ``finger`` (any of its phalanges)."""
        owners = np.array([link.startswith(finger + "_") for link in self.contacts.links], bool)
        return self.part_points[owners[self.part_contact]] if len(self.part_contact) else np.zeros((0, 3))


class ContactDatabase:
    """The contact database of one grasp type (see the module docstring)."""

    def __init__(
        self, grasp_type: str, *, radius: float = DEFAULT_RADIUS, density: float = DEFAULT_DENSITY, seed: int = 0
    ):
        if grasp_type not in GRASP_TYPES:
            raise InvalidData(f"unknown grasp type {grasp_type!r}; use one of {GRASP_TYPES}")
        if not (np.isfinite(radius) and radius > 0):
            raise InvalidData(f"contact-part radius must be a positive number of metres, got {radius!r}")
        if not (np.isfinite(density) and density > 0):
            raise InvalidData(f"point-cloud density must be a positive number of points per m^2, got {density!r}")
        self.grasp_type = grasp_type
        self.radius = float(radius)
        self.density = float(density)
        self.seed = int(seed)
        self.entries: list[ContactEntry] = []
        self._clouds: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self) -> Iterator[ContactEntry]:
        return iter(self.entries)

    # -- building --------------------------------------------------------------------------------------------------
    def object_cloud(self, obj) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) points and outward normals of ``obj``'s outer surface, object frame (deterministic, cached)."""
        if obj.name not in self._clouds:
            n = int(np.clip(self.density * float(obj.mesh().area), _MIN_CLOUD, _MAX_CLOUD))
            rng = np.random.default_rng([self.seed, zlib.crc32(obj.name.encode())])
            self._clouds[obj.name] = obj.sample_outer_surface(n, rng)
        return self._clouds[obj.name]

    def add(self, obj, contacts: GraspContacts, *, rollout: int | None = None) -> ContactEntry | None:
        """Add the contacts of a successful grasp of ``obj`` (an ObjectSpec) and their contact part.

        Returns the new entry, or None if no finger touches (nothing for candidate generation to match)."""
        fingers = np.flatnonzero(contacts.finger_mask())
        if fingers.size == 0:
            return None
        pts, nrm = self.object_cloud(obj)
        d = np.linalg.norm(pts[:, None, :] - contacts.points[fingers][None, :, :], axis=2)  # (n, n_finger)
        near = d.min(axis=1) <= self.radius
        entry = ContactEntry(
            object=obj.name,
            contacts=contacts,
            part_points=pts[near].copy(),
            part_normals=nrm[near].copy(),
            part_contact=fingers[np.argmin(d[near], axis=1)].astype(np.int64),
            rollout=None if rollout is None else int(rollout),
        )
        self.entries.append(entry)
        return entry

    def add_from_rollout(self, rollout, object_spec) -> ContactEntry | None:
        """Add a rollout of this grasp type on ``object_spec`` if it succeeded; a failed or invalid one adds nothing
        (returns None). The contacts come from ``rollout.info['contacts']`` (what the grasping task records)."""
        if not rollout.valid or not rollout.success:
            return None
        if rollout.context.key != object_spec.name:
            raise InvalidData(f"rollout {rollout.index} grasped {rollout.context.key!r}, not {object_spec.name!r}")
        gtype = GRASP_TYPES[rollout.option] if 0 <= rollout.option < len(GRASP_TYPES) else None
        if gtype != self.grasp_type:
            raise InvalidData(
                f"rollout {rollout.index} used grasp type {gtype!r}; this database is for {self.grasp_type!r}"
            )
        record = (rollout.info or {}).get("contacts")
        if record is None:
            raise InvalidData(
                f"rollout {rollout.index} has no contact record (info['contacts']): its grasp backend "
                "does not report contact points (see prefgrasp_scene.contacts)"
            )
        return self.add(object_spec, GraspContacts.from_json(record), rollout=rollout.index)

    # -- files -----------------------------------------------------------------------------------------------------
    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``<path>.json`` and ``<path>.npz`` (any suffix of ``path`` is replaced); returns both paths."""
        path = Path(path)
        jpath, npath = path.with_suffix(".json"), path.with_suffix(".npz")
        meta = {
            "format": FORMAT,
            "version": VERSION,
            "grasp_type": self.grasp_type,
            "radius": self.radius,
            "density": self.density,
            "seed": self.seed,
            "entries": [
                {
                    "object": e.object,
                    "rollout": e.rollout,
                    "links": list(e.contacts.links),
                    "n_part": int(len(e.part_points)),
                }
                for e in self.entries
            ],
        }
        cat = lambda arrs, shape: np.concatenate(arrs) if arrs else np.zeros(shape)  # noqa: E731
        arrays = {
            "contact_points": cat([e.contacts.points for e in self.entries], (0, 3)),
            "contact_normals": cat([e.contacts.normals for e in self.entries], (0, 3)),
            "part_points": cat([e.part_points for e in self.entries], (0, 3)),
            "part_normals": cat([e.part_normals for e in self.entries], (0, 3)),
            "part_contact": cat([e.part_contact for e in self.entries], (0,)).astype(np.int64),
        }
        path.parent.mkdir(parents=True, exist_ok=True)
        jpath.write_text(json.dumps(meta, indent=1) + "\n")
        with open(npath, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return jpath, npath

    @classmethod
    def load(cls, path: str | Path) -> ContactDatabase:
        path = Path(path)
        jpath, npath = path.with_suffix(".json"), path.with_suffix(".npz")
        try:
            meta = json.loads(jpath.read_text())
            with np.load(npath, allow_pickle=False) as z:
                arrays = {k: np.asarray(z[k]) for k in z.files}
        except FileNotFoundError as exc:
            raise InvalidData(f"contact database {path} is incomplete: {exc.filename} does not exist") from None
        except (ValueError, json.JSONDecodeError) as exc:
            raise InvalidData(f"contact database {path} cannot be read: {exc}") from None
        if meta.get("format") != FORMAT or meta.get("version") != VERSION:
            raise InvalidData(f"{jpath} is not a version-{VERSION} {FORMAT} file")
        try:
            db = cls(meta["grasp_type"], radius=meta["radius"], density=meta["density"], seed=meta["seed"])
            db._restore(meta["entries"], arrays, str(path))
        except (KeyError, TypeError) as exc:
            raise InvalidData(f"contact database {jpath} is malformed ({type(exc).__name__}: {exc})") from None
        return db

    def _restore(self, entries: list[Mapping[str, Any]], arrays: Mapping[str, np.ndarray], where: str) -> None:
        need = ("contact_points", "contact_normals", "part_points", "part_normals", "part_contact")
        missing = [k for k in need if k not in arrays]
        if missing:
            raise InvalidData(f"contact database {where} lacks arrays {missing}")
        n_c = sum(len(e["links"]) for e in entries)
        n_p = sum(int(e["n_part"]) for e in entries)
        if (
            len(arrays["contact_points"]) != n_c
            or len(arrays["contact_normals"]) != n_c
            or len(arrays["part_points"]) != n_p
            or len(arrays["part_normals"]) != n_p
            or len(arrays["part_contact"]) != n_p
        ):
            raise InvalidData(
                f"contact database {where}: array lengths do not match the entries' counts "
                f"({n_c} contacts, {n_p} part points)"
            )
        for k in need[:4]:
            if not np.all(np.isfinite(arrays[k])):
                raise InvalidData(f"contact database {where}: {k} contains NaN or inf")
        c = p = 0
        for e in entries:
            nc, nparts = len(e["links"]), int(e["n_part"])
            contacts = GraspContacts(
                tuple(e["links"]), arrays["contact_points"][c : c + nc], arrays["contact_normals"][c : c + nc]
            )
            owner = arrays["part_contact"][p : p + nparts].astype(np.int64)
            if owner.size and (owner.min() < 0 or owner.max() >= nc):
                raise InvalidData(f"contact database {where}: part_contact of {e['object']!r} indexes no contact")
            self.entries.append(
                ContactEntry(
                    e["object"],
                    contacts,
                    arrays["part_points"][p : p + nparts].copy(),
                    arrays["part_normals"][p : p + nparts].copy(),
                    owner,
                    e.get("rollout"),
                )
            )
            c, p = c + nc, p + nparts


def databases_from_rollouts(
    rollouts: Iterable, object_for: Callable[[Any], Any], *, grasp_types: Iterable[str] = GRASP_TYPES, **db_kw
) -> dict[str, ContactDatabase]:
    """{grasp type: database} from rollouts (option k = ``GRASP_TYPES[k]``); failed ones add nothing.

    ``object_for(context)`` returns the ObjectSpec a rollout's global context presents."""
    dbs = {t: ContactDatabase(t, **db_kw) for t in grasp_types}
    for r in rollouts:
        gtype = GRASP_TYPES[r.option]
        if gtype in dbs:
            dbs[gtype].add_from_rollout(r, object_for(r.context))
    return dbs


def seed_from_demonstrations(task, **db_kw) -> dict[str, ContactDatabase]:
    """Execute the task's demonstrations (§4.2.2: 12 per grasp type) and collect the successful ones' contacts.

    ``task`` is a grasping task: options named like :data:`~.grasp.GRASP_TYPES`, ``demonstrations(k)``,
    ``execute(...)`` and ``object_for(context)``. Rollouts are numbered 0, 1, ... over all types in order."""
    if tuple(task.option_names) != GRASP_TYPES:
        raise InvalidData(f"task {task.name!r} has options {task.option_names}, not the grasp types {GRASP_TYPES}")
    rollouts, index = [], 0
    for k in range(len(GRASP_TYPES)):
        for ctx, local, omega in task.demonstrations(k):
            rollouts.append(task.execute(index, ctx, local, k, omega, phase="init"))
            index += 1
    return databases_from_rollouts(rollouts, task.object_for, **db_kw)


def save_databases(directory: str | Path, dbs: Mapping[str, ContactDatabase]) -> list[Path]:
    """Write each database as ``contacts_<grasp type>.json`` / ``.npz`` in ``directory``."""
    out = []
    for gtype, db in dbs.items():
        out += list(db.save(Path(directory) / f"contacts_{gtype}"))
    return out


def load_databases(directory: str | Path) -> dict[str, ContactDatabase]:
    """The databases :func:`save_databases` wrote (every ``contacts_<type>.json`` there)."""
    directory = Path(directory)
    dbs = {}
    for jpath in sorted(directory.glob("contacts_*.json")):
        db = ContactDatabase.load(jpath)
        dbs[db.grasp_type] = db
    if not dbs:
        raise InvalidData(f"no contact databases (contacts_<grasp type>.json) in {directory}")
    return dbs
