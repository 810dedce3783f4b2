"""Objects by config (prefgrasp_scene.object_specs): mesh and URDF files, object sets, units and sanity checks,
convex decomposition and its cache."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydantic import BaseModel

from prefgrasp_core.component_spec import validate_config
from prefgrasp_core.errors import ConfigError
from prefgrasp_scene import decomposition
from prefgrasp_scene.object_specs import (
    ObjectEntry,
    ObjectSet,
    ObjectWarning,
    build_object,
    configured_library,
)
from prefgrasp_scene.objects import ObjectLibrary, box

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "own_objects" / "objects"


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PREFGRASP_CACHE_DIR", str(tmp_path / "cache"))


def entry(tmp_path: Path, **kw) -> ObjectEntry:
    """An entry validated as a config's, relative paths against ``tmp_path``."""
    return ObjectEntry.model_validate(
        {"name": "thing", "grasp_type": "power", "mass": 0.2, **kw}, context={"config_dir": str(tmp_path)}
    )


def export(mesh: trimesh.Trimesh, path: Path) -> str:
    mesh.export(path)
    return path.name


def can(scale: float = 1.0) -> trimesh.Trimesh:
    m = trimesh.creation.cylinder(radius=0.033 * scale, height=0.12 * scale, sections=24)
    m.apply_translation((0, 0, 0.06 * scale))
    return m


def cup() -> trimesh.Trimesh:
    profile = [[0, 0], [0.033, 0], [0.033, 0.1], [0.028, 0.1], [0.028, 0.005], [0, 0.005]]
    return trimesh.creation.revolve(np.array(profile), sections=24)


class Holder(BaseModel):
    """Stands in for a task's config: a list of object entries."""

    objects: list[ObjectEntry]


def inside(shape, point) -> bool:
    """``point`` (3,) lies inside the convex ``shape`` (on the inner side of every face plane)."""
    m = shape.to_trimesh()
    return bool(
        np.all(m.face_normals @ np.asarray(point, float) - np.einsum("ij,ij->i", m.face_normals, m.triangles[:, 0]) < 0)
    )


def config_error(tmp_path, **kw) -> str:
    """The ConfigError of validating one entry with ``kw`` as a config's ``task.objects`` would."""
    with pytest.raises(ConfigError) as exc:
        validate_config(Holder, {"objects": [{"name": "thing", "grasp_type": "power", "mass": 0.2, **kw}]}, path="task")
    return str(exc.value)


# -- loading ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".off", ".glb"])
def test_every_mesh_format_loads_into_the_object_frame(tmp_path, suffix):
    m = can()
    m.apply_translation((0.3, -0.2, 0.1))  # anywhere in the file: the object frame is the base centre
    obj = build_object(entry(tmp_path, mesh=export(m, tmp_path / f"can{suffix}")))
    lo, hi = obj.bounds
    assert lo == pytest.approx([-0.033, -0.033, 0.0], abs=1e-3) and hi == pytest.approx([0.033, 0.033, 0.12], abs=1e-3)
    assert obj.mass == 0.2 and obj.grasp_types == ("power",) and obj.source == "user" and len(obj.shapes) == 1


def test_paths_are_relative_to_the_config_dir_and_a_missing_file_is_named(tmp_path):
    (tmp_path / "sub").mkdir()
    export(can(), tmp_path / "sub" / "can.obj")
    assert Path(entry(tmp_path, mesh="sub/can.obj").mesh) == (tmp_path / "sub" / "can.obj").resolve()
    msg = config_error(tmp_path, mesh=str(tmp_path / "nope.obj"))
    assert "task.objects.0.mesh" in msg and "no such file" in msg


def test_scale_and_a_y_up_export(tmp_path):
    m = can(1000.0)  # millimetres
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z-up -> y-up
    obj = build_object(entry(tmp_path, mesh=export(m, tmp_path / "can.stl"), scale=0.001, up="y"))
    assert obj.extents == pytest.approx([0.066, 0.066, 0.12], abs=1e-3)


