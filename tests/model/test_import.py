"""import_osim: structure of the URDF + sidecar for both OpenSim models and file formats."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from _model_refs import OSIM, REFERENCE, reference

from pipeline.errors import UnloaderError
from pipeline.model import import_osim, load_model
from pipeline.model.osim import read_osim

# Coupled joints: Gait2354's knees translate by splines of the knee angle (x and y each);
# lenhart2015's left leg is driven by splines (knee_l: 6 axes, ankle_l, subtalar_l, mtp_l).
EXPECTED = {
    # name: (n coordinates, n coupled joints, total mass kg)
    "subject01": (23, 4, 72.6),  # 72.6 kg: OpenSim 4.6 Model.getTotalMass (model_summary.json)
    "lenhart2015": (52, 9, 62.0),  # 62.0 kg: sum of the .osim's body masses (SOURCES.md: 62 kg)
}


@pytest.mark.parametrize("name", ["subject01", "lenhart2015"])
def test_structure(imported, name):
    km = imported[name]
    n_coords, n_coupled, mass = EXPECTED[name]
    assert len(km.coordinate_names) == n_coords
    assert len(km.sidecar["coupled"]) == n_coupled
    assert km.model.nq == km.model.nv == n_coords + n_coupled  # every joint is 1-DOF
    assert sum(i.mass for i in km.model.inertias) == pytest.approx(mass, abs=1e-9)
    # Coordinate names and order are OpenSim's (CoordinateSet order, from OpenSim 4.6).
    assert km.coordinate_names == list(reference(f"{name}_body_origins.npz")["coordinate_names"])
    for c in km.coordinate_names:
        assert km.model.existJointName(c)
    np.testing.assert_allclose(km.model.gravity.linear, [0.0, -9.80665, 0.0], atol=1e-12)


def test_body_inertias_match_opensim(imported):
    # Expected: OpenSim 4.6 body mass, COM and inertia about the COM (model_summary.json).
    summary = json.loads((REFERENCE / "gait2354_model_summary_opensim46.json").read_text())
    km = imported["subject01"]
    osim = read_osim(OSIM["subject01"])
    for body, spec in summary["bodies_all"].items():
        b = osim.body(body)
        assert b.mass == pytest.approx(spec["mass"], rel=1e-12)
        np.testing.assert_allclose(b.com, spec["com"], atol=1e-12)
        np.testing.assert_allclose(b.inertia, spec["inertia_Ixx_Iyy_Izz_Ixy_Ixz_Iyz_about_com_in_body_frame"], atol=1e-12)
        assert km.body_frame(body) >= 0


def test_rotational_flags_and_ranges(imported):
    km = imported["subject01"]
    rot = dict(zip(km.coordinate_names, km.rotational))
    assert rot["knee_angle_r"] and rot["pelvis_tilt"] and not rot["pelvis_tx"]
    knee = km.coordinate_names.index("knee_angle_r")
    np.testing.assert_allclose(km.ranges[knee], [-2.0943951, 0.17453293])


def test_sidecar_holds_opensim_functions(tmp_path):
    urdf = import_osim(OSIM["subject01"], tmp_path, name="s01")
    sidecar = json.loads((tmp_path / "s01.sidecar.json").read_text())
    assert urdf == tmp_path / "s01.urdf"
    coupled = {c["joint"]: c for c in sidecar["coupled"]}
    tx = coupled["knee_r_translation_x"]
    assert tx["coordinate"] == "knee_angle_r" and tx["function"]["type"] == "MultiplierFunction"
    assert tx["function"]["scale"] == 1.14724
    assert tx["function"]["function"]["x"][0] == -2.0944
    assert sidecar["bodies"]["tibia_r"]["link"] == "tibia_r"
    assert sidecar["gravity"] == [0.0, -9.80665, 0.0]


def test_pelvis_keeps_six_one_dof_joints(imported):
    km = imported["subject01"]
    for c in ("pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation"):
        j = km.model.joints[km.model.getJointId(c)]
        assert j.nq == 1 and j.nv == 1


def test_lenhart_negated_flexion_axis(imported):
    # knee_flex_r drives rotation1 (z) by LinearFunction(-1, 0): the joint turns about -z.
    km = imported["lenhart2015"]
    j = km.model.joints[km.model.getJointId("knee_flex_r")]
    assert j.shortname() == "JointModelRevoluteUnaligned"
    np.testing.assert_allclose(j.extract().axis, [0.0, 0.0, -1.0])


OPENSIM3 = """<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="30000"><Model name="pendulum">
<gravity>0 -9.81 0</gravity>
<BodySet><objects>
<Body name="ground"><mass>0</mass><mass_center>0 0 0</mass_center>
 <inertia_xx>0</inertia_xx><inertia_yy>0</inertia_yy><inertia_zz>0</inertia_zz>
 <inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz><inertia_yz>0</inertia_yz></Body>
