"""The object library: objects generated with trimesh, plus ``pybullet_data`` meshes where that package is installed.

Every object is a rigid body in its own frame: origin at the centre of its base, +z up, so that placing the frame on
the table top puts the object on the table. Collision geometry is a list of *convex* pieces (:class:`Shape`):
primitives where the object is one (box, cylinder, sphere), otherwise convex meshes made by construction (a revolved
profile is a stack of frustums, a mug wall a ring of boxes, a bowl a grid of convex shell sectors, a superquadric the
convex hull of its surface samples). Convex pieces collide the same way in MuJoCo, PyBullet and SAPIEN (all three
treat a dynamic mesh by its convex hull), so no backend has to decompose anything. ``pybullet_data`` collision meshes
(V-HACD output) are split into their connected components and each replaced by its convex hull. Objects from a
user's mesh or URDF files (``task.objects`` tables, object sets) are made in :mod:`.object_specs`; a non-convex mesh
among them is decomposed by CoACD (:mod:`.decomposition`).

Mass is distributed over the pieces in proportion to their volume (uniform density). Friction is the coefficient of
the object's contacts with the hand and the table (see :mod:`.hand`). Defaults: friction 1.0 for every generated
object (rubber-like fingertips on dry plastic/cardboard); masses are listed per object below.

Known objects (thesis §4.2.2: two per grasp type, used for the demonstrations) and familiar ones (§4.2.2, "similar in
shape"): see :func:`default_library`.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from prefgrasp_core.errors import ConfigError, InvalidData

from .grasp import GRASP_TYPES
from .shapes import Shape, quat_from_axis_angle

__all__ = [
    "ObjectSpec",
    "ObjectLibrary",
    "default_library",
    "validate_mesh",
    "object_from_mesh",
    "cylinder",
    "box",
    "sphere",
    "revolved",
    "mug",
    "bowl",
    "superquadric",
    "pybullet_data_objects",
    "Table",
]

DEFAULT_FRICTION = 1.0


def _check_mass_friction(name: str, mass: float, friction: float) -> None:
    if not (np.isfinite(mass) and mass > 0):
        raise InvalidData(f"object {name!r}: mass must be a positive finite number of kg, got {mass!r}")
    if not (np.isfinite(friction) and friction > 0):
        raise InvalidData(f"object {name!r}: friction must be a positive finite coefficient, got {friction!r}")


def validate_mesh(mesh, name: str, *, convex: bool = False) -> None:
    """Refuse a mesh that cannot be a rigid collision body.

    Raises InvalidData for: no faces, non-finite vertices, not watertight (holes), (near) zero or negative volume
    (degenerate or inside-out), and, with ``convex=True``, a non-convex mesh.
    """
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))))
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), float)
    if faces.size == 0 or verts.shape[0] < 4:
        raise InvalidData(f"mesh of object {name!r} is empty ({verts.shape[0]} vertices, {len(faces)} faces)")
    if not np.all(np.isfinite(verts)):
        raise InvalidData(f"mesh of object {name!r} has non-finite vertices")
    if not mesh.is_watertight:
        raise InvalidData(
            f"mesh of object {name!r} is not watertight (it has holes or open edges): a collision "
            "body needs a closed surface; repair it (e.g. trimesh.repair.fill_holes) or pass its "
            "convex hull"
        )
    volume = float(mesh.volume)
    extent = float(np.max(mesh.extents))
    if not np.isfinite(volume) or volume <= 1e-6 * max(extent, 1e-9) ** 3:
        raise InvalidData(
            f"mesh of object {name!r} is degenerate: volume {volume:.3g} m^3 for extents "
            f"{np.round(mesh.extents, 4).tolist()} (flat, collapsed or inside-out)"
        )
    if convex and not mesh.is_convex:
        raise InvalidData(
            f"mesh piece of object {name!r} is not convex: collision pieces must be convex; "
            "split it into convex pieces or use its convex hull"
        )


def _mesh_shape(mesh) -> Shape:
    return Shape("mesh", (), vertices=np.asarray(mesh.vertices, float), faces=np.asarray(mesh.faces, np.int64))


@dataclass(frozen=True)
class ObjectSpec:
    """One graspable object.

    ``shapes``: convex collision pieces in the object frame; ``mass`` (kg) > 0; ``friction`` > 0;
    ``grasp_type``: the grasp type it is meant for (one of :data:`~.grasp.GRASP_TYPES`; its demonstrations use it);
    ``also_correct``: further grasp types that count as correct for it (see :attr:`grasp_types`); ``known``: one of
    the six objects the demonstrations use; ``category``: cylinder, bottle, mug, bowl, box, book, sphere,
    superquadric, mesh, urdf.
    """

    name: str
    grasp_type: str
    shapes: tuple[Shape, ...]
    mass: float
    friction: float = DEFAULT_FRICTION
    category: str = "mesh"
    known: bool = False
    source: str = "generated"
    also_correct: tuple[str, ...] = ()
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        if not self.name or not isinstance(self.name, str):
            raise InvalidData(f"object name must be a non-empty string, got {self.name!r}")
        if self.grasp_type not in GRASP_TYPES:
            raise InvalidData(f"object {self.name!r}: grasp type {self.grasp_type!r} is not one of {GRASP_TYPES}")
        for extra in self.also_correct:
            if extra not in GRASP_TYPES or extra == self.grasp_type or self.also_correct.count(extra) > 1:
                raise InvalidData(
                    f"object {self.name!r}: also_correct {list(self.also_correct)} must be distinct grasp types of "
                    f"{GRASP_TYPES} other than its grasp type {self.grasp_type!r}"
                )
        if not self.shapes:
            raise InvalidData(f"object {self.name!r} has no collision shapes")
        _check_mass_friction(self.name, self.mass, self.friction)

    @property
    def grasp_types(self) -> tuple[str, ...]:
        """Every grasp type that counts as correct for the object: ``grasp_type`` first, then ``also_correct``."""
        return (self.grasp_type, *self.also_correct)

    def mesh(self):
        """All pieces as one trimesh (a point-cloud source; pieces may overlap, so it is not a boolean union)."""
        if "mesh" not in self._cache:
            import trimesh

            self._cache["mesh"] = trimesh.util.concatenate([s.to_trimesh() for s in self.shapes])
        return self._cache["mesh"]

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds in the object frame."""
        return np.asarray(self.mesh().bounds, float)

    @property
    def extents(self) -> np.ndarray:
        """(3,) size of the bounding box (m)."""
        b = self.bounds
        return b[1] - b[0]

    @property
    def height(self) -> float:
        return float(self.bounds[1, 2])

    def piece_masses(self) -> np.ndarray:
        """(n_pieces,) masses proportional to piece volumes, summing to ``mass``."""
        vol = np.array([s.volume() for s in self.shapes])
        return self.mass * vol / vol.sum()

    def sample_surface(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) points and (n, 3) outward normals sampled uniformly (by area) from the pieces' surfaces."""
        mesh = self.mesh()
        areas = mesh.area_faces
        idx = rng.choice(len(areas), size=n, p=areas / areas.sum())
        tri = mesh.triangles[idx]
        u, v = rng.uniform(size=(2, n))
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        pts = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
        return pts, mesh.face_normals[idx]

    def _piece_planes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per piece the half-spaces ``n . x <= c`` ((f, 3) unit normals, (f,) offsets) of its trimesh."""
        if "planes" not in self._cache:
            planes = []
            for s in self.shapes:
                m = s.to_trimesh()
                normals = np.asarray(m.face_normals, float)
                planes.append((normals, np.einsum("ij,ij->i", normals, m.triangles[:, 0])))
            self._cache["planes"] = planes
        return self._cache["planes"]

    def sample_outer_surface(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) points and (n, 3) outward normals, uniform by area on the object's *outer* surface.

        Pieces may touch or overlap (the frustums of a revolved profile share their caps), so a sample of a piece's
        face counts only if it is not covered by another piece: moved 0.1 mm along its normal, it must not lie
        strictly inside any other piece. A point cloud for matching (Algorithm 2) then has no interior points."""
        if n < 1:
            raise InvalidData(f"need at least one surface sample, got n = {n}")
        pieces = [s.to_trimesh() for s in self.shapes]
        planes = self._piece_planes()
        areas = np.concatenate([m.area_faces for m in pieces])
        owner = np.concatenate([np.full(len(m.faces), i) for i, m in enumerate(pieces)])
        tris = np.concatenate([m.triangles for m in pieces])
        fnormals = np.concatenate([m.face_normals for m in pieces])
        pts_out, nrm_out, have = [], [], 0
        for _ in range(100):
            m = 2 * (n - have) + 16
            idx = rng.choice(len(areas), size=m, p=areas / areas.sum())
            u, v = rng.uniform(size=(2, m))
            flip = u + v > 1
            u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
            tri = tris[idx]
            pts = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
            probe = pts + 1e-4 * fnormals[idx]
            covered = np.zeros(m, bool)
            for j, (pn, pc) in enumerate(planes if len(planes) > 1 else []):
                inside = np.max(probe @ pn.T - pc, axis=1) < -1e-6
                covered |= inside & (owner[idx] != j)
            pts_out.append(pts[~covered])
            nrm_out.append(fnormals[idx][~covered])
            have += int((~covered).sum())
            if have >= n:
                break
        else:
            raise InvalidData(f"object {self.name!r}: its pieces cover (almost) all of each other's surface")
        return np.concatenate(pts_out)[:n], np.concatenate(nrm_out)[:n]

    def with_mass(self, mass: float) -> ObjectSpec:
        return dataclasses.replace(self, mass=float(mass), _cache={})

    def with_friction(self, friction: float) -> ObjectSpec:
        return dataclasses.replace(self, friction=float(friction), _cache={})


