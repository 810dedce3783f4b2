"""Objects by config: a library name, a mesh file, a URDF file, or a directory of them with a manifest.

An entry of ``task.objects`` (or of a set's ``objects.toml``) is a library name or a table::

    { name = "mug", mesh = "meshes/mug.obj", grasp_type = "power", mass = 0.3 }          # OBJ, STL, PLY, OFF, GLB
    { name = "can", urdf = "can.urdf", grasp_type = ["power", "medium_wrap"] }           # its collision geometry
    # optional: friction = 1.0, scale = 1.0, up = "z" | "y", rest = "upright" | "stable",
    #           collision = "decompose" | "hull"

Paths are relative to the config file (a set's to its directory). The file's geometry becomes an object frame as
the built-in objects have it (origin at the centre of its base, +z up): scaled by ``scale``, turned so that its
``up`` axis points up (``"y"``: a Y-up export), or with ``rest = "stable"`` onto the face it most likely rests on,
and moved onto the table. Its collision pieces are convex: the mesh itself if convex, else its CoACD decomposition,
or its convex hull with ``collision = "hull"`` (:mod:`.decomposition`).

Units and sanity are checked when the config is validated, each refused with what to do: a NaN or infinite vertex
and a zero-volume (flat) mesh are named as such, before anything repairs the mesh (it is read with
``process=False``); a mesh that is not watertight is refused unless ``collision = "hull"``; an object over
:data:`MAX_EXTENT` across looks like millimetres; a mass outside [:data:`MIN_MASS`, :data:`MAX_MASS`] kg is refused
(in the config model); a URDF without ``<collision>`` geometry is refused; an up axis on which the object would
topple is a warning (:class:`ObjectWarning`).
"""

from __future__ import annotations

import tomllib
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from prefgrasp_core.component_spec import format_validation_error
from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import ConfigError, InvalidData

from .decomposition import convex_pieces
from .objects import DEFAULT_FRICTION, ObjectLibrary, ObjectSpec, default_library, validate_mesh
from .shapes import Shape, matrix_to_quat, quat_to_matrix

__all__ = [
    "ObjectEntry",
    "ObjectSet",
    "ObjectWarning",
    "MANIFEST",
    "MAX_EXTENT",
    "MIN_EXTENT",
    "MIN_MASS",
    "MAX_MASS",
    "build_object",
    "check_entry",
    "configured_library",
    "check_object_names",
    "ConfiguredObjects",
]

MANIFEST = "objects.toml"
MAX_EXTENT = 0.5  # m: larger than any object the hand (palm ~9 cm) can hold
MIN_EXTENT = 0.005  # m: smaller than the finger tips
MIN_MASS, MAX_MASS = 0.001, 20.0  # kg
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")
GraspTypeName = Literal["pinch", "power", "medium_wrap"]
_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # +90 deg about x: +y -> +z


class ObjectWarning(UserWarning):
    """An object that loads but probably not as meant (e.g. its up axis lets it topple)."""


