"""The braced knee found from each model family's structure, its frame from the joint, both sides.

crocoddyl-style: :class:`KneeCase` holds the checks, one subclass per model family × side states
what a biomechanist reads off the .osim (joint, thigh and shank bodies, flexion and adduction
coordinates). The expected values come from the .osim files, not from the code under test:
the reference point and axes are checked against the joint's child frame read by
:func:`pipeline.model.osim.read_osim`, the flexion coordinate by moving it (Pinocchio FK) and
seeing the tibia turn about ξ, the medial/lateral labels by the distance from the mid-plane.
"""

from __future__ import annotations

import json
import shutil
from functools import lru_cache

import numpy as np
import pinocchio as pin
import pytest
from _model_refs import ROOT

from pipeline.errors import UnloaderError
from pipeline.model import load_model
from pipeline.model.knee import ModelConfig, find_knees
from pipeline.model.meshes import condyle_contact_points
from pipeline.model.osim import read_osim
from pipeline.paths import data_dir

MIRROR = np.diag([1.0, 1.0, -1.0])
OSIM = {
    "subject01": ROOT / "datasets/subject01/subject01_simbody.osim",
    "lenhart2015": ROOT / "datasets/lenhart2015/lenhart2015.osim",
    "gait2392": ROOT / "datasets/gait2392/subject01_gait2392.osim",
    "rajagopal_walk": ROOT / "datasets/rajagopal_walk/subject_walk_scaled.osim",
    "walk_armless": ROOT / "datasets/walk_armless/subject_walk_armless_18musc.osim",
}


@lru_cache(maxsize=None)
def _model(model: str, side: str):
    """Shipped models by name, the others imported from their .osim (with the MR knee meshes)."""
    return load_model(model if model in ("subject01", "lenhart2015") else OSIM[model], side=side)