# -- generators ----------------------------------------------------------------------------------------------------
def cylinder(name, grasp_type, radius, height, mass, **kw) -> ObjectSpec:
    return ObjectSpec(
        name,
        grasp_type,
        (Shape("cylinder", (radius, height / 2), pos=(0, 0, height / 2)),),
        mass,
        category=kw.pop("category", "cylinder"),
        **kw,
    )


def box(name, grasp_type, extents, mass, **kw) -> ObjectSpec:
    ex = np.asarray(extents, float)
    return ObjectSpec(
        name,
        grasp_type,
        (Shape("box", tuple(ex / 2), pos=(0, 0, ex[2] / 2)),),
        mass,
        category=kw.pop("category", "box"),
        **kw,
    )


def sphere(name, grasp_type, radius, mass, **kw) -> ObjectSpec:
    return ObjectSpec(
        name, grasp_type, (Shape("sphere", (radius,), pos=(0, 0, radius)),), mass, category="sphere", **kw
    )


def _frustum(z0, r0, z1, r1, sections):
    """Convex frustum between heights z0 < z1 with radii r0, r1 (polygon of ``sections`` sides)."""
    import trimesh

    ang = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    pts = np.vstack(
        [np.column_stack([r0 * ring, np.full(sections, z0)]), np.column_stack([r1 * ring, np.full(sections, z1)])]
    )
    return trimesh.convex.convex_hull(pts)