def test_rest_stable_lays_a_toppling_object_down(tmp_path):
    m = trimesh.creation.box(extents=(0.1, 0.06, 0.02))  # a plank exported tilted by 30 degrees: on an edge
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 6, [0, 1, 0]))
    path = export(m, tmp_path / "plank.obj")
    with pytest.warns(ObjectWarning, match="would fall over"):
        build_object(entry(tmp_path, name="plank_upright", mesh=path))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        laid = build_object(entry(tmp_path, name="plank", mesh=path, rest="stable"))
    assert laid.extents[2] == pytest.approx(0.02, abs=1e-3)


def test_several_grasp_types_count_as_correct(tmp_path):
    obj = build_object(entry(tmp_path, mesh=export(can(), tmp_path / "c.obj"), grasp_type=["power", "medium_wrap"]))
    assert obj.grasp_type == "power" and obj.grasp_types == ("power", "medium_wrap")


def test_a_urdf_object_takes_its_collision_geometry_and_inertial_mass(tmp_path):
    export(can(), tmp_path / "body.stl")
    (tmp_path / "thing.urdf").write_text(
        """<robot name="r"><link name="l"><inertial><mass value="0.4"/></inertial>
        <visual><geometry><box size="1 1 1"/></geometry></visual>
        <collision><geometry><mesh filename="body.stl"/></geometry></collision>
        <collision><origin xyz="0 0 0.13" rpy="0 0 0"/><geometry><cylinder radius="0.01" length="0.02"/></geometry>
        </collision></link></robot>"""
    )
    obj = build_object(
        ObjectEntry.model_validate({"name": "t", "urdf": str(tmp_path / "thing.urdf"), "grasp_type": "power"})
    )
    assert obj.mass == 0.4 and [s.kind for s in obj.shapes] == ["mesh", "cylinder"]
    assert obj.height == pytest.approx(0.14, abs=1e-3)  # the visual's 1 m box is not collision geometry


def test_a_urdf_without_collision_geometry_is_refused(tmp_path):
    (tmp_path / "v.urdf").write_text(
        '<robot name="r"><link name="l"><visual><geometry><box size="0.05 0.05 0.05"/>'
        "</geometry></visual></link></robot>"
    )
    msg = config_error(tmp_path, urdf=str(tmp_path / "v.urdf"))
    assert "no <collision> geometry" in msg and "Add <collision> elements" in msg


# -- non-convex meshes -----------------------------------------------------------------------------------------------
def test_a_non_convex_mesh_is_decomposed_and_cached_by_its_hash(tmp_path, monkeypatch):
    path = export(cup(), tmp_path / "cup.obj")
    obj = build_object(entry(tmp_path, name="cup", mesh=path))
    assert len(obj.shapes) > 2 and all(s.to_trimesh().is_convex for s in obj.shapes)
    # the hollow stays hollow: a point inside the cup, above its bottom, is in no piece
    assert not any(inside(s, [0.0, 0.0, 0.05]) for s in obj.shapes)
    assert all(any(inside(s, p) for s in obj.shapes) for p in ([0.0, 0.0, 0.002], [0.031, 0.0, 0.05]))
    cached = list(decomposition.cache_dir().glob("*.npz"))
    assert len(cached) == 1
    calls = []
    monkeypatch.setattr("coacd.run_coacd", lambda *a, **k: calls.append(1) or [])
    again = build_object(entry(tmp_path, name="cup", mesh=path, friction=0.9))  # same mesh: read from the cache
    assert not calls and len(again.shapes) == len(obj.shapes)


def test_the_convex_hull_is_the_explicit_fallback(tmp_path):
    obj = build_object(entry(tmp_path, name="cup", mesh=export(cup(), tmp_path / "cup.obj"), collision="hull"))
    assert len(obj.shapes) == 1 and inside(obj.shapes[0], [0.0, 0.0, 0.05])


# -- units and sanity ------------------------------------------------------------------------------------------------
def test_millimetres_are_caught(tmp_path):
    msg = config_error(tmp_path, mesh=str(tmp_path / export(can(1000.0), tmp_path / "can_mm.stl")))
    assert "120 m across" in msg and "looks like millimetres: set scale = 0.001" in msg


def test_centimetres_are_offered_where_they_fit_too(tmp_path):
    msg = config_error(tmp_path, mesh=str(tmp_path / export(can(100.0), tmp_path / "can_cm.stl")))
    assert "looks like millimetres: set scale = 0.001 (or, if in centimetres, scale = 0.01)" in msg


