"""Writes the example's object files into ``objects/`` (next to this script) with trimesh.

    python examples/own_objects/make_objects.py

Six objects, two per grasp type, in every file format the task reads: a cube (OBJ) and a peg (STL) for the pinch,
a cup with a hollow (OBJ, non-convex: it is decomposed into convex pieces) and a canister (PLY) for the power grasp,
a beam (GLB) and a grip (a URDF whose collision geometry is an OFF mesh) for the medium wrap. Sizes are those of the
built-in known objects, in metres, +z up; the manifest ``objects/objects.toml`` is written by hand.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent / "objects"

URDF = """<?xml version="1.0"?>
<robot name="grip">
  <link name="grip">
    <inertial>
      <mass value="0.15"/>
      <inertia ixx="3e-4" ixy="0" ixz="0" iyy="3e-4" iyz="0" izz="2e-5"/>
    </inertial>
    <visual>
      <geometry><mesh filename="grip.off"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="grip.off"/></geometry>
    </collision>
  </link>
</robot>
"""


def cup(radius: float = 0.033, height: float = 0.12, wall: float = 0.005, sections: int = 32) -> trimesh.Trimesh:
    """A cup: a solid of revolution of the closed profile outer wall -> rim -> inner wall -> inner bottom."""
    profile = np.array(
        [
            [0.0, 0.0],
            [radius, 0.0],
            [radius, height],
            [radius - wall, height],
            [radius - wall, wall],
            [0.0, wall],
        ]
    )
    return trimesh.creation.revolve(profile, sections=sections)


def main() -> None:
    HERE.mkdir(exist_ok=True)
    cube = trimesh.creation.box(extents=(0.035, 0.035, 0.04))
    cube.apply_translation((0, 0, 0.02))
    cube.export(HERE / "cube.obj")
    peg = trimesh.creation.cylinder(radius=0.018, height=0.045, sections=32)
    peg.apply_translation((0, 0, 0.0225))
    peg.export(HERE / "peg.stl")
    body = cup()
    assert body.is_watertight and not body.is_convex
    body.export(HERE / "cup.obj")
    canister = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=32)
    canister.apply_translation((0, 0, 0.06))
    canister.export(HERE / "canister.ply")
    beam = trimesh.creation.box(extents=(0.03, 0.03, 0.16))
    beam.apply_translation((0, 0, 0.08))
    beam.export(HERE / "beam.glb")
    grip = trimesh.creation.cylinder(radius=0.016, height=0.16, sections=32)
    grip.apply_translation((0, 0, 0.08))
    grip.export(HERE / "grip.off")
    (HERE / "grip.urdf").write_text(URDF)


if __name__ == "__main__":
    main()
