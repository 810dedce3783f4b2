"""A simulated depth camera: the partial point cloud of an object standing on the table, as MuJoCo renders it
off-screen on the CPU (OSMesa). Thesis §4.3: "the most realistic scenario would be to extract all point clouds from
a (simulated) depth camera".

Scene: the table and the object (its collision geometry, at ``object_pos`` with ``object_yaw``), nothing else.
Cameras: ``views`` pinhole cameras evenly spaced in azimuth (the first at ``azimuth``; 0° looks along +x), each
``distance`` from the look-at point (the object's bounding-box centre) at ``elevation`` (negative: looking down),
vertical field of view ``fovy``, ``width`` × ``height`` pixels.

Per view, MuJoCo's depth buffer gives the metric depth z along the optical axis of each pixel (u, v) (row 0 at the
top); Gaussian noise of std ``noise_std`` is added to z (a generator seeded by (``seed``, object name, view)), and
the pixel is back-projected with the intrinsics f = (height / 2) / tan(fovy / 2), c = (width / 2, height / 2):

    p_cam = z · [(u + ½ − c_x) / f, −(v + ½ − c_y) / f, −1]      (MuJoCo cameras look along −z, y up)
    p_world = R_cam p_cam + t_cam

Pixels that see nothing (depth at the far plane) are dropped, and so are the table's points: those less than
``table_margin`` above the table top (the object's lowest ``table_margin`` goes with them). The views' points are
merged and mapped to the object frame. Normals: PCA over the ``normal_neighbours`` nearest points (the direction of
least spread), oriented towards the camera that saw the point -- seen surfaces face their camera, so these point
out of the object.

Rendering needs MUJOCO_GL=osmesa (or egl) set before mujoco is imported. If mujoco is not imported yet, this module
sets MUJOCO_GL=osmesa (and PYOPENGL_PLATFORM) and renders in the process; if it was already imported without an
off-screen GL backend (e.g. by the grasp simulator), the views are rendered in a subprocess. Clouds are cached per
(object geometry, camera config, object pose) in memory, and in ``cache_dir`` as npz files if set.
"""

from __future__ import annotations

import ctypes.util
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import zlib
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field
from scipy.spatial import cKDTree

from prefgrasp_core.config import StrictModel
from prefgrasp_core.errors import BackendError, DependencyNotInstalled, InvalidData
from prefgrasp_scene.objects import ObjectSpec, Table
from prefgrasp_scene.shapes import Shape

__all__ = [
    "DepthCameraConfig",
    "Camera",
    "cameras",
    "depth_scene_mjcf",
    "render_depth",
    "backproject",
    "estimate_normals",
    "depth_cloud",
    "clear_cache",
]

_ZNEAR, _ZFAR = 0.01, 10.0  # m (the scene's extent is fixed to 1 m, so these are metres)
_MEMORY_CACHE = 32
_OFFSCREEN_GL = ("osmesa", "egl")
_cache: OrderedDict[str, tuple[np.ndarray, np.ndarray]] = OrderedDict()