<Body name="link"><mass>2</mass><mass_center>0 -0.5 0</mass_center>
 <inertia_xx>0.1</inertia_xx><inertia_yy>0.01</inertia_yy><inertia_zz>0.1</inertia_zz>
 <inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz><inertia_yz>0</inertia_yz>
 <Joint><CustomJoint name="swing">
  <parent_body>ground</parent_body>
  <location_in_parent>0 1 0</location_in_parent><orientation_in_parent>0 0 0</orientation_in_parent>
  <location>0 0.1 0</location><orientation>0 0 0</orientation>
  <CoordinateSet><objects><Coordinate name="theta"><motion_type>rotational</motion_type>
   <default_value>0</default_value><range>-3 3</range></Coordinate></objects></CoordinateSet>
  <SpatialTransform>
   <TransformAxis name="rotation1"><coordinates>theta</coordinates><axis>0 0 1</axis>
    <function><LinearFunction><coefficients>1 0</coefficients></LinearFunction></function></TransformAxis>
   <TransformAxis name="rotation2"><coordinates></coordinates><axis>0 1 0</axis>
    <function><Constant><value>0</value></Constant></function></TransformAxis>
   <TransformAxis name="rotation3"><coordinates></coordinates><axis>1 0 0</axis>
    <function><Constant><value>0</value></Constant></function></TransformAxis>
   <TransformAxis name="translation1"><coordinates></coordinates><axis>1 0 0</axis>
    <function><Constant><value>0.2</value></Constant></function></TransformAxis>
   <TransformAxis name="translation2"><coordinates></coordinates><axis>0 1 0</axis>
    <function><Constant><value>0</value></Constant></function></TransformAxis>
   <TransformAxis name="translation3"><coordinates></coordinates><axis>0 0 1</axis>
    <function><Constant><value>0</value></Constant></function></TransformAxis>
  </SpatialTransform></CustomJoint></Joint></Body>
