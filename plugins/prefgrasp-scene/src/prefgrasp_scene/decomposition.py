"""Convex collision pieces of a user's mesh: itself if convex, else a CoACD decomposition or its convex hull.

Every backend collides a dynamic mesh by its convex hull, so a non-convex object (a mug, a bowl) must arrive as
several convex pieces or it grasps like its hull (the hand closes on air above the mug's opening). CoACD
(collision-aware approximate convex decomposition, Wei et al. 2022) cuts the mesh into pieces whose concavity stays
below ``threshold`` (relative to the mesh's size); ``method = "hull"`` is the explicit fallback: one piece, the
convex hull.

A decomposition is cached by the SHA-256 of the mesh (float64 vertices, int64 faces), the CoACD parameters and the
CoACD version, as ``.npz`` files in ``$PREFGRASP_CACHE_DIR/convex`` (default ``~/.cache/prefgrasp/convex``): the same
mesh costs one decomposition per machine, whatever the process (trial workers share the cache; a file is written
to a temporary name and renamed, so a concurrent reader never sees half of it).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import tempfile
from pathlib import Path
from typing import Literal

import numpy as np

from prefgrasp_core.errors import DependencyNotInstalled, InvalidData

__all__ = ["convex_pieces", "decompose", "cache_dir", "DecompositionMethod", "COACD_PARAMS"]

DecompositionMethod = Literal["decompose", "hull"]
CACHE_ENV = "PREFGRASP_CACHE_DIR"
#: CoACD's parameters: concavity threshold 0.05 (its default), at most 16 pieces (each costs the simulators a
#: convex body), fixed seed so that a decomposition is reproducible
COACD_PARAMS = {"threshold": 0.05, "max_convex_hull": 16, "preprocess_mode": "auto", "seed": 0}
MIN_PIECE_SHARE = 1e-3  # pieces below this share of the total volume are slivers: dropped


def cache_dir() -> Path:
    """Where decompositions are cached: ``$PREFGRASP_CACHE_DIR/convex``, else ``~/.cache/prefgrasp/convex``."""
    env = os.environ.get(CACHE_ENV)
    return (Path(env) if env else Path.home() / ".cache" / "prefgrasp") / "convex"


def _coacd():
    try:
        import coacd
    except ImportError:
        raise DependencyNotInstalled(
            'decomposing a non-convex mesh needs CoACD: pip install coacd (or set collision = "hull" to use the '
            "mesh's convex hull)"
        ) from None
    return coacd


def _mesh_key(vertices: np.ndarray, faces: np.ndarray, version: str) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, np.int64).tobytes())
    h.update(json.dumps({**COACD_PARAMS, "coacd": version}, sort_keys=True).encode())
    return h.hexdigest()


def _load_cached(path: Path) -> list[tuple[np.ndarray, np.ndarray]] | None:
    try:
        with np.load(path) as data:
            n = int(data["n"])
            return [(data[f"v{i}"], data[f"f{i}"]) for i in range(n)]
    except (OSError, KeyError, ValueError):  # missing or corrupt: decompose again
        return None


def _store(path: Path, pieces: list[tuple[np.ndarray, np.ndarray]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"n": np.array(len(pieces))}
    for i, (v, f) in enumerate(pieces):
        arrays[f"v{i}"], arrays[f"f{i}"] = v, f
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)  # a read-only cache only costs a decomposition next time


def decompose(mesh) -> list:
    """CoACD's convex pieces of a watertight trimesh (cached, see the module docstring), each its own convex hull,
    slivers (< 0.1 % of the volume) dropped."""
    import trimesh

    coacd = _coacd()
    version = importlib.metadata.version("coacd")
    verts, faces = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    path = cache_dir() / f"{_mesh_key(verts, faces, version)}.npz"
    pieces = _load_cached(path)
    if pieces is None:
        coacd.set_log_level("error")
        parts = coacd.run_coacd(coacd.Mesh(verts, faces), **COACD_PARAMS)
        pieces = [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in parts]
        _store(path, pieces)
    hulls = [trimesh.Trimesh(v, f, process=True).convex_hull for v, f in pieces if len(v) >= 4]
    total = sum(h.volume for h in hulls)
    kept = [h for h in hulls if h.volume > MIN_PIECE_SHARE * total]
    if not kept:
        raise InvalidData("the convex decomposition returned no piece of non-zero volume")
    return kept


def convex_pieces(mesh, method: DecompositionMethod = "decompose") -> list:
    """Convex collision pieces of a watertight trimesh: ``[mesh]`` if it is convex, its convex hull for
    ``method = "hull"``, else its CoACD decomposition."""
    if mesh.is_convex:
        return [mesh]
    if method == "hull":
        return [mesh.convex_hull]
    if method != "decompose":
        raise InvalidData(f'unknown decomposition method {method!r}; use "decompose" or "hull"')
    return decompose(mesh)
