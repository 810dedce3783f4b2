"""The core is a typed package (PEP 561): its ``py.typed`` marker exists and is shipped as package data."""

import tomllib
from pathlib import Path

import prefgrasp_core

ROOT = Path(__file__).resolve().parents[1]


def test_py_typed_marker_is_shipped():
    package = Path(prefgrasp_core.__file__).parent
    assert (package / "py.typed").is_file()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in data["tool"]["setuptools"]["package-data"]["prefgrasp_core"]