</objects></BodySet></Model></OpenSimDocument>
"""


def test_opensim3_format(tmp_path):
    # Expected by hand: the joint frame F is at (0, 1, 0) + constant translation (0.2, 0, 0);
    # the body origin is 0.1 m below M (location = (0, 0.1, 0) in the body), so at θ = 90°
    # (about z) the origin is at F + Rz(90°)·(0, −0.1, 0) = (0.2 + 0.1, 1, 0).
    path = tmp_path / "pendulum.osim"
    path.write_text(OPENSIM3)
    km = load_model(path, brace=False, geometry=False)
    assert km.coordinate_names == ["theta"] and km.gravity.tolist() == [0.0, -9.81, 0.0]
    q, _, _ = km.configuration([[np.pi / 2]])
    data = km.data()
    pin.framesForwardKinematics(km.model, data, q[0])
    np.testing.assert_allclose(data.oMf[km.body_frame("link")].translation, [0.3, 1.0, 0.0], atol=1e-12)
    assert sum(i.mass for i in km.model.inertias) == pytest.approx(2.0)


def test_bad_inputs_raise_unloader_error(tmp_path):
    with pytest.raises(UnloaderError, match="not found"):
        import_osim(tmp_path / "missing.osim", tmp_path)
    bad = tmp_path / "bad.osim"
    bad.write_text("<OpenSimDocument><Model name='x'><BodySet>")
    with pytest.raises(UnloaderError, match="not valid XML") as err:
        import_osim(bad, tmp_path)
    assert "bad.osim" in str(err.value)
    loop = tmp_path / "loop.osim"
    loop.write_text(OPENSIM3.replace("<parent_body>ground</parent_body>", "<parent_body>nowhere</parent_body>"))
    with pytest.raises(UnloaderError, match="nowhere"):
        import_osim(loop, tmp_path)


@pytest.mark.parametrize("name", ["subject01", "lenhart2015"])
def test_motion_types_match_opensim(imported, name):
    # Expected: Coordinate.getMotionType() from OpenSim 4.6 (1 rotational, 2 translational,
    # 3 coupled). lenhart2015's left-leg coordinates act only through splines: coupled, and
    # OpenSim leaves them unconverted in .mot files, so they must not be 'rotational'.
    ref = reference(f"{name}_body_origins.npz")
    names = {1: "rotational", 2: "translational", 3: "coupled"}
    expected = [names[int(t)] for t in ref["motion_types"]]
    got = [c["motion_type"] for c in imported[name].sidecar["coordinates"]]
    assert got == expected
    assert list(imported[name].rotational) == [t == "rotational" for t in expected]


def test_import_with_geometry_dirs(tmp_path):
    # lenhart2015.osim names 'lenhart2015-R-patella-bone.stl' on patella_r: found in the given
    # folder, it is converted into out_dir/meshes and the URDF loads with that visual.
    from pipeline.paths import data_dir

    geometry = tmp_path / "Geometry"
    geometry.mkdir()
    shutil.copy(data_dir("models") / "lenhart2015/meshes/lenhart2015_patella_bone.stl",
                geometry / "lenhart2015-R-patella-bone.stl")
    urdf = import_osim(OSIM["lenhart2015"], tmp_path / "lh", geometry_dirs=[geometry])
    assert (tmp_path / "lh/meshes/lenhart2015-R-patella-bone.stl").is_file()
    km = load_model(urdf, brace=False)
    objects = {Path(o.meshPath).name: o for o in km.visual_model.geometryObjects}
    assert km.model.frames[objects["lenhart2015-R-patella-bone.stl"].parentFrame].name == "patella_r"
    knee = {p for p in objects if p.startswith("knee_")}
    assert knee == {f"knee_{k}_{s}.stl" for s in "rl" for k in (
        "femur_subchondral", "tibia_subchondral", "tibia_cartilage", "fibula_bone")}  # the MR knee surfaces
    # every other mesh comes from the shipped display fallback (models/geometry), none is invented
    from pipeline.model.urdf import shipped_geometry_dir

    shipped = {p.name for p in shipped_geometry_dir().glob("*.stl")}
    others = set(objects) - {"lenhart2015-R-patella-bone.stl"} - knee
    assert others and others <= shipped and "femur_l.stl" in others


@pytest.mark.parametrize("model_name, stem", [("Rajagopal_no_arms-scaled_x0.osim", "Rajagopal_no_arms-scaled_x0"),
                                              ("subject.v2", "subject.v2"), ("../../escape me", "escape_me")])
def test_imported_file_names_keep_the_whole_model_name(tmp_path, capsys, model_name, stem):
    """The model's name names the files in full (dots kept, a trailing .osim dropped), never a path
    outside the output folder, and the CLI names the sidecar it wrote."""
    from pipeline.cli import main

    text = OSIM["subject01"].read_text().replace('<Model name="subject01">', f'<Model name="{model_name}">', 1)
    osim = tmp_path / "Rajagopal_no_arms-scaled_x0.osim"
    osim.write_text(text)
    assert main(["import-osim", str(osim), "-o", str(tmp_path / "out")]) == 0
    written = sorted(p.name for p in (tmp_path / "out").iterdir() if p.is_file())
    assert written == [f"{stem}.sidecar.json", f"{stem}.urdf"]
    assert capsys.readouterr().out.strip().endswith(f"and {stem}.sidecar.json")
    assert load_model(tmp_path / "out" / f"{stem}.urdf", geometry=True).knee.joint_name == "knee_r"
