"""Fault injection: every fault of a run directory, and what prefgrasp must answer to it.

The runs are short toy runs (the test kit's toy task, registered in-process and in workers); ``finished`` is one
finished run that each test copies and damages.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from fault_helpers import run, tiny_config


@pytest.fixture(scope="session")
def finished(tmp_path_factory) -> Path:
    """One finished tiny run (do not modify: copy it)."""
    out = tmp_path_factory.mktemp("finished") / "run"
    run(tiny_config(), out)
    return out


@pytest.fixture
def copy_of(finished, tmp_path):
    """``copy_of()``: a fresh copy of the finished run."""

    def make(name: str = "copy") -> Path:
        dest = tmp_path / name
        shutil.copytree(finished, dest, ignore=shutil.ignore_patterns("*.lock"))
        return dest

    return make
