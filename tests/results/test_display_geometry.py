"""The page's visual geometry read from the URDF (pipeline/playback/display_geometry.py) is the
GeometryModel Pinocchio's own URDF reader builds — names, order, joints, frames, placements, mesh
paths and scales, colours — without loading a mesh."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.model.loader import load_model
from pipeline.playback.display_geometry import display_model, visual_geometry

PRIMITIVES = """<?xml version="1.0"?>
<robot name="prims">
  <material name="blue"><color rgba="0.1 0.2 0.8 1.0"/></material>
  <link name="base">
    <visual><origin xyz="0.1 0 0" rpy="0.3 0.2 0.1"/><geometry><box size="0.1 0.2 0.3"/></geometry></visual>
    <visual><geometry><sphere radius="0.05"/></geometry><material name="blue"/></visual>
  </link>
  <link name="b_arm">
    <visual><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.02" length="0.4"/></geometry>
      <material name="red"><color rgba="1 0 0 0.5"/></material></visual>
  </link>
  <link name="a_arm"><visual><geometry><sphere radius="0.01"/></geometry></visual></link>
  <joint name="z_joint" type="revolute"><parent link="base"/><child link="b_arm"/>
    <origin xyz="0 0.1 0" rpy="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="a_joint" type="revolute"><parent link="base"/><child link="a_arm"/>
    <origin xyz="0 -0.1 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def _assert_same(mine: pin.GeometryModel, reference: pin.GeometryModel) -> None:
    assert mine.ngeoms == reference.ngeoms > 0
    for a, b in zip(mine.geometryObjects, reference.geometryObjects):
        assert (a.name, a.parentJoint, a.parentFrame, a.meshPath, a.overrideMaterial) == \
               (b.name, b.parentJoint, b.parentFrame, b.meshPath, b.overrideMaterial), b.name
        assert np.allclose(a.meshScale, b.meshScale) and np.allclose(a.meshColor, b.meshColor), b.name
        assert np.allclose(a.placement.homogeneous, b.placement.homogeneous, atol=1e-12), b.name


@pytest.mark.parametrize("name", ["subject01", "lenhart2015"])
def test_shipped_visuals_equal_pinocchios(name):
    km = load_model(name, geometry=False)
    dirs = [km.urdf_path.parent.parent, km.urdf_path.parent]
    reference = pin.buildGeomFromUrdf(km.model, str(km.urdf_path), pin.GeometryType.VISUAL, package_dirs=[str(d) for d in dirs])
    _assert_same(visual_geometry(km.model, km.urdf_path, dirs), reference)


def test_primitives_materials_and_child_order_equal_pinocchios(tmp_path):
    urdf = tmp_path / "prims.urdf"
    urdf.write_text(PRIMITIVES)
    model = pin.buildModelFromUrdf(str(urdf))
    reference = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL, package_dirs=[str(tmp_path)])
    mine = visual_geometry(model, urdf, [tmp_path])
    _assert_same(mine, reference)
    assert [g.name for g in mine.geometryObjects] == ["base_0", "base_1", "a_arm_0", "b_arm_0"]  # children by joint name
    sizes = [np.asarray(g.geometry.halfSide) for g in mine.geometryObjects[:1]]
    assert np.allclose(sizes[0], [0.05, 0.1, 0.15])


def test_display_model_carries_the_brace_and_no_collision_geometry():
    km = display_model("subject01", side="r")
    names = [g.name for g in km.visual_model.geometryObjects]
    assert names[-3:] == ["brace_upper_cuff_visual", "brace_lower_cuff_visual", "brace_hinge_visual"]
    assert km.collision_model is None


@pytest.mark.parametrize("name", ["subject01", "lenhart2015"])
def test_stl_meshes_read_as_trimesh_loads_them(name):
    """The playback's direct STL reader gives trimesh.load's vertices and faces, for every mesh the page shows."""
    import trimesh

    from pipeline.playback.meshes import _load_stl

    km = display_model(name)
    paths = sorted({g.meshPath for g in km.visual_model.geometryObjects if g.meshPath.lower().endswith(".stl")})
    assert len(paths) >= 10
    for path in paths:
        mine, reference = _load_stl(path), trimesh.load(path, force="mesh")
        assert np.array_equal(mine.vertices, reference.vertices) and np.array_equal(mine.faces, reference.faces), path


def test_ascii_stl_read_as_trimesh_loads_it(tmp_path):
    import trimesh

    from pipeline.playback.meshes import _load_stl

    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=[0.1, 0.2, 0.3]).export(path, file_type="stl_ascii")
    assert path.read_bytes().startswith(b"solid")
    mine, reference = _load_stl(str(path)), trimesh.load(path, force="mesh")
    assert np.array_equal(mine.vertices, reference.vertices) and np.array_equal(mine.faces, reference.faces)


def test_display_meshes_kept_on_disk_are_the_ones_made(tmp_path, monkeypatch):
    """A run reads the decimated display meshes the previous one stored: the same arrays, no
    mesh file parsed nor decimated; a damaged entry is made again."""
    from pipeline.playback import meshes

    monkeypatch.setenv("UNLOADER_CACHE_DIR", str(tmp_path / "cache"))
    geometries = [g for g in display_model("subject01").visual_model.geometryObjects if g.meshPath]
    meshes._cached_file_mesh.cache_clear()  # as in a new process
    made = [meshes.display_mesh(g) for g in geometries]
    entries = sorted((tmp_path / "cache" / "display-meshes").glob("*.npz"))
    assert len(entries) == len({(g.meshPath, tuple(g.meshScale)) for g in geometries}) >= 10
    meshes._cached_file_mesh.cache_clear()

    def not_again(*args, **kwargs):
        raise AssertionError("a stored mesh was made again")

    with monkeypatch.context() as m:
        m.setattr(meshes, "_mesh_from_file", not_again)
        m.setattr(meshes, "decimate_for_display", not_again)
        stored = [meshes.display_mesh(g) for g in geometries]
    for a, b in zip(made, stored):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
        assert a.vertices.dtype == b.vertices.dtype and a.faces.dtype == b.faces.dtype
    entries[0].write_bytes(b"not an npz file")
    meshes._cached_file_mesh.cache_clear()
    again = [meshes.display_mesh(g) for g in geometries]
    assert all(np.array_equal(a.faces, b.faces) for a, b in zip(made, again))
    meshes._cached_file_mesh.cache_clear()
