"""What a result was measured with: the code's git commit and the versions of the packages that produce it.

Stored in every ``summary.json`` (and the trial's ``end`` event) so that a figure can be traced to the code and the
simulators that made it.
"""

from __future__ import annotations

import platform
import subprocess
from functools import cache
from importlib import metadata
from pathlib import Path

__all__ = ["provenance"]

# Distributions whose versions change results (the framework's own are found by their name prefix).
_RESULT_PACKAGES = ("numpy", "scipy", "mujoco", "pybullet", "sapien", "trimesh", "kiss-icp", "pydantic", "pluggy")
_SOURCE = Path(__file__).resolve().parents[2]


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", *args], cwd=_SOURCE, capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@cache
def provenance() -> dict:
    """``{"git_commit", "git_dirty", "python", "packages": {name: version}}``; the commit and the dirty flag are
    None when the code does not run from a git checkout (an installed wheel)."""
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    packages = {}
    for dist in metadata.distributions():
        name = dist.metadata["Name"]
        if name and (name.lower().startswith("prefgrasp") or name.lower() in _RESULT_PACKAGES):
            packages[name] = dist.version
    return {
        "git_commit": commit,
        "git_dirty": None if status is None else bool(status),
        "python": platform.python_version(),
        "packages": dict(sorted(packages.items())),
    }
