"""The braced leg's hip flexion, hip adduction and ankle coordinates found from the model's tree.

The compressive-force estimate needs the leg's hip and ankle moments. They were matched by the
OpenSim names (``hip_flex*_<s>``, ``ankle_(angle|flex)*_<s>``), so a model whose coordinates are
called otherwise (``hip_flexion_left``, Visual3D-style ``LeftHipFlexion``) was refused although
its knee is found by structure. Here the Gait2392 model and its IK get Visual3D-style names for
every hip and ankle coordinate of both legs: the compressive force must be the original's, the
same columns found by the joints' axes, for either braced knee; and a leg without an ankle
rotation is refused naming the model file and what is missing.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from pipeline.config import default_config
from pipeline.dynamics import inverse_dynamics
from pipeline.errors import UnloaderError
from pipeline.job import _contact, _load_trial, config_for, load_checked_model, shipped_spec
from pipeline.knee_compression import leg_coordinates, leg_moment_columns
from pipeline.model.loader import load_model

SOURCE = Path(__file__).resolve().parents[2] / "datasets" / "gait2392"
SIDE_WORD = {"r": "Right", "l": "Left"}
# Gait2392's hip and ankle coordinates → names no OpenSim-name pattern matches
RENAMED = {f"{old}_{s}": f"{SIDE_WORD[s]}{new}" for s in "rl" for old, new in (
    ("hip_flexion", "HipFlexion"), ("hip_adduction", "HipAdduction"), ("hip_rotation", "HipRotation"),
    ("ankle_angle", "AnkleFlexion"))}


def _renamed(text: str) -> str:
    return re.sub(r"\b(" + "|".join(RENAMED) + r")\b", lambda m: RENAMED[m.group(1)], text)


def _renamed_copy(folder: Path) -> dict[str, Path]:
    """The Gait2392 model, IK and GRF in ``folder`` with the hip and ankle coordinates renamed in the
    .osim (its coordinates, joint axes, muscle path points) and in the IK's column labels."""
    folder.mkdir(parents=True, exist_ok=True)
    osim = folder / "renamed.osim"
    osim.write_text(_renamed((SOURCE / "subject01_gait2392.osim").read_text()))
    lines = (SOURCE / "subject01_walk1_ik.mot").read_text().splitlines(keepends=True)
    labels = next(k for k, line in enumerate(lines) if line.strip().lower() == "endheader") + 1
    lines[labels] = _renamed(lines[labels])
    (folder / "walk_ik.mot").write_text("".join(lines))
    for name in ("subject01_walk1_grf.mot", "subject01_walk1_grf.xml"):
        shutil.copy(SOURCE / name, folder / name)
    return {"model": str(osim), "kinematics": folder / "walk_ik.mot", "external_loads": folder / "subject01_walk1_grf.xml"}


@lru_cache(maxsize=None)
def _renamed_files(root: str) -> dict[str, Path]:
    return _renamed_copy(Path(root) / "gait2392_renamed")


def _compressive_force(spec):
    """The job's contact stage (the path a run takes) on ``spec``: its F_axial, N, and the model."""
    config = config_for(spec, default_config())
    kmodel = load_checked_model(spec.model, geometry=False, side=spec.side)
    trial = _load_trial(spec, config, kmodel)
    dynamics = inverse_dynamics(trial, kmodel, config.dynamics)
    return np.asarray(_contact(spec, config, kmodel, trial, dynamics).F_axial), kmodel, dynamics


@lru_cache(maxsize=None)
def _original(side: str):
    return _compressive_force(dataclasses.replace(shipped_spec("gait2392_walk1"), side=side, inverse_dynamics=None))


@pytest.fixture(scope="module")
def renamed(tmp_path_factory):
    return _renamed_files(str(tmp_path_factory.mktemp("legs")))


def test_the_renamed_copy_holds_no_old_name(renamed):
    """The test's premise: no old hip or ankle coordinate name is left in the model or the IK."""
    for path in (Path(renamed["model"]), renamed["kinematics"]):
        text = path.read_text()
        assert not re.search(r"\b(hip_flexion|hip_adduction|hip_rotation|ankle_angle)_[rl]\b", text), path
        assert "LeftHipFlexion" in text and "RightAnkleFlexion" in text