@pytest.mark.parametrize("mass", [50.0, 0.0001, 0.0])
def test_a_mass_outside_the_kilogram_range_is_refused(tmp_path, mass):
    msg = config_error(tmp_path, mesh=str(tmp_path / export(can(), tmp_path / "c.obj")), mass=mass)
    assert "task.objects.0.mass" in msg and "mass is in kg" in msg
    if mass == 50.0:
        assert "grams? then mass = 0.05" in msg


def test_nan_vertices_are_named_before_any_repair(tmp_path):
    (tmp_path / "nan.obj").write_text(
        "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 nan\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n"
    )
    msg = config_error(tmp_path, mesh=str(tmp_path / "nan.obj"))
    assert "1 of its 4 vertices are NaN or infinite (the first: vertex 3" in msg and "watertight" not in msg


def test_a_flat_mesh_is_named_zero_volume(tmp_path):
    flat = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    msg = config_error(tmp_path, mesh=str(tmp_path / export(flat, tmp_path / "flat.ply")))
    assert "zero volume" in msg and "watertight" not in msg


def test_an_open_mesh_is_refused_with_the_hull_offered(tmp_path):
    m = can()
    m.update_faces(np.arange(len(m.faces)) != 0)  # one hole
    path = str(tmp_path / export(m, tmp_path / "open.obj"))
    msg = config_error(tmp_path, mesh=path)
    assert "not watertight" in msg and 'collision = "hull"' in msg
    assert build_object(entry(tmp_path, mesh=path, collision="hull")).extents[2] == pytest.approx(0.12, abs=1e-3)


def test_a_y_up_export_read_as_z_up_warns(tmp_path):
    m = can()
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    with pytest.warns(ObjectWarning, match="would fall over.*set up = 'y'"):
        build_object(entry(tmp_path, name="lying", mesh=export(m, tmp_path / "lying.obj")))


def test_duplicate_names_and_built_in_names_are_refused(tmp_path):
    a = entry(tmp_path, name="can2", mesh=export(can(), tmp_path / "a.obj"))
    with pytest.raises(ConfigError, match=r"'can2' is given twice: in task.objects\[0\] and in task.objects\[1\]"):
        configured_library([a, a], base=ObjectLibrary([box("b", "pinch", (0.03, 0.03, 0.03), 0.05)]))
    taken = entry(tmp_path, name="b", mesh=export(can(), tmp_path / "b.obj"))
    with pytest.raises(ConfigError, match="'b' .* is a built-in object's name"):
        configured_library([taken], base=ObjectLibrary([box("b", "pinch", (0.03, 0.03, 0.03), 0.05)]))


def test_an_object_set_reads_its_manifest_and_an_empty_one_is_refused(tmp_path):
    s = ObjectSet.model_validate("objects", context={"config_dir": str(EXAMPLE.parent)})
    assert [e.name for e in s.objects] == ["cube", "peg", "cup", "canister", "beam", "grip"]
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "objects.toml").write_text("# nothing yet\n")
    with pytest.raises(ValueError, match="object set 'empty' is empty"):
        ObjectSet.model_validate("empty", context={"config_dir": str(tmp_path)})
    with pytest.raises(ValueError, match="does not exist"):
        ObjectSet.model_validate("nowhere", context={"config_dir": str(tmp_path)})


def test_the_library_adds_objects_and_the_shared_one_is_copied_not_changed(tmp_path):
    from prefgrasp_scene.objects import default_library

    lib = default_library(False).copy()
    lib.add(build_object(entry(tmp_path, name="mine", mesh=export(can(), tmp_path / "m.obj"))))
    assert "mine" in lib and "mine" not in default_library(False)
    with pytest.raises(ConfigError, match="already in the library"):
        lib.add(lib.get("mine"))


def test_a_table_without_a_file_is_refused_and_a_plain_name_is_a_library_object(tmp_path):
    msg = config_error(tmp_path)  # grasp_type and mass, but no mesh or urdf
    assert 'grasp_type, mass given without mesh = "path" or urdf = "path"' in msg
    assert ObjectEntry.model_validate("can").is_library and ObjectEntry.model_validate("can").model_dump() == "can"