class DepthCameraConfig(StrictModel):
    views: int = Field(1, ge=1, le=12, description="cameras evenly spaced in azimuth around the object")
    azimuth: float = Field(0.0, description="deg, azimuth of the first camera's viewing direction (0: along +x)")
    distance: float = Field(0.5, gt=0.05, le=3.0, description="m, camera to the object's centre")
    elevation: float = Field(-30.0, ge=-89.0, le=89.0, description="deg, negative: looking down")
    fovy: float = Field(45.0, gt=1.0, lt=170.0, description="deg, vertical field of view")
    width: int = Field(320, ge=16, le=1920)
    height: int = Field(240, ge=16, le=1080)
    noise_std: float = Field(0.0005, ge=0.0, description="m, std of Gaussian noise on the depth")
    table_margin: float = Field(0.003, ge=0.0, description="m, points less than this above the table are dropped")
    normal_neighbours: int = Field(12, ge=3, description="points in the PCA of a normal")
    seed: int = Field(0, ge=0, description="seed of the depth noise")
    cache_dir: str | None = Field(None, description="directory of npz cloud caches (default: memory only)")


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: ``position`` (3,), ``rotation`` (3, 3) with columns the camera's x (right), y (up) and
    z (backwards) axes in the world frame, vertical field of view ``fovy`` (deg), image ``width`` × ``height``."""

    name: str
    position: np.ndarray
    rotation: np.ndarray
    fovy: float
    width: int
    height: int

    @property
    def focal(self) -> float:
        """f in pixels."""
        return 0.5 * self.height / np.tan(np.radians(self.fovy) / 2)


def _yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def cameras(
    obj: ObjectSpec, config: DepthCameraConfig, object_pos=(0.0, 0.0, 0.0), object_yaw: float = 0.0
) -> list[Camera]:
    """The config's cameras around ``obj`` placed at ``object_pos`` with ``object_yaw`` (world frame)."""
    lo, hi = obj.bounds
    target = np.asarray(object_pos, float) + _yaw_matrix(object_yaw) @ ((lo + hi) / 2)
    el = np.radians(config.elevation)
    out = []
    for i in range(config.views):
        az = np.radians(config.azimuth + 360.0 * i / config.views)
        forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(-forward, right)
        out.append(
            Camera(
                f"depth{i}",
                target - config.distance * forward,
                np.column_stack([right, up, -forward]),
                config.fovy,
                config.width,
                config.height,
            )
        )
    return out


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.atleast_1d(values))


def _geom(shape: Shape, name: str, meshes: list[str]) -> str:
    where = f'name="{name}" pos="{_f(shape.pos)}" quat="{_f(shape.quat)}"'
    if shape.kind == "mesh":
        meshes.append(
            f'<mesh name="{name}_mesh" vertex="{_f(np.ravel(shape.vertices))}" '
            f'face="{" ".join(str(int(i)) for i in np.ravel(shape.faces))}"/>'
        )
        return f'<geom type="mesh" mesh="{name}_mesh" {where}/>'
    return f'<geom type="{shape.kind}" size="{_f(shape.size)}" {where}/>'


def depth_scene_mjcf(
    obj: ObjectSpec, cams: list[Camera], object_pos=(0.0, 0.0, 0.0), object_yaw: float = 0.0, table: Table | None = None
) -> str:
    """MJCF of the table, the object (static) and the cameras."""
    table = table or Table()
    meshes: list[str] = []
    geoms = ["    " + _geom(table.shape(), "table", meshes)]
    quat = (np.cos(object_yaw / 2), 0.0, 0.0, np.sin(object_yaw / 2))
    geoms.append(f'    <body name="object" pos="{_f(object_pos)}" quat="{_f(quat)}">')
    geoms += ["      " + _geom(s, f"object_geom{i}", meshes) for i, s in enumerate(obj.shapes)]
    geoms.append("    </body>")
    for c in cams:
        xy = np.concatenate([c.rotation[:, 0], c.rotation[:, 1]])
        geoms.append(f'    <camera name="{c.name}" pos="{_f(c.position)}" xyaxes="{_f(xy)}" fovy="{c.fovy:.9g}"/>')
    w = max(c.width for c in cams)
    h = max(c.height for c in cams)
    return "\n".join(
        [
            '<mujoco model="prefgrasp_depth">',
            '  <statistic extent="1" center="0 0 0"/>',
            f'  <visual><global offwidth="{w}" offheight="{h}"/><map znear="{_ZNEAR}" zfar="{_ZFAR}"/></visual>',
            "  <asset>",
            *("    " + m for m in meshes),
            "  </asset>",
            "  <worldbody>",
            *geoms,
            "  </worldbody>",
            "</mujoco>",
        ]
    )


# -- rendering ---------------------------------------------------------------------------------------------------
def _render_here(xml: str, names: list[str], width: int, height: int) -> np.ndarray:
    import mujoco

    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, height, width)
    try:
        renderer.enable_depth_rendering()
        out = []
        for name in names:
            renderer.update_scene(data, camera=name)
            out.append(renderer.render().astype(np.float64))
    finally:
        renderer.close()
    return np.stack(out)