def revolved(name, grasp_type, profile: Sequence[tuple[float, float]], mass, sections=24, **kw) -> ObjectSpec:
    """A solid of revolution from a profile [(z, r), ...] with z increasing from 0: a stack of convex frustums."""
    prof = np.asarray(profile, float)
    if prof.ndim != 2 or prof.shape[1] != 2 or len(prof) < 2:
        raise InvalidData(f"object {name!r}: profile must be a list of at least two (z, r) pairs")
    if np.any(np.diff(prof[:, 0]) <= 0) or np.any(prof[:, 1] <= 0) or not np.all(np.isfinite(prof)):
        raise InvalidData(f"object {name!r}: profile heights must increase and radii be positive, got {prof.tolist()}")
    shapes = []
    for (z0, r0), (z1, r1) in zip(prof[:-1], prof[1:]):
        piece = _frustum(z0, r0, z1, r1, sections)
        validate_mesh(piece, name)
        shapes.append(_mesh_shape(piece))
    return ObjectSpec(name, grasp_type, tuple(shapes), mass, category=kw.pop("category", "bottle"), **kw)


def mug(name, grasp_type, radius, height, mass, wall=0.006, segments=12, handle=True, **kw) -> ObjectSpec:
    """A mug: a bottom disc, a wall of ``segments`` boxes on a circle and a handle of three boxes (on +y)."""
    bottom = Shape("cylinder", (radius, wall / 2), pos=(0, 0, wall / 2))
    shapes = [bottom]
    seg_len = 2 * radius * np.tan(np.pi / segments) + 1e-3
    wall_h = (height - wall) / 2
    for i in range(segments):
        a = 2 * np.pi * i / segments
        c = (radius - wall / 2) * np.array([np.cos(a), np.sin(a)])
        shapes.append(
            Shape(
                "box",
                (wall / 2, seg_len / 2, wall_h),
                pos=(c[0], c[1], wall + wall_h),
                quat=tuple(quat_from_axis_angle((0, 0, 1), a)),
            )
        )
    if handle:
        reach, t = 0.03, 0.007
        for z in (0.25 * height, 0.8 * height):
            shapes.append(Shape("box", (t, reach / 2, t), pos=(0, radius + reach / 2 - 0.002, z)))
        shapes.append(
            Shape("box", (t, t, 0.55 * height / 2 + t), pos=(0, radius + reach - 0.002 + t / 2, 0.525 * height))
        )
    return ObjectSpec(name, grasp_type, tuple(shapes), mass, category="mug", **kw)


