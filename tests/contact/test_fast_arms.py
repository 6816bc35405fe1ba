"""The fast mesh-arm path (issue #14) against the exact one, on every shipped trial.

The run path finds the nearest femur vertices by a compiled descent on the femur mesh from the
previous frame (:func:`pipeline.contact_arms.gap_field`) and skips the coal queries; the exact
path queries the k-d tree on every frame (numba disabled). Both must give the same arms and
compartment forces; the meshes read straight from the URDF must be those of the Pinocchio
GeometryModel, and the per-process cache must follow the mesh file.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from pipeline.config import default_config
from pipeline.contact_arms import _GEOMETRY_CACHE, arm_geometry, gap_field, knee_arm_geometry, patch_centroids
from pipeline.datasets import shipped_trials
from pipeline.units import STANDARD_GRAVITY

MM = 1e-3


def _contact_both_ways(name, monkeypatch):
    from pipeline import job
    from pipeline.dynamics import inverse_dynamics
    from pipeline.model.checked import load_checked_model

    spec = job.shipped_spec(name)
    cfg = job.config_for(spec, default_config())
    km = load_checked_model(spec.model, geometry=False, side=spec.side, knee=cfg.sections.get("model"))
    trial = job._load_trial(spec, cfg, km)
    if name == "rajagopal_walk":  # 1000 Hz: 0.3 s of stance (300 consecutive frames) keep the exact query cheap
        start = float(trial.events.heel_strikes[0])
        cfg = cfg.replace("dynamics", start_time=start, end_time=start + 0.3)
    dynamics = inverse_dynamics(trial, km, cfg.dynamics)
    fast = job._contact(spec, cfg, km, trial, dynamics)
    monkeypatch.setenv("UNLOADER_NUMBA", "0")  # the k-d tree on every frame, numpy sums
    exact = job._contact(spec, cfg, km, trial, dynamics)
    return spec, fast, exact


@pytest.mark.parametrize("name", shipped_trials())
def test_run_path_arms_equal_the_exact_query(name, monkeypatch):
    """Arms within 0.05 mm and MCF/LCF within 0.01 BW on every frame (measured: ≤ 0.002 mm, on
    rajagopal_walk's medial arm; 0 elsewhere)."""
    spec, fast, exact = _contact_both_ways(name, monkeypatch)
    assert fast.sources["arms"] == exact.sources["arms"]
    assert np.max(np.abs(fast.r_MA - exact.r_MA)) < 0.05 * MM
    assert np.max(np.abs(fast.r_LA - exact.r_LA)) < 0.05 * MM
    bw = spec.mass * STANDARD_GRAVITY
    assert np.max(np.abs(fast.MCF - exact.MCF)) / bw < 0.01
    assert np.max(np.abs(fast.LCF - exact.LCF)) / bw < 0.01


@pytest.mark.parametrize("name", shipped_trials())
def test_skipping_far_plateau_vertices_changes_nothing(name, monkeypatch):
    """The descent skips plateau vertices whose gap bound clears the patch level
    (:func:`pipeline.contact_arms.gap_field`); without skipping (an infinite margin) the patches,
    hence the arms, smallest gaps and patch areas, are the same to round-off on every frame."""
    from pipeline import contact_arms, job
    from pipeline.control.compiled import available
    from pipeline.model.checked import load_checked_model

    if not available():  # without numba _patches is gap_field + patch_centroids itself: nothing to compare
        pytest.skip("the compiled descent needs numba")
    spec = job.shipped_spec(name)
    km = load_checked_model(spec.model, geometry=False, side=spec.side)
    geometry = knee_arm_geometry(km)
    poses = _trial_poses(name, km, geometry)
    skipped = contact_arms.contact_arms_from_poses(geometry, poses, coal=False)
    monkeypatch.setattr(contact_arms, "SKIP_MARGIN_M", np.inf)
    every = contact_arms.contact_arms_from_poses(geometry, poses, coal=False)
    for field in ("r_MA", "r_LA", "medial_point", "lateral_point", "gap_min", "patch_area"):
        np.testing.assert_allclose(getattr(skipped, field), getattr(every, field), rtol=0, atol=1e-12)
    gap, _ = contact_arms.gap_field(geometry, poses)
    monkeypatch.setattr(contact_arms, "SKIP_MARGIN_M", 0.5e-3)
    assert np.mean(gap != contact_arms.gap_field(geometry, poses)[0]) > 0.1  # vertices were skipped


def _trial_poses(name, km, geometry):
    """The femur-in-tibia poses of a shipped trial's kinematics (every frame, as recorded)."""
    from pipeline import job
    from pipeline.contact_arms import femur_in_tibia

    spec = job.shipped_spec(name)
    trial = job._load_trial(spec, job.config_for(spec, default_config()), km)
    q, _, _ = km.configuration(dict(zip(trial.coordinate_names, np.asarray(trial.coordinates, dtype=float).T)))
    return femur_in_tibia(km, q, geometry)


@pytest.mark.parametrize("name", shipped_trials())
def test_patches_found_frame_by_frame_equal_the_gap_field_ones(name):
    """The run path finds each frame's patches as its gaps are found, holding two frames
    (pipeline.contact_arms._descent): the same centres, smallest gaps and areas to the bit as
    :func:`patch_centroids` of the whole :func:`gap_field`."""
    from pipeline import contact_arms, job
    from pipeline.model.checked import load_checked_model

    spec = job.shipped_spec(name)
    km = load_checked_model(spec.model, geometry=False, side=spec.side)
    geometry = knee_arm_geometry(km)
    poses = _trial_poses(name, km, geometry)
    gap, medial = gap_field(geometry, poses)
    whole = patch_centroids(geometry, gap, medial, 1e-3)
    by_frame = contact_arms._patches(geometry, poses, False, 1e-3)
    for side in ("medial", "lateral"):
        for a, b in zip(whole[side], by_frame[side], strict=True):
            assert np.array_equal(a, b)


def test_compiled_patch_sums_equal_numpy(monkeypatch):
    from pipeline.model import load_model

    km = load_model("lenhart2015", geometry=False)
    geometry = knee_arm_geometry(km)
    rng = np.random.default_rng(3)
    q = np.tile(km.default_configuration(), (6, 1))
    q[:, km.joint_index(km.knee.flexion_coordinate)] = np.radians(rng.uniform(-60.0, 0.0, 6))
    from pipeline.contact_arms import femur_in_tibia

    poses = femur_in_tibia(km, q, geometry)  # unrelated poses: the exact query
    gap, medial = gap_field(geometry, poses, exact=True)
    compiled = patch_centroids(geometry, gap, medial, 1e-3)
    monkeypatch.setenv("UNLOADER_NUMBA", "0")
    reference = patch_centroids(geometry, gap, medial, 1e-3)
    for side in ("medial", "lateral"):
        for a, b in zip(compiled[side], reference[side]):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("model,side", [("subject01", "r"), ("subject01", "l"), ("lenhart2015", "r")])
def test_urdf_meshes_are_the_geometry_models(model, side):
    from pipeline.model import load_model

    direct = knee_arm_geometry(load_model(model, geometry=False, side=side))
    loaded = arm_geometry(load_model(model, side=side))
    for name in ("femur_vertices", "femur_normals", "tibia_vertices", "tibia_areas", "knee_in_tibia"):
        np.testing.assert_allclose(getattr(direct, name), getattr(loaded, name), atol=1e-12)
    np.testing.assert_array_equal(direct.femur_medial, loaded.femur_medial)
    assert (direct.femur_joint, direct.tibia_joint, direct.lateral_sign) == (loaded.femur_joint, loaded.tibia_joint,
                                                                              loaded.lateral_sign)


def test_geometry_cache_follows_the_mesh_file(tmp_path):
    from pipeline.model import load_model
    from pipeline.paths import data_dir

    folder = tmp_path / "subject01"
    shutil.copytree(data_dir("models") / "subject01", folder)
    km = load_model(folder / "subject01.urdf", geometry=False)
    first = knee_arm_geometry(km)
    assert knee_arm_geometry(km) is first  # read once per process
    mesh = folder / "meshes" / "knee_tibia_subchondral_r.stl"
    stat = mesh.stat()
    os.utime(mesh, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))  # the file changed
    assert knee_arm_geometry(km) is not first
    (folder / "meshes" / "knee_femur_subchondral_r.stl").unlink()
    assert knee_arm_geometry(km) is None  # a missing mesh: no mesh arms (the fixed split)
    assert len(_GEOMETRY_CACHE) <= 16