class KneeCase:
    model: str
    side: str
    joint: str
    femur: str
    tibia: str
    flexion: str
    frontal: str | None

    @pytest.fixture
    def km(self):
        return _model(self.model, self.side)

    def test_knee_found_by_structure(self, km):
        knee = km.knee
        assert (knee.side, knee.joint_name, knee.femur_body, knee.tibia_body) == (self.side, self.joint, self.femur, self.tibia)
        assert (knee.flexion_coordinate, knee.frontal_dof) == (self.flexion, self.frontal)
        assert knee.lateral_sign == (1.0 if self.side == "r" else -1.0)

    def test_frame_is_the_joints_child_frame(self, km):
        joint = next(j for j in read_osim(OSIM[self.model]).joints if j.name == self.joint)
        assert joint.child == self.tibia
        np.testing.assert_allclose(km.knee.reference_point, joint.child_offset.p, atol=1e-12)
        axes = km.knee.axes  # rows ζ, η, ξ
        np.testing.assert_allclose(axes @ axes.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(axes) == pytest.approx(1.0)
        # each knee axis is one of the joint frame's axes (up to sign)
        np.testing.assert_allclose(np.sort(np.abs(axes @ joint.child_offset.R), axis=1), [[0, 0, 1]] * 3, atol=1e-12)
        # anatomical roles: ζ anterior, η proximal, ξ to the subject's right (OpenSim tibia axes x, y, z)
        assert axes[0, 0] > 0.9 and axes[1, 1] > 0.9 and axes[2, 2] > 0.9
        tibia = km.model.frames[km.body_frame(self.tibia)].placement
        in_tibia = tibia.inverse() * km.model.frames[km.knee_frame_id].placement  # the Pinocchio frame
        np.testing.assert_allclose(in_tibia.rotation, axes.T, atol=1e-12)
        np.testing.assert_allclose(in_tibia.translation, joint.child_offset.p, atol=1e-12)

    def test_flexion_turns_the_tibia_about_the_medio_lateral_axis(self, km):
        """Moving the flexion coordinate by 1 mrad turns the tibia relative to the femur about ξ."""
        q0 = km.default_configuration()
        coords = dict(zip(km.coordinate_names, km.defaults))
        coords[km.knee.flexion_coordinate] = coords[km.knee.flexion_coordinate] + 1e-3
        q1 = km.configuration({k: np.array([v]) for k, v in coords.items()})[0][0]
        data = km.data()
        relative = []
        for q in (q0, q1):
            pin.framesForwardKinematics(km.model, data, q)
            relative.append(data.oMf[km.body_frame(km.knee.femur_body)].inverse() * data.oMf[km.knee_frame_id])
        turn = pin.log3(relative[0].rotation.T @ relative[1].rotation)  # in the knee frame (ζ, η, ξ)
        # coupled knees also rotate axially and ab/adduct: lenhart2015 left 0.958, walker knees 0.935
        assert abs(turn[2]) / np.linalg.norm(turn) > 0.9

    def test_lateral_point_lies_away_from_the_mid_plane(self, km):
        data = km.data()
        pin.framesForwardKinematics(km.model, data, km.default_configuration())
        pelvis_z = data.oMf[km.body_frame("pelvis")].translation[2]
        medial = data.oMf[km.model.getFrameId("knee_contact_medial")].translation[2] - pelvis_z
        lateral = data.oMf[km.model.getFrameId("knee_contact_lateral")].translation[2] - pelvis_z
        assert abs(lateral) - abs(medial) == pytest.approx(0.040, abs=2e-3)  # 40 mm apart, across the leg
        assert np.sign(lateral) == (1 if self.side == "r" else -1)

    def test_mr_surfaces_sit_on_the_knee(self, km):
        """The registered (and, left, mirrored) MR surfaces are a cartilage thickness apart at the
        default pose: 1-6 mm for both condyles (lenhart2015 as given: 2.7 and 3.5 mm)."""
        medial, lateral = condyle_contact_points(km, km.default_configuration()[None])
        assert 0.001 < medial["distance"][0] < 0.006 and 0.001 < lateral["distance"][0] < 0.006
        data = km.data()
        pin.framesForwardKinematics(km.model, data, km.default_configuration())
        knee = data.oMf[km.knee_frame_id]
        xi = [(knee.actInv(p["tibia_point"][0]))[2] * km.knee.lateral_sign for p in (medial, lateral)]
        assert xi[0] < 0 < xi[1]  # the medial condyle's contact on the medial side, and vice versa



class LeftKneeCase(KneeCase):
    def test_left_is_the_mirror_of_the_right(self):
        right, left = _model(self.model, "r").knee, _model(self.model, "l").knee
        if self.model == "lenhart2015":  # a 6-DOF right knee, a spline-coupled left one: same frames only
            np.testing.assert_allclose(left.axes, right.axes, atol=1e-12)
            return
        np.testing.assert_allclose(left.reference_point, MIRROR @ right.reference_point, atol=1e-9)
        np.testing.assert_allclose(left.axes[:2], right.axes[:2] @ MIRROR, atol=1e-9)  # ζ, η mirrored
        np.testing.assert_allclose(left.axes[2], -(MIRROR @ right.axes[2]), atol=1e-9)  # ξ still to the right
        np.testing.assert_allclose(left.lateral_point, MIRROR @ right.lateral_point, atol=1e-9)


class TestSubject01Right(KneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "subject01", "r", "knee_r", "femur_r", "tibia_r", "knee_angle_r", "knee_adduction_r"


class TestSubject01Left(LeftKneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "subject01", "l", "knee_l", "femur_l", "tibia_l", "knee_angle_l", "knee_adduction_l"


class TestLenhart2015Right(KneeCase):
    model, side, joint, femur, tibia, flexion, frontal = ("lenhart2015", "r", "knee_r", "femur_distal_r", "tibia_proximal_r",
                                                          "knee_flex_r", "knee_add_r")


class TestLenhart2015Left(LeftKneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "lenhart2015", "l", "knee_l", "femur_l", "tibia_l", "knee_flex_l", "knee_adduction_l"


class TestGait2392Right(KneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "gait2392", "r", "knee_r", "femur_r", "tibia_r", "knee_angle_r", None


class TestGait2392Left(LeftKneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "gait2392", "l", "knee_l", "femur_l", "tibia_l", "knee_angle_l", None


class TestRajagopalWalkRight(KneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "rajagopal_walk", "r", "walker_knee_r", "femur_r", "tibia_r", "knee_angle_r", None


class TestRajagopalWalkLeft(LeftKneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "rajagopal_walk", "l", "walker_knee_l", "femur_l", "tibia_l", "knee_angle_l", None


class TestWalkArmlessRight(KneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "walk_armless", "r", "walker_knee_r", "femur_r", "tibia_r", "knee_angle_r", None


class TestWalkArmlessLeft(LeftKneeCase):
    model, side, joint, femur, tibia, flexion, frontal = "walk_armless", "l", "walker_knee_l", "femur_l", "tibia_l", "knee_angle_l", None


# -- overrides and the one-line error ------------------------------------------------------
def _sidecar(name="subject01"):
    return json.loads((data_dir("models") / name / f"{name}.sidecar.json").read_text())


def test_override_names_the_knee_joint_and_bodies():
    knees = find_knees(_sidecar("lenhart2015"), ModelConfig(knee_joint_r="knee_r", tibia_body_r="tibia_r"))
    knee = knees["r"]
    assert (knee["joint_name"], knee["femur_body"], knee["tibia_body"]) == ("knee_r", "femur_distal_r", "tibia_r")
    # tibia_r is welded below tibia_proximal_r: the joint frame expressed in tibia_r
    weld = next(j for j in read_osim(OSIM["lenhart2015"]).joints if j.name == "tibia_tibia_proximal_r")
    np.testing.assert_allclose(knee["reference_point_in_tibia"], -weld.parent_offset.p, atol=1e-12)
    assert find_knees(_sidecar(), ModelConfig(tibia_body_l="tibia_l"))["l"]["joint_name"] == "knee_l"


def test_override_of_a_missing_joint_is_one_line():
    with pytest.raises(UnloaderError, match=r"knee_joint_r = 'no_knee'.*no such joint"):
        find_knees(_sidecar(), ModelConfig(knee_joint_r="no_knee"))


def test_no_knee_names_what_was_looked_for_and_the_override(tmp_path):
    copy = tmp_path / "subject01"
    shutil.copytree(data_dir("models") / "subject01", copy)
    sidecar = json.loads((copy / "subject01.sidecar.json").read_text())
    sidecar["joints"] = [j for j in sidecar["joints"] if not j["name"].endswith("_l")]  # a one-legged model
    (copy / "subject01.sidecar.json").write_text(json.dumps(sidecar))
    assert load_model(copy / "subject01.urdf", geometry=False).knee.side == "r"
    with pytest.raises(UnloaderError) as err:
        load_model(copy / "subject01.urdf", geometry=False, side="l")
    message = str(err.value)
    assert "\n" not in message and "no left knee" in message and "[model] knee_joint_l" in message


@pytest.mark.parametrize("model", ["subject01", "lenhart2015"])
def test_imported_and_shipped_models_have_the_same_knees(model):
    """Issue #11: the imported lenhart2015 got a guessed knee frame (7 % higher peak MCF than the
    shipped one). Found by structure, the .osim's knees are the shipped model's, both sides."""
    imported, shipped = load_model(OSIM[model], geometry=False), load_model(model, geometry=False)
    for side in "rl":
        a, b = imported.knees[side], shipped.knees[side]
        assert (a.joint_name, a.femur_body, a.tibia_body, a.flexion_coordinate) == (b.joint_name, b.femur_body, b.tibia_body, b.flexion_coordinate)
        for name in ("reference_point", "axes", "medial_point", "lateral_point"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-12)