def _in_process_possible() -> bool:
    """True if mujoco renders off-screen here (setting MUJOCO_GL=osmesa first if mujoco is not imported yet)."""
    gl_module = sys.modules.get("mujoco.rendering.classic.gl_context")
    if "mujoco" in sys.modules:
        return gl_module is not None and getattr(gl_module, "_MUJOCO_GL", "") in _OFFSCREEN_GL
    gl = os.environ.get("MUJOCO_GL", "").strip().lower()
    if gl in _OFFSCREEN_GL:
        return True
    if gl:
        return False  # an on-screen backend was asked for: leave this process's setting alone
    os.environ["MUJOCO_GL"] = "osmesa"
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return True


def _render_subprocess(xml: str, names: list[str], width: int, height: int) -> np.ndarray:
    with tempfile.TemporaryDirectory(prefix="prefgrasp_depth_") as tmp:
        job, result = Path(tmp) / "job.json", Path(tmp) / "depth.npy"
        job.write_text(json.dumps({"xml": xml, "names": names, "width": width, "height": height}))
        env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
        code = "import sys; from prefgrasp_sim_mujoco.depth import _render_job; _render_job(sys.argv[1], sys.argv[2])"
        res = subprocess.run(
            [sys.executable, "-c", code, str(job), str(result)], env=env, capture_output=True, text=True, timeout=600
        )
        if res.returncode != 0 or not result.exists():
            raise BackendError(
                f"off-screen depth rendering in a subprocess failed (exit {res.returncode}): "
                f"{res.stderr.strip()[-1500:]}"
            )
        return np.load(result, allow_pickle=False)


def _render_job(job_path: str, out_path: str) -> None:
    """Subprocess entry: render the job's views and save the depth images (views, height, width) as npy."""
    job = json.loads(Path(job_path).read_text())
    np.save(out_path, _render_here(job["xml"], job["names"], job["width"], job["height"]), allow_pickle=False)


def render_depth(
    xml: str, names: list[str], width: int, height: int, where: Literal["auto", "process", "subprocess"] = "auto"
) -> np.ndarray:
    """Metric depth images (views, height, width) of the named cameras of ``xml`` (row 0 at the top); the far
    plane where nothing is seen. ``where``: "auto" renders in this process when it can (see the module docstring)."""
    if not ctypes.util.find_library("OSMesa") and os.environ.get("MUJOCO_GL", "osmesa").lower() == "osmesa":
        raise DependencyNotInstalled(
            "depth rendering needs the OSMesa library for off-screen OpenGL on the CPU "
            "(Debian/Ubuntu: apt-get install libosmesa6)"
        )
    if where == "process" or (where == "auto" and _in_process_possible()):
        try:
            return _render_here(xml, names, width, height)
        except Exception as exc:  # GL context creation and the like
            raise BackendError(
                f"off-screen depth rendering failed in this process ({type(exc).__name__}: {exc}); "
                "set MUJOCO_GL=osmesa before mujoco is imported"
            ) from exc
    return _render_subprocess(xml, names, width, height)


# -- point cloud -------------------------------------------------------------------------------------------------
def backproject(depth: np.ndarray, cam: Camera) -> np.ndarray:
    """(n, 3) world points of the valid pixels (row-major order) of one metric depth image (height, width)."""
    depth = np.asarray(depth, float)
    if depth.shape != (cam.height, cam.width):
        raise InvalidData(f"depth image of {cam.name} must be ({cam.height}, {cam.width}), got {depth.shape}")
    valid = np.isfinite(depth) & (depth > _ZNEAR) & (depth < 0.99 * _ZFAR)
    v, u = np.nonzero(valid)
    z = depth[v, u]
    f = cam.focal
    p_cam = np.column_stack([(u + 0.5 - cam.width / 2) / f * z, -(v + 0.5 - cam.height / 2) / f * z, -z])
    return p_cam @ cam.rotation.T + cam.position