def test_the_urdf_is_read_again_when_it_changes(tmp_path):
    """The knee meshes the URDF declares are parsed once per URDF version: renaming the tibia
    mesh in the URDF (a new size and modification time) is seen on the next call."""
    from pipeline.model import load_model
    from pipeline.paths import data_dir

    folder = tmp_path / "subject01"
    shutil.copytree(data_dir("models") / "subject01", folder)
    km = load_model(folder / "subject01.urdf", geometry=False)
    assert knee_arm_geometry(km) is not None
    urdf = folder / "subject01.urdf"
    text = urdf.read_text()
    assert "knee_tibia_subchondral_r.stl" in text
    urdf.write_text(text.replace("knee_tibia_subchondral_r.stl", "knee_tibia_subchondral_r_absent.stl"))
    stat = urdf.stat()
    os.utime(urdf, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    assert knee_arm_geometry(km) is None  # the URDF now names a mesh file that does not exist


def test_geometry_kept_on_disk_is_the_prepared_one(tmp_path, monkeypatch):
    """A new process loads the knee's prepared arrays from the disk cache: the same arrays, dtypes and
    vertex adjacency as preparing the meshes; a changed mesh file makes a new entry; a damaged
    entry is prepared again."""
    from pipeline import contact_arms
    from pipeline.model import load_model
    from pipeline.paths import data_dir

    monkeypatch.setenv("UNLOADER_CACHE_DIR", str(tmp_path / "cache"))
    folder = tmp_path / "subject01"
    shutil.copytree(data_dir("models") / "subject01", folder)
    km = load_model(folder / "subject01.urdf", geometry=False)
    prepared = knee_arm_geometry(km)
    entries = sorted(contact_arms.arm_cache_dir().glob("*.npz"))
    assert len(entries) == 1
    _GEOMETRY_CACHE.clear()  # as a new worker process
    monkeypatch.setattr(contact_arms, "_placed_mesh", lambda *a: pytest.fail("meshes read again"))
    loaded = knee_arm_geometry(km)
    assert loaded is not prepared
    for name in ("femur_vertices", "femur_normals", "femur_medial", "tibia_vertices", "tibia_areas", "knee_in_tibia",
                 "femur_faces", "femur_medial_faces", "tibia_faces"):
        a, b = getattr(prepared, name), getattr(loaded, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    assert (loaded.edge_m, loaded.lateral_sign, loaded.femur_joint, loaded.tibia_joint) == (
        prepared.edge_m, prepared.lateral_sign, prepared.femur_joint, prepared.tibia_joint)
    for a, b in zip(prepared.adjacency(), loaded.adjacency()):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    monkeypatch.undo()
    monkeypatch.setenv("UNLOADER_CACHE_DIR", str(tmp_path / "cache"))
    entries[0].write_bytes(b"not an npz file")
    _GEOMETRY_CACHE.clear()
    again = knee_arm_geometry(km)
    assert np.array_equal(again.femur_normals, prepared.femur_normals)
    import trimesh

    mesh = folder / "meshes" / "knee_tibia_subchondral_r.stl"
    trimesh.load(mesh, force="mesh").apply_translation((0.0, 1e-4, 0.0)).export(mesh)  # the plateau 0.1 mm higher
    _GEOMETRY_CACHE.clear()
    moved = knee_arm_geometry(km)
    assert len(list(contact_arms.arm_cache_dir().glob("*.npz"))) == 2  # a new entry, the old one untouched
    assert not np.array_equal(moved.tibia_vertices, prepared.tibia_vertices)
