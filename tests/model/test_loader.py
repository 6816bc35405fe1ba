"""Shipped models: loading, meshes, knee frame, brace and the contact geometry."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from _model_refs import reference

from pipeline.errors import UnloaderError
from pipeline.model import BraceConfig, frontal_inertia, load_model
from pipeline.model.meshes import condyle_contact_points, condyle_geometry
from pipeline.paths import data_dir


@pytest.mark.parametrize("name, frontal, tibia", [("subject01", "knee_adduction_r", "tibia_r"),
                                                  ("lenhart2015", "knee_add_r", "tibia_proximal_r")])
def test_shipped_model_resolves_all_meshes(shipped, name, frontal, tibia):
    km = shipped[name]
    assert km.knee.frontal_dof == frontal and km.knee.tibia_body == tibia
    assert km.visual_model.ngeoms >= 6 and km.collision_model.ngeoms == 4  # femur + tibia surface, both knees
    shapes = [o.name for o in km.visual_model.geometryObjects if not o.meshPath]
    assert shapes == ["brace_upper_cuff_visual", "brace_lower_cuff_visual", "brace_hinge_visual"]  # drawn, not meshes
    for obj in list(km.visual_model.geometryObjects) + list(km.collision_model.geometryObjects):
        if obj.meshPath:
            assert Path(obj.meshPath).is_file()
            assert Path(obj.meshPath).is_relative_to(data_dir("models") / name)


def test_missing_mesh_names_the_file(tmp_path):
    copy = tmp_path / "subject01"
    shutil.copytree(data_dir("models") / "subject01", copy)
    (copy / "meshes" / "tibia_r.stl").unlink()
    with pytest.raises(UnloaderError, match="tibia_r.stl"):
        load_model(copy / "subject01.urdf")
    km = load_model(copy / "subject01.urdf", geometry=False)  # kinematics need no meshes
    assert km.visual_model is None


def test_missing_sidecar_and_unknown_model(tmp_path):
    urdf = tmp_path / "x.urdf"
    shutil.copy(data_dir("models") / "subject01" / "subject01.urdf", urdf)
    with pytest.raises(UnloaderError, match="sidecar"):
        load_model(urdf)
    with pytest.raises(UnloaderError, match="shipped"):
        load_model("no_such_model")


def test_added_knee_adduction_dof(shipped):
    km = shipped["subject01"]
    assert km.added_dofs == ["knee_adduction_r", "knee_adduction_l"] and km.model.nq == 29
    # Prescribing 2° of adduction rotates the tibia about its antero-posterior axis (x)
    # through the knee reference point (the tibia origin): the origin stays, the ankle moves.
    coords = np.zeros((1, len(km.dof_names)))
    coords[0, km.dof_names.index("knee_adduction_r")] = np.deg2rad(2.0)
    q, _, _ = km.configuration(coords)
    data = km.data()
    pin.framesForwardKinematics(km.model, data, q[0])
    tibia = data.oMf[km.body_frame("tibia_r")].copy()
    talus = data.oMf[km.body_frame("talus_r")].translation.copy()
    pin.framesForwardKinematics(km.model, data, km.configuration(coords[:, :-2])[0][0])
    np.testing.assert_allclose(tibia.translation, data.oMf[km.body_frame("tibia_r")].translation, atol=1e-12)
    shift = talus - data.oMf[km.body_frame("talus_r")].translation
    assert np.linalg.norm(shift) == pytest.approx(0.4251 * np.deg2rad(2.0), rel=0.01)
    assert abs(shift[0]) < 1e-12  # rotation about x moves nothing along x


def test_knee_frame_and_contact_points(shipped):
    for km in shipped.values():
        knee = km.knee
        assert knee.intercondylar_distance == pytest.approx(0.040)  # Lerner et al. 2015
        data = km.data()
        pin.framesForwardKinematics(km.model, data, km.default_configuration())
        ref = data.oMf[km.knee_frame_id]
        medial = data.oMf[km.model.getFrameId("knee_contact_medial")].translation
        # Right knee: the medial point lies toward the body's midline (−z in ground at neutral).
        assert (medial - ref.translation)[2] == pytest.approx(-0.020)


def test_brace_mass_only_when_enabled(shipped):
    ref = reference("subject01_inverse_dynamics.npz")
    plain = load_model("subject01", brace=False, geometry=False)
    heavy = load_model("subject01", brace=BraceConfig(include_mass=True), geometry=False)
    assert sum(i.mass for i in heavy.model.inertias) == pytest.approx(72.6 + 0.35 + 0.30 + 0.15)
    assert sum(i.mass for i in shipped["subject01"].model.inertias) == pytest.approx(72.6)
    q, v, a = plain.configuration(ref["coordinates"][:1], ref["speeds"][:1], ref["accels"][:1])
    tau_plain = pin.rnea(plain.model, plain.data(), q[0], v[0], a[0])
    tau_heavy = pin.rnea(heavy.model, heavy.data(), q[0], v[0], a[0])
    knee = plain.joint_index("knee_angle_r")
    assert abs(tau_heavy[knee] - tau_plain[knee]) > 1e-3
    for part in ("brace_upper_cuff", "brace_lower_cuff", "brace_hinge"):
        assert shipped["subject01"].model.existFrame(part)
    # The frontal-plane hinge's hard stops (±4°, paper section 2.3) are its position limits.
    braced = shipped["subject01"].model
    i = shipped["subject01"].joint_index("knee_adduction_r")
    assert braced.upperPositionLimit[i] == pytest.approx(np.deg2rad(4.0))
    assert plain.model.upperPositionLimit[i] == pytest.approx(0.5)


def test_frontal_inertia(shipped):
    # Expected by hand (parallel-axis theorem) for subject01 at the default pose: knee point
    # in femur_r = (tx(0), ty(0), 0) from the knee splines; femur m = 8.984 kg, COM
    # (0, -0.195031, 0), Ixx = 0.129331, Iyy = 0.0339024; upper cuff 0.35 kg at +0.15 m on η
    # (shell r = 0.06, h = 0.12); hinge 0.15 kg point mass at 0.06 m lateral.
    km = shipped["subject01"]
    coupled = {c["joint"]: c for c in km.sidecar["coupled"]}
    from pipeline.model.coupling import function_from_dict

    tx0 = float(function_from_dict(coupled["knee_r_translation_x"]["function"]).value(0.0))
    ty0 = float(function_from_dict(coupled["knee_r_translation_y"]["function"]).value(0.0))
    m, dy = 8.98403823076288, ty0 + 0.195031
    cuff_t = 0.35 * (0.06**2 / 2 + 0.12**2 / 12)
    I_zeta, I_eta, I_xi = frontal_inertia(km)
    assert I_zeta == pytest.approx(0.129331 + m * dy**2 + cuff_t + 0.35 * 0.15**2 + 0.15 * 0.06**2, rel=1e-9)
    assert I_eta == pytest.approx(0.0339024 + m * tx0**2 + 0.35 * 0.06**2 + 0.15 * 0.06**2, rel=1e-9)
    assert I_xi > I_eta


def test_condyle_contact_points(shipped):
    km = shipped["lenhart2015"]
    ref = reference("lenhart2015_body_origins.npz")
    q, _, _ = km.configuration(ref["coordinates"][::40])
    geometry = condyle_geometry(km)
    medial, lateral = condyle_contact_points(km, q, geometry)
    assert medial["femur_point"].shape == (len(q), 3)
    # Medial points lie on the medial side: negative ξ in the knee frame.
    data = km.data()
    for k in range(len(q)):
        pin.framesForwardKinematics(km.model, data, q[k])
        knee = data.oMf[km.knee_frame_id]
        assert knee.actInv(medial["femur_point"][k])[2] < 0 < knee.actInv(lateral["femur_point"][k])[2]
        # Within 25 mm of the plateau; where apart, the gap is the distance of the two points.
        assert medial["distance"][k] < 0.025 and lateral["distance"][k] < 0.025
        gap = np.linalg.norm(medial["femur_point"][k] - medial["tibia_point"][k])
        if medial["distance"][k] > 0:
            assert gap == pytest.approx(medial["distance"][k], abs=1e-6)
        else:
            assert medial["penetration"][k] > 0


def test_carrier_dofs(shipped):
    # lenhart2015's left leg coordinates drive only splines: they get massless leaf carriers.
    assert shipped["lenhart2015"].carrier_dofs == ["knee_flex_l", "ankle_flex_l", "subt_angle_l", "mtp_angle_l"]
    km = shipped["subject01"]
    assert km.carrier_dofs == []
    q = km.default_configuration()
    a = pin.aba(km.model, km.data(), q, np.zeros(km.model.nv), np.zeros(km.model.nv))
    assert np.all(np.isfinite(a))  # subject01's chains are ABA-safe (massless links only inside chains)


@pytest.mark.parametrize("name", ["subject01", "lenhart2015"])
def test_configuration_scatter_equals_the_columns_by_index(name):
    """configuration_and_slopes (runs of columns copied as slices) puts every coordinate, added DOF
    and coupled joint where dof_index and the coupling say, for coordinate-wide, DOF-wide and
    mapping inputs: equal to the bit to a column-by-column fill."""
    from pipeline.model.coupling import evaluate

    km = load_model(name, geometry=False)
    rng = np.random.default_rng(4)
    n_c, n_d, n = len(km.coordinate_names), len(km.dof_names), 40
    defaults = np.concatenate([km.defaults, np.zeros(len(km.added_dofs))])
    for width in (n_c, n_d):
        th, vd, ad = (rng.uniform(-0.8, 0.8, (n, width)) for _ in range(3))
        q, v, a, slopes = km.configuration_and_slopes(th, vd, ad)
        full = [np.hstack([x, np.tile(fill[n_c:], (n, 1))]) if width == n_c else x
                for x, fill in ((th, defaults), (vd, np.zeros(n_d)), (ad, np.zeros(n_d)))]
        ref = [np.zeros((n, km.model.nq)) for _ in range(3)]
        for col, index in enumerate(km._dof_index):
            for r, x in zip(ref, full):
                r[:, index] = x[:, col]
        for k, c in enumerate(km._coupled):
            x, xd, xdd = (f[:, c.coordinate] for f in full)
            value, d1, d2 = evaluate(c.function, x)
            ref[0][:, c.idx], ref[1][:, c.idx], ref[2][:, c.idx] = value, d1 * xd, d2 * xd**2 + d1 * xdd
            assert np.array_equal(slopes[:, k], d1)
        for got, want in zip((q, v, a), ref):
            assert np.array_equal(got, want)
            assert got.flags.c_contiguous  # each frame's q contiguous: what pin.rnea and the batched RNEA read
    mapping = {km.coordinate_names[0]: np.full(3, 0.25)}
    q, v, _ = km.configuration(mapping)
    assert q[:, km._dof_index[0]].tolist() == [0.25] * 3
    np.testing.assert_array_equal(q[:, km._dof_index[1:n_c]], np.tile(km.defaults[1:], (3, 1)))
    assert not v.any()