def bowl(name, grasp_type, radius, depth, mass, wall=0.005, sectors=12, bands=4, **kw) -> ObjectSpec:
    """A bowl: a spherical-cap shell of outer radius ``radius`` at the rim and depth ``depth``, as convex sectors."""
    import trimesh

    R = (radius**2 + depth**2) / (2 * depth)  # sphere radius through rim and bottom
    centre_z = R
    phi_max = np.arcsin(radius / R)
    shapes = [Shape("cylinder", (0.35 * radius, wall / 2), pos=(0, 0, wall / 2))]  # flat foot
    phis = np.linspace(0.35 * radius / R, phi_max, bands + 1)
    for i in range(sectors):
        a0, a1 = 2 * np.pi * i / sectors, 2 * np.pi * (i + 1) / sectors
        for p0, p1 in zip(phis[:-1], phis[1:]):
            pts = []
            for rr in (R, R - wall):
                for p in (p0, p1):
                    for a in (a0, a1):
                        pts.append([rr * np.sin(p) * np.cos(a), rr * np.sin(p) * np.sin(a), centre_z - rr * np.cos(p)])
            piece = trimesh.convex.convex_hull(np.asarray(pts))
            shapes.append(_mesh_shape(piece))
    return ObjectSpec(name, grasp_type, tuple(shapes), mass, category="bowl", **kw)


def superquadric(name, grasp_type, a, b, c, e1, e2, mass, n=16, **kw) -> ObjectSpec:
    """A superquadric with half-axes (a, b, c) and shape exponents e1 (vertical), e2 (horizontal) in (0, 2]
    (convex range), as the convex hull of its surface samples."""
    import trimesh

    if not (0 < e1 <= 2 and 0 < e2 <= 2):
        raise InvalidData(f"object {name!r}: superquadric exponents must lie in (0, 2] (convex), got {e1}, {e2}")
    f = lambda w, m: np.sign(w) * np.abs(w) ** m  # noqa: E731
    eta = np.linspace(-np.pi / 2, np.pi / 2, n)[1:-1]  # the poles are added once: rings of near-equal points
    om = np.linspace(-np.pi, np.pi, 2 * n, endpoint=False)  # there break the hull's manifoldness
    E, Om = np.meshgrid(eta, om)
    pts = np.column_stack(
        [
            (a * f(np.cos(E), e1) * f(np.cos(Om), e2)).ravel(),
            (b * f(np.cos(E), e1) * f(np.sin(Om), e2)).ravel(),
            (c * f(np.sin(E), e1)).ravel(),
        ]
    )
    pts = np.vstack([pts, [[0.0, 0.0, c], [0.0, 0.0, -c]]])
    hull = trimesh.convex.convex_hull(pts)
    hull.apply_translation([0, 0, c])
    validate_mesh(hull, name, convex=True)
    return ObjectSpec(name, grasp_type, (_mesh_shape(hull),), mass, category="superquadric", **kw)


def object_from_mesh(
    name,
    grasp_type,
    mesh,
    mass,
    *,
    friction=DEFAULT_FRICTION,
    hull: bool = False,
    split: bool = False,
    category="mesh",
    source="user",
) -> ObjectSpec:
    """An object from a user's mesh (re-centred: base centre at the origin).

    The mesh is validated (:func:`validate_mesh`). Collision pieces must be convex: pass ``split=True`` to use each
    connected component's convex hull (what a V-HACD output needs), or ``hull=True`` to approximate the whole mesh
    by its convex hull; a non-convex mesh with neither raises InvalidData.
    """
    _check_mass_friction(name, mass, friction)
    validate_mesh(mesh, name)
    mesh = mesh.copy()
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    if split:
        parts = [p.convex_hull for p in mesh.split(only_watertight=False)]
        parts = [p for p in parts if p.volume > 1e-3 * mesh.convex_hull.volume]
    elif hull:
        parts = [mesh.convex_hull]
    else:
        validate_mesh(mesh, name, convex=True)
        parts = [mesh]
    import trimesh

    lo, hi = trimesh.util.concatenate(parts).bounds  # dropped slivers may have held the lowest point
    for p in parts:
        p.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
        validate_mesh(p, name)
    return ObjectSpec(
        name,
        grasp_type,
        tuple(_mesh_shape(p) for p in parts),
        float(mass),
        float(friction),
        category=category,
        source=source,
    )


