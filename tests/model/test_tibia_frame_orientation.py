"""The knee loads do not depend on how a model orients its tibia body's frame.

Gait2392 with the left tibia's body frame turned (90° about x, 60° about y, 10° about z) and
everything attached to the tibia re-expressed (mass centre, inertia, the knee and ankle joints'
offset frames, muscle points), so that the model is physically the same: OpenSim's ID does not
change. The knee's anatomical axes are judged standing (against gravity, toward the pelvis's
right), so the compartment loads and the brace torque must not change either; they used to
(red team 8, F13: 1.84 instead of 3.97 BW at 90° about x).
"""

from __future__ import annotations

import re
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
GAIT2392 = ROOT / "datasets" / "gait2392"


def _numbers(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()])


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _body_xyz(R: np.ndarray) -> np.ndarray:
    """OpenSim's orientation (body-fixed X-Y-Z angles) of the rotation R."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_euler("XYZ")


def _rotated_tibia_model(out: Path, axis: str, degrees: float) -> Path:
    """The model with tibia_l's frame turned by ``degrees`` about its ``axis`` (the body's new frame F' = F R)."""
    from scipy.spatial.transform import Rotation

    text = (GAIT2392 / "subject01_gait2392.osim").read_text()
    R = Rotation.from_euler(axis, degrees, degrees=True).as_matrix()
    RT = R.T
    body = re.search(r'<Body name="tibia_l">.*?</Body>', text, re.S)
    b = body.group(0)
    centre = _numbers(re.search(r"<mass_center>([^<]*)</mass_center>", b).group(1))
    i6 = _numbers(re.search(r"<inertia>([^<]*)</inertia>", b).group(1))
    inertia = np.array([[i6[0], i6[3], i6[4]], [i6[3], i6[1], i6[5]], [i6[4], i6[5], i6[2]]])
    turned = RT @ inertia @ R
    b = re.sub(r"<mass_center>[^<]*</mass_center>", f"<mass_center>{_fmt(RT @ centre)}</mass_center>", b)
    b = re.sub(r"<inertia>[^<]*</inertia>", "<inertia>" + _fmt([turned[0, 0], turned[1, 1], turned[2, 2], turned[0, 1],
                                                                turned[0, 2], turned[1, 2]]) + "</inertia>", b)
    text = text[: body.start()] + b + text[body.end():]

    def offset_frame(match):  # a joint frame on the tibia: its pose in the turned frame
        frame = match.group(0)
        t = _numbers(re.search(r"<translation>([^<]*)</translation>", frame).group(1))
        o = _numbers(re.search(r"<orientation>([^<]*)</orientation>", frame).group(1))
        frame = re.sub(r"<translation>[^<]*</translation>", f"<translation>{_fmt(RT @ t)}</translation>", frame)
        pose = RT @ Rotation.from_euler("XYZ", o).as_matrix()
        return re.sub(r"<orientation>[^<]*</orientation>", f"<orientation>{_fmt(_body_xyz(pose))}</orientation>", frame)

    text, frames = re.subn(r'<PhysicalOffsetFrame name="[^"]*">(?:(?!</PhysicalOffsetFrame>).)*?'
                           r"<socket_parent>/bodyset/tibia_l</socket_parent>.*?</PhysicalOffsetFrame>",
                           offset_frame, text, flags=re.S)
    assert frames >= 2  # the knee's child frame and the ankle's parent frame
    text = re.sub(r"(<socket_parent_frame>/bodyset/tibia_l</socket_parent_frame>(?:\s*<!--.*?-->)?\s*<location>)([^<]*)"
                  r"(</location>)", lambda m: m.group(1) + _fmt(RT @ _numbers(m.group(2))) + m.group(3), text, flags=re.S)
    path = out / f"tibia_{axis}{degrees:g}.osim"
    path.write_text(text)
    return path


def _run(model: Path, out: Path) -> dict:
    from pipeline.cli import main

    assert main(["-q", "run", "--model", str(model), "--kinematics", str(GAIT2392 / "subject01_walk1_ik.mot"),
                 "--loads", str(GAIT2392 / "subject01_walk1_grf.xml"), "--mass", "72.6", "--side", "l",
                 "--subject", "s", "--name", "walk", "-o", str(out), "--no-html", "--no-plots"]) == 0
    with h5py.File(out / "s" / "walk.h5", "r") as f:
        return dict(f["summary"].attrs) | {"knee_moment": f["dynamics/generalized_forces"][()]}


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    return _run(GAIT2392 / "subject01_gait2392.osim", tmp_path_factory.mktemp("original"))


@pytest.mark.parametrize("axis, degrees", [("x", 90.0), ("y", 60.0), ("z", 10.0)])
def test_a_turned_tibia_frame_gives_the_same_knee_loads(original, tmp_path, axis, degrees):
    turned = _run(_rotated_tibia_model(tmp_path, axis, degrees), tmp_path / "out")
    np.testing.assert_allclose(turned["knee_moment"], original["knee_moment"], atol=1e-6)  # the same model
    for key in ("peak_mcf_bw", "peak_lcf_bw", "mcf_peak1_bw", "lcf_peak2_bw", "total_peak2_bw", "required_torque_nm"):
        assert turned[key] == pytest.approx(original[key], rel=1e-6), key