class ObjectEntry(StrictModel):
    """One object of ``task.objects``: a library name (a plain string is ``{name = ...}``), or a mesh or URDF file."""

    name: str = Field(min_length=1, description="the object's name (its results are reported under it)")
    mesh: str | None = Field(None, description="mesh file (OBJ, STL, PLY, OFF, GLB), relative to the config file")
    urdf: str | None = Field(None, description="URDF file whose link's <collision> geometry is the object")
    grasp_type: GraspTypeName | list[GraspTypeName] | None = Field(
        None, description="grasp type(s) that count as correct; the first is the one it is demonstrated with"
    )
    mass: float | None = Field(None, description="kg (a URDF's <inertial> mass if not given)")
    friction: float = Field(DEFAULT_FRICTION, gt=0, description="friction coefficient with the hand and the table")
    scale: float = Field(1.0, gt=0, description="factor from the file's units to metres (millimetres: 0.001)")
    up: Literal["z", "y"] = Field("z", description='the file\'s up axis ("y": a Y-up export, turned to +z)')
    rest: Literal["upright", "stable"] = Field(
        "upright", description='"upright": stands on its up axis; "stable": on the face it most likely rests on'
    )
    collision: Literal["decompose", "hull"] = Field(
        "decompose", description='non-convex meshes: "decompose" (CoACD convex pieces) or "hull" (the convex hull)'
    )

    @model_validator(mode="before")
    @classmethod
    def _library_name(cls, data):
        return {"name": data} if isinstance(data, str) else data

    @property
    def is_library(self) -> bool:
        return self.mesh is None and self.urdf is None

    @property
    def grasp_types(self) -> tuple[str, ...]:
        gt = self.grasp_type
        return () if gt is None else (gt,) if isinstance(gt, str) else tuple(gt)

    @property
    def path(self) -> Path:
        return Path(self.mesh or self.urdf or "")

    @field_validator("mesh", "urdf")
    @classmethod
    def _resolve(cls, v, info: ValidationInfo):
        if v is None:
            return v
        path = Path(v).expanduser()
        if not path.is_absolute():
            base = (info.context or {}).get("config_dir")
            path = (Path(base) if base else Path.cwd()) / path
        if not path.is_file():
            raise ValueError(f"{v!r}: no such file ({path}); paths are relative to the config file")
        if info.field_name == "mesh" and path.suffix.lower() not in MESH_SUFFIXES:
            raise ValueError(f"{v!r}: not a mesh file trimesh reads for collision ({', '.join(MESH_SUFFIXES)})")
        return str(path.resolve())

    @field_validator("grasp_type")
    @classmethod
    def _distinct(cls, v):
        if isinstance(v, list) and (not v or len(set(v)) != len(v)):
            raise ValueError(f"give one grasp type or a list of distinct ones, got {v}")
        return v

    @field_validator("mass")
    @classmethod
    def _kilograms(cls, v):
        if v is not None:
            _check_mass(v)
        return v

    @model_validator(mode="after")
    def _complete(self):
        if self.mesh is not None and self.urdf is not None:
            raise ValueError(f"object {self.name!r}: give mesh = ... or urdf = ..., not both")
        if self.is_library:
            given = sorted(k for k in self.model_fields_set if k != "name")
            if given:
                raise ValueError(
                    f'object {self.name!r}: {", ".join(given)} given without mesh = "path" or urdf = "path"; '
                    "a library object is named alone (its name as a string)"
                )
            return self
        if not self.grasp_types:
            raise ValueError(f'object {self.name!r}: give its grasp_type ("pinch", "power", "medium_wrap" or a list)')
        if self.mesh is not None and self.mass is None:
            raise ValueError(f"object {self.name!r}: give its mass in kg")
        check_entry(self)
        return self

    @model_serializer(mode="wrap")
    def _compact(self, handler):
        if self.is_library:
            return self.name
        return {k: v for k, v in handler(self).items() if v is not None}


def _check_mass(mass: float) -> None:
    if not (MIN_MASS <= mass <= MAX_MASS):
        raise ValueError(
            f"mass = {mass!r}: mass is in kg and must lie in [{MIN_MASS}, {MAX_MASS}]"
            + (f" (grams? then mass = {mass / 1000:g})" if MIN_MASS <= mass / 1000 <= MAX_MASS else "")
        )