# -- pybullet_data extras ------------------------------------------------------------------------------------------
_PYBULLET_EXTRAS = (
    # name, mesh file, scale (as in the package's own URDF), mass (kg), grasp type
    ("pb_mug", "objects/mug_col.obj", 1.0, 0.25, "power"),
    ("pb_duck", "duck_vhacd.obj", 0.05, 0.1, "power"),
    ("pb_random_000", "random_urdfs/000/000.obj", 0.015, 0.1, "power"),
    ("pb_random_001", "random_urdfs/001/001.obj", 0.015, 0.1, "power"),
    ("pb_random_002", "random_urdfs/002/002.obj", 0.015, 0.1, "power"),
)


def pybullet_data_objects() -> list[ObjectSpec]:
    """Meshes shipped by ``pybullet_data`` at their true scale (empty if the package is not installed).

    The scale is the one the package's own URDF applies (random_urdfs: 0.015, duck: 0.05); grasp types are
    assigned by size (largest horizontal extent < 5 cm: pinch, else power).
    """
    try:
        import pybullet_data
    except ImportError:
        return []
    import trimesh

    root = pybullet_data.getDataPath()
    out = []
    for name, rel, scale, mass, gtype in _PYBULLET_EXTRAS:
        path = os.path.join(root, rel)
        if not os.path.exists(path):
            continue
        mesh = trimesh.load(path, force="mesh", process=True)
        mesh.apply_scale(scale)
        obj = object_from_mesh(
            name, gtype, mesh.convex_hull if not mesh.is_watertight else mesh, mass, split=True, source="pybullet_data"
        )
        if max(obj.extents[:2]) < 0.05:
            obj = ObjectSpec(obj.name, "pinch", obj.shapes, obj.mass, obj.friction, obj.category, False, obj.source)
        out.append(obj)
    jenga = box("pb_jenga", "pinch", (0.15, 0.05, 0.03), 0.05, source="pybullet_data")  # its URDF uses this box
    out.append(jenga)
    return out


# -- the library ---------------------------------------------------------------------------------------------------
class ObjectLibrary:
    """Objects by name. ``get`` of an unknown name raises ConfigError with the nearest names; ``add`` puts an object
    in (a name already there raises ConfigError); ``copy`` is a library of the same objects to add to (the shared
    :func:`default_library` is copied, never changed)."""

    def __init__(self, objects: Iterable[ObjectSpec] = ()):
        self._objects: dict[str, ObjectSpec] = {}
        for obj in objects:
            self.add(obj)

    def add(self, obj: ObjectSpec) -> None:
        if not isinstance(obj, ObjectSpec):
            raise InvalidData(f"a library holds ObjectSpec objects, got {type(obj).__name__}")
        if obj.name in self._objects:
            raise ConfigError(f"object name {obj.name!r} is already in the library; give the object another name")
        self._objects[obj.name] = obj

    def copy(self) -> ObjectLibrary:
        return ObjectLibrary(self._objects.values())

    @property
    def names(self) -> list[str]:
        return list(self._objects)

    def __contains__(self, name: str) -> bool:
        return name in self._objects

    def __len__(self) -> int:
        return len(self._objects)

    def get(self, name: str) -> ObjectSpec:
        try:
            return self._objects[name]
        except KeyError:
            close = difflib.get_close_matches(str(name), self.names, n=3)
            hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
            raise ConfigError(f"unknown object {name!r}.{hint} Known objects: {', '.join(self.names)}") from None

    def known(self, grasp_type: str | None = None) -> list[ObjectSpec]:
        return [o for o in self._objects.values() if o.known and grasp_type in (None, o.grasp_type)]

    def familiar(self, grasp_type: str | None = None) -> list[ObjectSpec]:
        return [
            o
            for o in self._objects.values()
            if not o.known and o.source == "generated" and grasp_type in (None, o.grasp_type)
        ]

    def of_type(self, grasp_type: str) -> list[ObjectSpec]:
        return [o for o in self._objects.values() if o.grasp_type == grasp_type]