def estimate_normals(points: np.ndarray, viewpoints: np.ndarray, k: int) -> np.ndarray:
    """(n, 3) unit normals by PCA over each point's ``k`` nearest neighbours (itself included), flipped to face
    its viewpoint (n, 3)."""
    points = np.asarray(points, float)
    k = min(int(k), len(points))
    if k < 3:
        raise InvalidData(f"normals need at least 3 points, got {len(points)}")
    _, idx = cKDTree(points).query(points, k=k)
    nb = points[idx] - points[idx].mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb)
    normals = np.linalg.eigh(cov)[1][:, :, 0]  # eigenvector of the smallest eigenvalue
    flip = np.einsum("ij,ij->i", normals, viewpoints - points) < 0
    normals[flip] *= -1
    return normals


def _key(obj: ObjectSpec, config: DepthCameraConfig, object_pos, object_yaw) -> str:
    h = hashlib.sha256()
    h.update(
        json.dumps(
            {
                "config": config.model_dump(exclude={"cache_dir"}),
                "pos": [float(v) for v in object_pos],
                "yaw": float(object_yaw),
                "name": obj.name,
            },
            sort_keys=True,
        ).encode()
    )
    for s in obj.shapes:
        h.update(json.dumps([s.kind, list(s.size), list(s.pos), list(s.quat)]).encode())
        if s.kind == "mesh":
            h.update(np.ascontiguousarray(s.vertices, float).tobytes())
            h.update(np.ascontiguousarray(s.faces, np.int64).tobytes())
    return h.hexdigest()[:20]


def _compute(obj: ObjectSpec, config: DepthCameraConfig, object_pos, object_yaw, where) -> tuple[np.ndarray, ...]:
    cams = cameras(obj, config, object_pos, object_yaw)
    xml = depth_scene_mjcf(obj, cams, object_pos, object_yaw)
    images = render_depth(xml, [c.name for c in cams], config.width, config.height, where)
    table_top = Table().top_z
    pts, eyes = [], []
    for i, (img, cam) in enumerate(zip(images, cams)):
        if config.noise_std > 0:
            rng = np.random.default_rng([config.seed, zlib.crc32(obj.name.encode()), i])
            img = img + rng.normal(0.0, config.noise_std, size=img.shape)
        p = backproject(img, cam)
        p = p[p[:, 2] > table_top + config.table_margin]
        pts.append(p)
        eyes.append(np.broadcast_to(cam.position, p.shape))
    points, viewpoints = np.concatenate(pts), np.concatenate(eyes)
    if len(points) < 3:
        raise InvalidData(
            f"the depth camera sees {len(points)} points of {obj.name!r}: move it closer (distance "
            f"{config.distance} m) or raise the resolution ({config.width}x{config.height})"
        )
    normals = estimate_normals(points, viewpoints, config.normal_neighbours)
    R = _yaw_matrix(object_yaw)
    return (points - np.asarray(object_pos, float)) @ R, normals @ R


def depth_cloud(
    obj: ObjectSpec,
    config: DepthCameraConfig | dict | None = None,
    *,
    object_pos=(0.0, 0.0, 0.0),
    object_yaw: float = 0.0,
    where: Literal["auto", "process", "subprocess"] = "auto",
) -> tuple[np.ndarray, np.ndarray]:
    """The depth camera's cloud of ``obj`` on the table: points (n, 3) and outward unit normals (n, 3), object
    frame (see the module docstring). Same object, config and pose: the same cloud (cached)."""
    if isinstance(config, dict):
        config = DepthCameraConfig(**config)
    config = config or DepthCameraConfig()
    key = _key(obj, config, object_pos, object_yaw)
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key]
    path = Path(config.cache_dir) / f"depth_{obj.name}_{key}.npz" if config.cache_dir else None
    if path is not None and path.exists():
        with np.load(path, allow_pickle=False) as z:
            cloud = (np.asarray(z["points"]), np.asarray(z["normals"]))
    else:
        cloud = _compute(obj, config, object_pos, object_yaw, where)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, points=cloud[0], normals=cloud[1])
            os.replace(tmp, path)
    for a in cloud:
        a.setflags(write=False)
    _cache[key] = cloud
    while len(_cache) > _MEMORY_CACHE:
        _cache.popitem(last=False)
    return cloud


def clear_cache() -> None:
    """Forget the clouds cached in memory (the npz files stay)."""
    _cache.clear()
