"""Mesh-based contact arms (pipeline.contact_arms, issue #5).

Closed-form geometry (flat plates, spheres over a flat plateau), monotonicity, the shipped
models' arms, the response to the knee's frontal DOF, the wiring into the contact stage, the
subject01 regression and the comparison with OpenSim JAM's regional centres of pressure.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
import trimesh
from regression import Quantity, check_golden

from pipeline.contact import ContactConfig, contact_stage, distribute, knee_loads_from_trial
from pipeline.contact_arms import (
    SOURCE,
    arm_geometry,
    arm_geometry_from_meshes,
    compare_arms,
    contact_arms_from_poses,
    femur_in_tibia,
    mesh_arms_for_dynamics,
    mesh_contact_arms,
    stance_mask,
)
from pipeline.errors import UnloaderError

MM = 1e-3
JAM = Path(__file__).resolve().parents[1] / "data" / "jam_walking.h5"
JAM_BASE = "smith2019/forceset/Smith2018ArticularContactForce/tf_contact/tibia_cartilage/"


def test_docstring_examples():
    import doctest

    import pipeline.contact_arms

    result = doctest.testmod(pipeline.contact_arms, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 10 and result.failed == 0


# --------------------------------------------------------------------------- synthetic geometry


def plate(x_range, z_range, spacing, y, facing_up=True) -> trimesh.Trimesh:
    """An open flat grid in the plane y (m): vertex normals +y (facing_up) or −y."""
    xs = np.arange(x_range[0], x_range[1] + spacing / 2, spacing)
    zs = np.arange(z_range[0], z_range[1] + spacing / 2, spacing)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    vertices = np.c_[X.ravel(), np.full(X.size, y), Z.ravel()]
    nz = len(zs)
    faces = []
    for i in range(len(xs) - 1):
        for j in range(nz - 1):
            a, b, c, d = i * nz + j, (i + 1) * nz + j, (i + 1) * nz + j + 1, i * nz + j + 1
            faces += [[a, d, c], [a, c, b]]
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=False)
    if (mesh.vertex_normals[:, 1].mean() > 0) != facing_up:
        mesh = trimesh.Trimesh(vertices, np.array(faces)[:, ::-1], process=False)
    return mesh


def plateau() -> trimesh.Trimesh:
    """Tibial plateau: y = 0, x ∈ ±20 mm, z ∈ ±40 mm, 1 mm grid, facing up."""
    return plate((-0.02, 0.02), (-0.04, 0.04), MM, 0.0)


def sphere_condyles(z_medial, z_lateral, height, radius=0.02) -> trimesh.Trimesh:
    """Two spheres (femoral condyles) centred at ξ = z_medial, z_lateral, lowest point at ``height``."""
    spheres = [trimesh.creation.icosphere(4, radius=radius).apply_translation((0.0, height + radius, z))
               for z in (z_medial, z_lateral)]
    return trimesh.util.concatenate(spheres)


def arms_of(femur, tibia=None, **kwargs):
    return contact_arms_from_poses(arm_geometry_from_meshes(femur, tibia or plateau()), np.eye(4)[None], **kwargs)


def test_two_flat_plates_give_the_exact_arms():
    """Condyles = 10 × 10 mm plates 2 mm above the plateau centred at ξ = −18 and +23 mm."""
    femur = trimesh.util.concatenate([plate((-0.005, 0.005), (z - 0.005, z + 0.005), MM, 0.002, facing_up=False)
                                      for z in (-0.018, 0.023)])
    arms = arms_of(femur)
    assert arms.r_MA[0] == pytest.approx(0.018, abs=1e-9)
    assert arms.r_LA[0] == pytest.approx(0.023, abs=1e-9)
    np.testing.assert_allclose(arms.distance[0], [0.002, 0.002], atol=1e-9)  # coal: exact gap
    np.testing.assert_allclose(arms.gap_min[0], [0.002, 0.002], atol=1e-9)  # the gap field agrees
    assert str(arms.method[0]) == "distance"


def test_spheres_above_the_plateau_give_the_exact_arms():
    arms = arms_of(sphere_condyles(-0.020, 0.025, 0.002))
    assert arms.r_MA[0] == pytest.approx(0.020, abs=0.05 * MM)
    assert arms.r_LA[0] == pytest.approx(0.025, abs=0.05 * MM)
    assert np.all(np.abs(arms.distance[0] - 0.002) < 0.05 * MM)
    # patch: plateau points closer than gap + band = 3 mm to the sphere, a disc of radius² = (R+3)² − (R+2)²
    np.testing.assert_allclose(arms.patch_area[0], np.pi * (0.023**2 - 0.022**2), rtol=0.05)
    closest = arms_of(sphere_condyles(-0.020, 0.025, 0.002), point="closest")
    assert closest.r_MA[0] == pytest.approx(0.020, abs=1.0 * MM)  # a mesh vertex: within its spacing
    assert closest.r_LA[0] == pytest.approx(0.025, abs=1.0 * MM)


def test_intersecting_spheres_use_the_penetration_region():
    """Spheres 0.5 mm into the plateau: coal distance 0, method 'penetration', centred region."""
    arms = arms_of(sphere_condyles(-0.020, 0.025, -0.0005))
    assert str(arms.method[0]) == "penetration"
    np.testing.assert_allclose(arms.distance[0], 0.0)
    np.testing.assert_allclose(arms.gap_min[0], -0.0005, atol=0.05 * MM)
    assert arms.r_MA[0] == pytest.approx(0.020, abs=0.05 * MM)
    assert arms.r_LA[0] == pytest.approx(0.025, abs=0.05 * MM)
    closest = arms_of(sphere_condyles(-0.020, 0.025, -0.0005), point="closest")  # centroid of coal contacts
    assert str(closest.method[0]) == "penetration"
    assert closest.r_MA[0] == pytest.approx(0.020, abs=1.0 * MM)
    assert closest.r_LA[0] == pytest.approx(0.025, abs=1.0 * MM)


def test_moving_the_lateral_condyle_laterally_increases_r_LA():
    r_l, r_m = [], []
    for shift in (0.0, 0.001, 0.002, 0.003):
        arms = arms_of(sphere_condyles(-0.020, 0.022 + shift, 0.002))
        r_l.append(arms.r_LA[0])
        r_m.append(arms.r_MA[0])
    np.testing.assert_allclose(np.diff(r_l), 0.001, atol=0.05 * MM)
    np.testing.assert_allclose(r_m, r_m[0], atol=0.05 * MM)


def test_bad_inputs_are_errors():
    femur = sphere_condyles(0.02, 0.04, 0.002)  # both "condyles" lateral
    with pytest.raises(UnloaderError, match="straddle"):
        arm_geometry_from_meshes(femur, plateau())
    geo = arm_geometry_from_meshes(sphere_condyles(-0.02, 0.02, 0.002), plateau())
    with pytest.raises(UnloaderError, match="point"):
        contact_arms_from_poses(geo, np.eye(4)[None], point="nearest")
    with pytest.raises(UnloaderError, match="band"):
        contact_arms_from_poses(geo, np.eye(4)[None], band_m=0.0)


# --------------------------------------------------------------------------- shipped models


@pytest.fixture(scope="module")
def shipped():
    """Per shipped trial: model (with meshes), its arm geometry, trial, dynamics, mesh arms."""
    from pipeline.datasets import load_shipped_trial
    from pipeline.dynamics import inverse_dynamics
    from pipeline.model import load_model

    out = {}
    for model, name in (("subject01", "subject01_walk1"), ("lenhart2015", "lenhart2015_overground17")):
        km = load_model(model)
        trial = load_shipped_trial(name, model_coordinates=dict(zip(km.coordinate_names, map(bool, km.rotational))))
        dynamics = inverse_dynamics(trial, km)
        geo = arm_geometry(km)
        arms = mesh_arms_for_dynamics(km, dynamics, geometry=geo)
        out[model] = SimpleNamespace(km=km, geo=geo, trial=trial, dynamics=dynamics, arms=arms,
                                     stance=stance_mask(dynamics.time, trial.events))
    return out


@pytest.mark.parametrize("model", ["subject01", "lenhart2015"])
def test_shipped_arms_are_plausible(shipped, model):
    """Stance means 15–30 mm each (measured: subject01 25.1/28.3 mm, the ×1.21 scaled lenhart
    knee; lenhart2015 20.3/19.7 mm); every stance frame 12–36 mm; no mesh intersection."""
    s = shipped[model]
    summary = s.arms.summary(s.stance)
    for arm in ("r_MA", "r_LA"):
        assert 0.015 < summary[f"{arm}_mean_m"] < 0.030
        assert 0.012 < summary[f"{arm}_min_m"] and summary[f"{arm}_max_m"] < 0.036
    assert summary["frames_penetration"] == 0  # the filtered kinematics keep the bones apart
    assert np.all(s.arms.medial_point[:, 2] < 0) and np.all(s.arms.lateral_point[:, 2] > 0)
    np.testing.assert_allclose(s.arms.gap_min, s.arms.distance, atol=0.1 * MM)  # gap field vs coal (measured 0.06 mm)


@pytest.mark.parametrize("model", ["subject01", "lenhart2015"])
def test_arms_respond_to_the_frontal_dof(shipped, model):
    """Adduction (varus) closes the medial gap and moves both contact points medially."""
    s = shipped[model]
    q = np.tile(s.km.default_configuration(), (5, 1))
    q[:, s.km.joint_index(s.km.frontal_dof)] = np.radians([-4.0, -2.0, 0.0, 2.0, 4.0])
    arms = mesh_contact_arms(s.km, q, geometry=s.geo)
    assert np.all(np.diff(arms.r_MA) > 0) and np.all(np.diff(arms.r_LA) < 0)
    assert np.all(np.diff(arms.gap_min[:, 0]) < 0) and np.all(np.diff(arms.gap_min[:, 1]) > 0)
    assert arms.r_MA[-1] - arms.r_MA[0] > 1.0 * MM  # measured 2.1 (subject01), 1.8 mm (lenhart2015)


def test_moving_the_femur_laterally_increases_r_LA_on_the_mr_meshes(shipped):
    s = shipped["lenhart2015"]
    poses = np.repeat(femur_in_tibia(s.km, s.km.default_configuration()[None], s.geo), 5, axis=0)
    poses[:, 2, 3] += np.array([-2.0, -1.0, 0.0, 1.0, 2.0]) * MM  # along ξ (tibia z)
    arms = contact_arms_from_poses(s.geo, poses)
    assert np.all(np.diff(arms.r_LA) > 0) and np.all(np.diff(arms.r_MA) < 0)


def test_mesh_arms_in_the_contact_stage(shipped):
    """The job's wiring: arms on the loads' time, sources record the mesh-based arms."""
    s = shipped["subject01"]
    loads = knee_loads_from_trial(s.trial, side="r", moment_source="joint_reaction")
    cfg = ContactConfig(arms="mesh")
    with pytest.raises(UnloaderError, match="contact_arms"):
        contact_stage(loads.time, loads.F_axial, loads.M_add, cfg, sources=loads.sources)
    res = contact_stage(loads.time, loads.F_axial, loads.M_add, cfg, **s.arms.contact_inputs(loads.time, loads.sources))
    assert res.sources["arms"].startswith(SOURCE) and "F_axial" in res.sources
    np.testing.assert_allclose(res.r_MA, np.interp(loads.time, s.arms.time, s.arms.r_MA))
    np.testing.assert_allclose(res.MCF + res.LCF - np.abs(res.tissue_force), np.maximum(loads.F_axial, 0.0), atol=1e-9)


def test_compare_arms_on_subject01(shipped):
    """Fixed vs mesh arms on the OpenSim JointReaction loads (fy and mx): the lateral condyle lifts
    off at the peak with either arms, and the lateral soft tissue's tension loads the medial side
    by (M − F r_MA)/(r_MA + r_LA): the wider mesh arms (≈ 54 mm) need less of it than 40 mm."""
    s = shipped["subject01"]
    loads = knee_loads_from_trial(s.trial, side="r", moment_source="joint_reaction")
    fixed, mesh = compare_arms(loads.time, loads.F_axial, loads.M_add, s.arms, stance_mask(loads.time, s.trial.events))
    assert fixed["peak_MCF_N"] > mesh["peak_MCF_N"] + 100.0  # measured 3348 vs 3179 N
    assert fixed["peak_MCF_N"] > np.max(loads.F_axial) + 100.0  # the tissue adds to the medial side
    assert abs(mesh["mean_MCF_N"] - fixed["mean_MCF_N"]) > 20.0


def test_subject01_contact_arms_golden(shipped, update_golden):
    s = shipped["subject01"]
    a, t = s.arms, s.arms.time
    loads = knee_loads_from_trial(s.trial, side="r", moment_source="joint_reaction")
    res = contact_stage(loads.time, loads.F_axial, loads.M_add, ContactConfig(arms="mesh"),
                        **a.contact_inputs(loads.time, loads.sources))
    check_golden(
        "subject01_walk1",
        "contact_arms",
        {
            "r_MA": Quantity(t, a.r_MA, atol=0.02 * MM, unit="m", time_atol=0.02),
            "r_LA": Quantity(t, a.r_LA, atol=0.02 * MM, unit="m", time_atol=0.02),
            "medial_point": Quantity(t, a.medial_point, atol=0.02 * MM, unit="m", time_atol=0.02),
            "lateral_point": Quantity(t, a.lateral_point, atol=0.02 * MM, unit="m", time_atol=0.02),
            "distance": Quantity(t, a.distance, atol=0.002 * MM, unit="m", time_atol=0.02),
            "MCF_mesh": Quantity(res.time, res.MCF, atol=1.0, unit="N", time_atol=0.02),
            "LCF_mesh": Quantity(res.time, res.LCF, atol=1.0, unit="N", time_atol=0.02),
        },
        obtained_by=(
            "pipeline.contact_arms.mesh_arms_for_dynamics on subject01 (scaled lenhart2015 subchondral "
            "meshes) and the dynamics stage's default-filtered subject01_walk1 coordinates; patch "
            "centroid, band 1 mm; MCF/LCF: contact_stage(arms='mesh') on the OpenSim JointReaction "
            "loads. Checked: closed-form plate/sphere tests, gap field = coal distance within 0.1 mm."
        ),
        update=update_golden,
    )


# --------------------------------------------------------------------------- JAM comparison


@pytest.fixture(scope="module")
def jam():
    with h5py.File(JAM, "r") as f:
        force = -f[JAM_BASE + "total_contact_force"][:, 1]
        return SimpleNamespace(
            time=f["time"][:],
            F_axial=force,
            M_add=force * -f[JAM_BASE + "total_center_of_pressure"][:, 2],
            share=f[JAM_BASE + "regional_contact_force/4"][:, 1] / f[JAM_BASE + "total_contact_force"][:, 1],
            area=f[JAM_BASE + "regional_contact_area"][:, 4:6],
        )


def share_errors(jam, r_MA, r_LA):
    medial, _ = distribute(jam.F_axial, jam.M_add, r_MA, r_LA)
    error = medial / jam.F_axial - jam.share
    return float(np.sqrt(np.mean(error**2))), float(np.mean(error))


def test_lenhart2015_mesh_arms_vs_jam(shipped, jam):
    """JAM's walking.h5 is the same overground_17 trial (1.26-2.32 s) simulated by COMAK on the
    smith2019 knee, a different knee model from the lenhart2015 meshes the arms come from, so
    only the overall level is comparable. The lenhart2015 mesh arms (its COMAK kinematics,
    interpolated onto JAM's frames) remove the fixed arms' bias (mean medial-share error +0.2 %
    vs −4.8 %) with patches of JAM's size (1-mm band: 254/158 mm² vs JAM's 296/173 mm²
    medial/lateral, gait-cycle means), but their frame-to-frame variation is not JAM's: RMS
    7.2 % vs 5.2 % for the fixed 40 mm. With a 3-mm band (patches 2.2/2.7× JAM's area) the RMS
    drops to 3.7 %: closer than the fixed arms, but with unphysically large patches."""
    s = shipped["lenhart2015"]
    rms_fixed, bias_fixed = share_errors(jam, 0.020, 0.020)
    rms_mesh, bias_mesh = share_errors(jam, *s.arms.at(jam.time))
    assert rms_fixed == pytest.approx(0.052, abs=0.001) and bias_fixed < -0.04
    assert abs(bias_mesh) < 0.01  # measured +0.002: the bias is gone
    assert rms_mesh < 0.08  # measured 0.072: NOT closer in RMS at the default band
    area = np.array([np.interp(jam.time, s.arms.time, s.arms.patch_area[:, k]) for k in (0, 1)]).T
    ratio = area.mean(axis=0) / jam.area.mean(axis=0)
    assert np.all((0.7 < ratio) & (ratio < 1.3))  # measured 0.86 medial, 0.91 lateral
    wide = mesh_arms_for_dynamics(s.km, s.dynamics, geometry=s.geo, band_m=3e-3)
    rms_wide, _ = share_errors(jam, *wide.at(jam.time))
    assert rms_wide < 0.04 < rms_fixed  # measured 0.037


def test_frame_step_interpolates_between_computed_frames(shipped):
    s = shipped["subject01"]
    q, _, _ = s.km.configuration(dict(zip(s.dynamics.coordinate_names, s.dynamics.q.T)))
    every = s.arms
    third = mesh_contact_arms(s.km, q, time=s.dynamics.time, geometry=s.geo, frame_step=3)
    kept = np.r_[np.arange(0, len(q), 3), len(q) - 1]
    np.testing.assert_allclose(third.r_MA[kept], every.r_MA[kept], atol=1e-12)
    np.testing.assert_allclose(third.lateral_point[kept], every.lateral_point[kept], atol=1e-12)
    assert np.max(np.abs(third.r_LA - every.r_LA)) < 2.5 * MM  # measured 1.8 mm
    with pytest.raises(UnloaderError, match="frame_step"):
        mesh_contact_arms(s.km, q[:2], geometry=s.geo, frame_step=0)