def _generated_objects() -> list[ObjectSpec]:
    K = {"known": True}
    bottle_profile = [(0.0, 0.033), (0.13, 0.033), (0.16, 0.024), (0.18, 0.014), (0.21, 0.014)]
    return [
        # known (two per grasp type): the demonstrations use these
        box("small_box", "pinch", (0.035, 0.035, 0.04), 0.05, **K),
        cylinder("small_cylinder", "pinch", 0.018, 0.045, 0.05, **K),
        revolved("bottle", "power", bottle_profile, 0.3, **K),
        cylinder("can", "power", 0.033, 0.12, 0.25, **K),
        cylinder("rod", "medium_wrap", 0.016, 0.16, 0.15, **K),
        box("bar", "medium_wrap", (0.03, 0.03, 0.16), 0.15, **K),
        # familiar: pinch
        box("dice", "pinch", (0.03, 0.03, 0.03), 0.03),
        cylinder("marker_cap", "pinch", 0.014, 0.05, 0.02),
        sphere("small_ball", "pinch", 0.02, 0.03),
        box("matchbox", "pinch", (0.05, 0.035, 0.02), 0.03),
        cylinder("spool", "pinch", 0.022, 0.035, 0.04),
        superquadric("pebble", "pinch", 0.025, 0.02, 0.015, 0.6, 0.8, 0.04),
        bowl("small_bowl", "pinch", 0.055, 0.035, 0.08),
        # familiar: power
        revolved(
            "wine_bottle", "power", [(0.0, 0.036), (0.17, 0.036), (0.2, 0.02), (0.22, 0.013), (0.28, 0.013)], 0.45
        ),
        cylinder("jar", "power", 0.04, 0.13, 0.35),
        mug("mug", "power", 0.04, 0.095, 0.3),
        cylinder("large_can", "power", 0.037, 0.14, 0.3),
        revolved(
            "vase",
            "power",
            [(0.0, 0.03), (0.06, 0.04), (0.12, 0.034), (0.16, 0.025), (0.19, 0.028)],
            0.35,
            category="vase",
        ),
        superquadric("soap_bottle", "power", 0.04, 0.025, 0.08, 0.3, 0.4, 0.3),
        sphere("ball", "power", 0.045, 0.2),
        # familiar: medium wrap
        revolved(
            "flashlight",
            "medium_wrap",
            [(0.0, 0.017), (0.13, 0.017), (0.15, 0.023), (0.18, 0.023)],
            0.2,
            category="cylinder",
        ),
        box("book", "medium_wrap", (0.035, 0.15, 0.21), 0.35, category="book"),
        revolved("thin_bottle", "medium_wrap", [(0.0, 0.021), (0.14, 0.021), (0.16, 0.012), (0.2, 0.012)], 0.2),
        cylinder("candle", "medium_wrap", 0.02, 0.15, 0.18),
        superquadric("handle", "medium_wrap", 0.017, 0.017, 0.085, 0.2, 0.5, 0.15),
        cylinder("tube", "medium_wrap", 0.014, 0.17, 0.12),
        box("thin_box", "medium_wrap", (0.025, 0.06, 0.17), 0.15),
    ]


@functools.lru_cache(maxsize=2)
def default_library(include_extras: bool = True) -> ObjectLibrary:
    """6 known + 21 familiar generated objects, the members of the generated shape families
    (:mod:`.families`), plus ``pybullet_data`` meshes if installed and requested.

    Cached: objects are immutable, so every caller shares one library."""
    from .families import family_members

    objs = _generated_objects() + list(family_members())
    if include_extras:
        objs += pybullet_data_objects()
    return ObjectLibrary(objs)


@dataclass(frozen=True)
class Table:
    """The static table: a box whose top face is the plane z = ``top_z``."""

    half_extents: tuple[float, float, float] = (0.4, 0.4, 0.025)
    top_z: float = 0.0
    friction: float = 0.5

    def shape(self) -> Shape:
        return Shape("box", self.half_extents, pos=(0.0, 0.0, self.top_z - self.half_extents[2]))