@pytest.mark.parametrize("side", ["r", "l"])
def test_renamed_coordinates_give_the_original_compressive_force(renamed, side):
    original, _, _ = _original(side)
    spec = dataclasses.replace(shipped_spec("gait2392_walk1"), side=side, inverse_dynamics=None, **renamed)
    force, kmodel, dynamics = _compressive_force(spec)
    assert leg_moment_columns(dynamics, side, kmodel) == {
        "hip_flex": f"{SIDE_WORD[side]}HipFlexion_moment", "hip_add": f"{SIDE_WORD[side]}HipAdduction_moment",
        "ankle_dorsi": f"{SIDE_WORD[side]}AnkleFlexion_moment"}
    assert force.shape == original.shape and np.ptp(original) > 1000.0  # a gait cycle's loading, N
    np.testing.assert_allclose(force, original, rtol=0, atol=1e-9)


@pytest.mark.parametrize("side", ["r", "l"])
def test_the_tree_finds_the_named_columns_of_the_original(side):
    """The original model: the same coordinates by structure as by their OpenSim names."""
    _, kmodel, dynamics = _original(side)
    assert leg_moment_columns(dynamics, side, kmodel) == leg_moment_columns(dynamics, side)
    assert leg_coordinates(kmodel, side) == {"hip_flex": f"hip_flexion_{side}", "hip_add": f"hip_adduction_{side}",
                                             "ankle_dorsi": f"ankle_angle_{side}"}


def test_a_leg_without_an_ankle_rotation_is_refused_naming_the_model(renamed, tmp_path):
    """The left ankle welded (its coordinate gone): nothing below the shank turns about a medio-lateral
    axis and no column is named like an ankle: one line naming the file and the missing coordinate."""
    text = Path(renamed["model"]).read_text()
    start = text.index('<CustomJoint name="ankle_l">')
    end = text.index("</CustomJoint>", start) + len("</CustomJoint>")
    joint = text[start:end]
    parent = re.search(r"<socket_parent_frame>.*?</socket_parent_frame>", joint, re.S).group(0)
    child = re.search(r"<socket_child_frame>.*?</socket_child_frame>", joint, re.S).group(0)
    frames = re.search(r"<frames>.*?</frames>", joint, re.S).group(0)
    welded = tmp_path / "welded_ankle.osim"
    welded.write_text(text[:start] + f'<WeldJoint name="ankle_l">{parent}{child}{frames}</WeldJoint>' + text[end:])
    kmodel = load_model(welded, geometry=False, side="l")
    assert leg_coordinates(kmodel, "l")["ankle_dorsi"] is None
    assert leg_coordinates(kmodel, "l")["hip_flex"] == "LeftHipFlexion"
    dynamics = type("D", (), {"force_names": [f"{n}_moment" for n in kmodel.coordinate_names]})()
    with pytest.raises(UnloaderError, match=r"welded_ankle\.osim: .*ankle flexion coordinate"):
        leg_moment_columns(dynamics, "l", kmodel, welded)


def test_an_ankle_turning_about_no_medio_lateral_axis_falls_back_to_its_name_with_a_warning(tmp_path, caplog):
    """Gait2392 with the left ankle's axis turned antero-posterior (as a UniversalJoint ankle of a
    red-team model has it): the tree shows no ankle flexion, the OpenSim name still does; it is
    used as before, and the warning says why."""
    text = (SOURCE / "subject01_gait2392.osim").read_text()
    start = text.index('<CustomJoint name="ankle_l">')
    oblique = "<axis>0.10501355 0.17402245 0.97912631999999999</axis>"
    assert text.index(oblique, start) < text.index("</CustomJoint>", start)
    turned = tmp_path / "turned_ankle.osim"
    turned.write_text(text[:start] + text[start:].replace(oblique, "<axis>1 0 0</axis>", 1))
    kmodel = load_model(turned, geometry=False, side="l")
    assert leg_coordinates(kmodel, "l")["ankle_dorsi"] is None and leg_coordinates(kmodel, "r")["ankle_dorsi"] == "ankle_angle_r"
    dynamics = type("D", (), {"force_names": [f"{n}_moment" for n in kmodel.coordinate_names]})()
    with caplog.at_level("WARNING", logger="pipeline.knee_compression"):
        columns = leg_moment_columns(dynamics, "l", kmodel, turned)
    assert columns["ankle_dorsi"] == "ankle_angle_l_moment" and columns["hip_flex"] == "hip_flexion_l_moment"
    assert "turned_ankle.osim" in caplog.text and "'ankle_l'" in caplog.text and "by its name" in caplog.text