class ObjectSet(BaseModel):
    """A directory of object files with a manifest ``objects.toml``: one table per object (``[mug]``: the table's
    key is the name), the keys of :class:`ObjectEntry`, paths relative to the directory."""

    model_config = {"extra": "forbid", "frozen": True}

    path: str
    objects: list[ObjectEntry]

    @model_validator(mode="before")
    @classmethod
    def _read_manifest(cls, data, info: ValidationInfo):
        if not isinstance(data, str):
            return data
        path = Path(data).expanduser()
        if not path.is_absolute():
            base = (info.context or {}).get("config_dir")
            path = (Path(base) if base else Path.cwd()) / path
        manifest = path / MANIFEST
        if not manifest.is_file():
            raise ValueError(f"{data!r}: {manifest} does not exist; an object set is a directory with {MANIFEST}")
        try:
            tables = tomllib.loads(manifest.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{manifest} is not valid TOML: {exc}") from None
        if not tables:
            raise ValueError(f"object set {data!r} is empty: {manifest} has no object table ([name] ...)")
        entries = []
        for name, table in tables.items():
            if not isinstance(table, dict):
                raise ValueError(f"{manifest}: {name!r} must be a table [{name}] of the object's keys")
            try:
                entries.append(
                    ObjectEntry.model_validate({"name": name, **table}, context={"config_dir": str(path.resolve())})
                )
            except ValidationError as exc:
                lines = format_validation_error(exc, {"name": name, **table}, prefix=f"[{name}]")
                raise ValueError(f"{manifest}:\n" + "\n".join(lines)) from None
        library = [e.name for e in entries if e.is_library]
        if library:
            raise ValueError(f"{manifest}: {library} have no mesh or urdf; a set's objects are files")
        return {"path": str(path.resolve()), "objects": entries}

    @model_serializer(mode="plain")
    def _as_path(self):
        return self.path


# -- loading and checking ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Part:
    """One collision element in the object frame: a primitive Shape, or a trimesh still to be made convex."""

    shape: Shape | None = None
    mesh: Any = None


def _label(entry: ObjectEntry, path: Path | None = None) -> str:
    return f"object {entry.name!r} ({(path or entry.path).name})"


def _read_mesh(path: Path, what: str):
    """The file's mesh, checked before trimesh changes anything (``process=False``): finite vertices, not flat;
    then processed (duplicate vertices merged, which the watertightness test needs)."""
    import trimesh

    try:
        raw = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds; the user needs the file and the reason
        raise InvalidData(f"{what}: trimesh cannot read {path.name}: {exc}") from None
    verts = np.asarray(getattr(raw, "vertices", np.zeros((0, 3))), float)
    faces = np.asarray(getattr(raw, "faces", np.zeros((0, 3))), np.int64)
    if len(faces) == 0 or len(verts) < 4:
        raise InvalidData(f"{what}: the mesh is empty ({len(verts)} vertices, {len(faces)} faces)")
    bad = ~np.all(np.isfinite(verts), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidData(
            f"{what}: {int(bad.sum())} of its {len(verts)} vertices are NaN or infinite (the first: vertex {i} = "
            f"{verts[i].tolist()}); fix the export"
        )
    centred = verts[np.unique(faces)] - verts[np.unique(faces)].mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[0] == 0 or sv[-1] <= 1e-9 * sv[0]:
        raise InvalidData(
            f"{what}: the mesh has zero volume (all its vertices lie in a plane or on a line: a flat mesh, not a "
            "solid); export the closed solid"
        )
    return trimesh.Trimesh(verts, faces, process=True)


def _closed(mesh, what: str, collision: str):
    """``mesh`` if it is a closed solid; its convex hull if not and ``collision = "hull"``; else InvalidData."""
    if not mesh.is_watertight:
        if collision == "hull":
            return mesh.convex_hull
        import trimesh

        open_edges = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        raise InvalidData(
            f"{what}: the mesh is not watertight ({open_edges} open edges: holes or unstitched seams): a collision "
            'body needs a closed surface. Repair it (e.g. trimesh.repair.fill_holes), or set collision = "hull" to '
            "collide with its convex hull"
        )
    if mesh.volume < 0:  # closed but inside-out: the winding is a convention of the file, not a shape
        mesh.invert()
    if not mesh.volume > 1e-6 * float(np.max(mesh.extents)) ** 3:
        raise InvalidData(
            f"{what}: the mesh has zero volume ({mesh.volume:.3g} for extents {np.round(mesh.extents, 4).tolist()}: "
            "collapsed, or faces that cancel out); export the closed solid"
        )
    return mesh


def _rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx  # URDF: fixed axes x, y, z


def _floats(text: str | None, n: int, default: float, what: str) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    try:
        vals = np.array([float(x) for x in text.split()])
    except ValueError:
        raise InvalidData(f"{what}: {text!r} is not {n} numbers") from None
    if vals.shape != (n,) or not np.all(np.isfinite(vals)):
        raise InvalidData(f"{what}: {text!r} is not {n} finite numbers")
    return vals


def _urdf_parts(entry: ObjectEntry) -> tuple[list[tuple[np.ndarray, np.ndarray, Any]], float | None]:
    """The URDF's collision elements as (R, t, primitive Shape in its own frame or trimesh) in the link frame,
    and the link's ``<inertial>`` mass (None if absent). Scale not yet applied."""
    path, what = entry.path, _label(entry)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InvalidData(f"{what}: not valid XML: {exc}") from None
    links = [link for link in root.iter("link") if link.find("collision") is not None]
    if not links:
        raise InvalidData(
            f"{what}: the URDF has no <collision> geometry (only <visual> or nothing): the simulators would have "
            "nothing to collide with. Add <collision> elements to its link (often a copy of its <visual> geometry)"
        )
    if len(links) > 1:
        raise InvalidData(
            f"{what}: {len(links)} links have collision geometry; an object is one rigid link. Merge them into one "
            "link (or give the mesh of the whole object with mesh = ...)"
        )
    link = links[0]
    parts: list[tuple[np.ndarray, np.ndarray, Any]] = []
    for i, col in enumerate(link.findall("collision")):
        where = f"{what}: <collision> {i + 1} of link {link.get('name')!r}"
        origin = col.find("origin")
        t = _floats(origin.get("xyz") if origin is not None else None, 3, 0.0, f"{where} origin xyz")
        R = _rpy_matrix(_floats(origin.get("rpy") if origin is not None else None, 3, 0.0, f"{where} origin rpy"))
        geom = col.find("geometry")
        kinds = list(geom) if geom is not None else []
        if len(kinds) != 1:
            raise InvalidData(f"{where}: needs one <geometry> element (box, cylinder, sphere or mesh)")
        g = kinds[0]
        try:
            if g.tag == "box":
                parts.append((R, t, Shape("box", tuple(_floats(g.get("size"), 3, 0.0, f"{where} box size") / 2))))
            elif g.tag == "cylinder":
                parts.append(
                    (R, t, Shape("cylinder", (float(g.get("radius", "nan")), float(g.get("length", "nan")) / 2)))
                )
            elif g.tag == "sphere":
                parts.append((R, t, Shape("sphere", (float(g.get("radius", "nan")),))))
            elif g.tag == "mesh":
                fname = (g.get("filename") or "").removeprefix("file://")
                if not fname or fname.startswith("package://"):
                    raise InvalidData(f"{where}: mesh filename {fname!r} must be a path relative to the URDF file")
                mpath = (path.parent / fname).resolve()
                if not mpath.is_file():
                    raise InvalidData(f"{where}: mesh file {fname!r} does not exist ({mpath})")
                s = _floats(g.get("scale"), 3, 1.0, f"{where} mesh scale")
                mesh = _read_mesh(mpath, f"{_label(entry, mpath)} in {path.name}")
                mesh.apply_transform(np.diag([*s, 1.0]))
                parts.append((R, t, mesh))
            else:
                raise InvalidData(f"{where}: unsupported geometry <{g.tag}> (use box, cylinder, sphere or mesh)")
        except (TypeError, ValueError) as exc:
            if isinstance(exc, InvalidData):
                raise
            raise InvalidData(f"{where}: bad <{g.tag}> attributes: {exc}") from None
    inertial = link.find("inertial/mass")
    mass = float(inertial.get("value", "nan")) if inertial is not None else None
    return parts, mass


def _stable_rotation(mesh) -> np.ndarray:
    """Rotation onto the resting pose trimesh finds most probable (quasi-static drop from random orientations)."""
    transforms, probs = mesh.convex_hull.compute_stable_poses(n_samples=1, threshold=0.0)
    if len(transforms) == 0:
        return np.eye(3)
    return np.asarray(transforms[int(np.argmax(probs))], float)[:3, :3]


def _topples(hull) -> bool:
    """Standing as given (+z up, base at the lowest point), its centre of mass is not over the support polygon (the
    hull's vertices within 1 mm of the base) with a 1 mm margin: it would fall over."""
    from scipy.spatial import ConvexHull, QhullError

    v = np.asarray(hull.vertices)
    base = v[v[:, 2] <= v[:, 2].min() + 1e-3][:, :2]
    if len(base) < 3:
        return True
    try:
        support = ConvexHull(base)
    except QhullError:  # collinear: it stands on an edge
        return True
    com = np.asarray(hull.center_mass)[:2]
    return bool(np.any(support.equations[:, :2] @ com + support.equations[:, 2] > -1e-3))


@dataclass(frozen=True)
class _Prepared:
    parts: tuple[_Part, ...]
    mass: float


def _prepare(entry: ObjectEntry) -> _Prepared:
    """The entry's collision elements in the object frame, every check done (not yet made convex)."""
    what = _label(entry)
    if entry.urdf is not None:
        raw, inertial_mass = _urdf_parts(entry)
        mass = entry.mass if entry.mass is not None else inertial_mass
        if mass is None:
            raise InvalidData(f"{what}: give its mass in kg (the URDF's link has no <inertial> mass)")
        try:
            _check_mass(mass)
        except ValueError as exc:
            raise InvalidData(f"{what}: the URDF's <inertial> {exc}; or give mass = ... in the config") from None
        raw = [(R, t, p if isinstance(p, Shape) else _closed(p, what, entry.collision)) for R, t, p in raw]
    else:
        mesh = _closed(_read_mesh(entry.path, what), what, entry.collision)
        raw, mass = [(np.eye(3), np.zeros(3), mesh)], float(entry.mass)  # type: ignore[arg-type]
    s = entry.scale
    R_up = _Y_UP if entry.up == "y" else np.eye(3)
    placed = [(R_up @ R, R_up @ (s * t), _scaled(p, s)) for R, t, p in raw]
    union = _union(placed)
    if entry.rest == "stable":
        R_rest = _stable_rotation(union)
        placed = [(R_rest @ R, R_rest @ t, p) for R, t, p in placed]
        union = _union(placed)
    ext = np.asarray(union.extents, float)
    _check_extents(entry, ext)
    lo, hi = union.bounds
    shift = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    placed = [(R, t + shift, p) for R, t, p in placed]
    if entry.rest == "upright":
        hull = _union(placed).convex_hull
        if _topples(hull):
            other = "y" if entry.up == "z" else "z"
            warnings.warn(
                f"{what}: standing with up = {entry.up!r} it would fall over (its centre of mass is not over the "
                f"face it stands on). If the file is a {other.upper()}-up export set up = {other!r}; or set "
                'rest = "stable" to place it as it rests',
                ObjectWarning,
                stacklevel=2,
            )
    parts = []
    for R, t, p in placed:
        if isinstance(p, Shape):
            q = matrix_to_quat(R @ quat_to_matrix(p.quat))
            parts.append(_Part(shape=replace(p, pos=tuple(R @ np.asarray(p.pos) + t), quat=tuple(q))))
        else:
            m = p.copy()
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, t
            m.apply_transform(T)
            parts.append(_Part(mesh=m))
    return _Prepared(tuple(parts), float(mass))


def _scaled(p, s: float):
    if isinstance(p, Shape):
        return replace(p, size=tuple(s * np.asarray(p.size)), pos=tuple(s * np.asarray(p.pos)))
    m = p.copy()
    m.apply_scale(s)
    return m


def _union(placed):
    import trimesh

    meshes = []
    for R, t, p in placed:
        m = p.to_trimesh() if isinstance(p, Shape) else p.copy()
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        m.apply_transform(T)
        meshes.append(m)
    return trimesh.util.concatenate(meshes)


def _check_extents(entry: ObjectEntry, ext: np.ndarray) -> None:
    what, size = _label(entry), float(ext.max())
    shown = f"{size:.4g} m across (extents {np.round(ext, 4).tolist()} m with scale = {entry.scale:g})"
    if size > MAX_EXTENT:
        units = [
            (unit, entry.scale * factor)
            for factor, unit in ((0.001, "millimetres"), (0.01, "centimetres"))
            if MIN_EXTENT <= size * factor <= MAX_EXTENT
        ]
        if not units:
            raise InvalidData(f"{what} is {shown}: objects are at most {MAX_EXTENT} m across; set scale")
        hint = f"that looks like {units[0][0]}: set scale = {units[0][1]:g}"
        if len(units) > 1:
            hint += f" (or, if in {units[1][0]}, scale = {units[1][1]:g})"
        raise InvalidData(f"{what} is {shown}: {hint}")
    if size < MIN_EXTENT:
        raise InvalidData(f"{what} is {shown}: smaller than the finger tips ({MIN_EXTENT} m); check scale")


def _key(entry: ObjectEntry) -> str:
    """Cache key: the entry and the file's modification time (an edited file is read again)."""
    return entry.model_dump_json() + str(entry.path.stat().st_mtime_ns)


_PREPARED: dict[str, _Prepared] = {}  # per process: validation and the task's construction read a file once


def _prepared_for(entry: ObjectEntry) -> _Prepared:
    key = _key(entry)
    if key not in _PREPARED:
        _PREPARED[key] = _prepare(entry)
    return _PREPARED[key]


def check_entry(entry: ObjectEntry) -> None:
    """Read and check the entry's file(s) (see the module docstring); raises InvalidData with what to do."""
    _prepared_for(entry)


def build_object(entry: ObjectEntry) -> ObjectSpec:
    """The object of a mesh or URDF entry: convex pieces (decomposed or hull), mass, friction, grasp types."""
    prep = _prepared_for(entry)
    shapes: list[Shape] = []
    for part in prep.parts:
        if part.shape is not None:
            shapes.append(part.shape)
            continue
        for piece in convex_pieces(part.mesh, entry.collision):
            validate_mesh(piece, entry.name, convex=True)
            shapes.append(
                Shape("mesh", (), vertices=np.asarray(piece.vertices, float), faces=np.asarray(piece.faces, np.int64))
            )
    types = entry.grasp_types
    return ObjectSpec(
        entry.name,
        types[0],
        tuple(shapes),
        prep.mass,
        entry.friction,
        category="urdf" if entry.urdf is not None else "mesh",
        source="user",
        also_correct=types[1:],
    )


@dataclass(frozen=True)
class ConfiguredObjects:
    """The library (built-in objects plus the configured files' objects), the names presented while learning and
    the names used only for evaluation."""

    library: ObjectLibrary
    presented: list[str]
    evaluation_only: list[str]


def _listed(objects, object_sets, evaluation_objects) -> list[tuple[str, ObjectEntry, str]]:
    """Every entry with where it was given and its group ("presented" or "evaluation_only")."""
    out = [(f"task.objects[{i}]", e, "presented") for i, e in enumerate(objects)]
    out += [(f"{Path(s.path).name}/{MANIFEST} [{e.name}]", e, "presented") for s in object_sets for e in s.objects]
    out += [(f"task.evaluation_objects[{i}]", e, "evaluation_only") for i, e in enumerate(evaluation_objects)]
    return out


def check_object_names(
    objects: Iterable[ObjectEntry],
    object_sets: Iterable[ObjectSet] = (),
    evaluation_objects: Iterable[ObjectEntry] = (),
) -> None:
    """ConfigError if a name is given twice (in the entries, the sets and the evaluation objects), naming both."""
    seen: dict[str, str] = {}
    for where, entry, _ in _listed(list(objects), list(object_sets), list(evaluation_objects)):
        if entry.name in seen:
            raise ConfigError(f"object name {entry.name!r} is given twice: in {seen[entry.name]} and in {where}")
        seen[entry.name] = where


def configured_library(
    objects: Iterable[ObjectEntry | str],
    object_sets: Iterable[ObjectSet] = (),
    evaluation_objects: Iterable[ObjectEntry | str] = (),
    *,
    include_extras: bool = True,
    base: ObjectLibrary | None = None,
) -> ConfiguredObjects:
    """The objects a task presents: library names looked up, files loaded (decompositions cached), names checked
    unique across the library, the entries and the sets (ConfigError naming both places)."""
    entries = [ObjectEntry.model_validate(e) if isinstance(e, str) else e for e in objects]
    evaluation = [ObjectEntry.model_validate(e) if isinstance(e, str) else e for e in evaluation_objects]
    sets = list(object_sets)
    check_object_names(entries, sets, evaluation)
    library = (base if base is not None else default_library(include_extras)).copy()
    groups: dict[str, list[str]] = {"presented": [], "evaluation_only": []}
    for where, entry, group in _listed(entries, sets, evaluation):
        if entry.is_library:
            library.get(entry.name)  # unknown: ConfigError with the nearest names
        else:
            if entry.name in library:
                raise ConfigError(
                    f"object name {entry.name!r} ({where}) is a built-in object's name; name yours differently"
                )
            library.add(build_object(entry))
        groups[group].append(entry.name)
    if not groups["presented"]:
        raise ConfigError("no object is presented: task.objects and task.object_sets are both empty")
    return ConfiguredObjects(library, groups["presented"], groups["evaluation_only"])
