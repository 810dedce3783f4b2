"""JSON-safe conversion of numpy values and the plain data types (never pickle)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "from_json_floats", "plain_info"]


def to_jsonable(obj: Any) -> Any:
    """Convert arrays, numpy scalars and dataclasses to JSON types; floats keep their exact repr.

    Non-finite floats become the strings "nan", "inf", "-inf" so that the event log stays strict JSON.
    """
    if isinstance(obj, np.ndarray):
        return [to_jsonable(x) for x in obj.tolist()] if obj.dtype.kind == "f" else obj.tolist()
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else ("nan" if math.isnan(x) else ("inf" if x > 0 else "-inf"))
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.name != "frames"}
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    return obj


def from_json_floats(values: Any) -> np.ndarray:
    """Inverse of :func:`to_jsonable` for a float vector (accepts the "nan"/"inf" strings)."""
    return np.array([float(v) for v in values], dtype=float)


def plain_info(info: Any) -> Any:
    """A component's diagnostics (nested dicts, lists, arrays, numpy scalars) as plain Python; callables dropped."""
    if isinstance(info, dict):
        return {str(k): plain_info(v) for k, v in info.items() if not callable(v)}
    if isinstance(info, (list, tuple)):
        return [plain_info(v) for v in info]
    if isinstance(info, np.ndarray):
        return info.tolist()
    if isinstance(info, (np.floating, np.integer, np.bool_)):
        return info.item()
    return info
