"""The knee loads do not depend on a model's default pose, nor on which way its ground's up points.

A scaled model's ``<default_value>``s may hold a flexed or seated pose (a model edited in the GUI,
or scaled from a seated static trial): OpenSim's ID ignores them, and so must the knee's axes, the
leg's coordinates and their senses, which are judged at the reference pose (every coordinate 0)
(red team 9, N1: 1.99 instead of 3.12 BW with the left knee's default at −1.2 rad). A model built
Z-up (gravity along −Z, the pelvis's ground frame turned to match) with its GRF in that ground is
the same walk: not refused as "a GRF lying along Z" (N6).
"""

from __future__ import annotations

import re
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
GAIT2392 = ROOT / "datasets" / "gait2392"


def _run(model: Path, out: Path, loads: Path = GAIT2392 / "subject01_walk1_grf.xml") -> dict:
    from pipeline.cli import main

    assert main(["-q", "run", "--model", str(model), "--kinematics", str(GAIT2392 / "subject01_walk1_ik.mot"),
                 "--loads", str(loads), "--mass", "72.6", "--side", "l", "--subject", "s", "--name", "walk",
                 "-o", str(out), "--no-html", "--no-plots"]) == 0
    with h5py.File(out / "s" / "walk.h5", "r") as f:
        return dict(f["summary"].attrs)


def _with_defaults(out: Path, defaults: dict[str, float]) -> Path:
    text = (GAIT2392 / "subject01_gait2392.osim").read_text()
    for name, value in defaults.items():
        text, count = re.subn(rf'(<Coordinate name="{name}">(?:(?!</Coordinate>).)*?<default_value>)[^<]*(</default_value>)',
                              rf"\g<1>{value!r}\g<2>", text, count=1, flags=re.S)
        assert count == 1, name
    path = out / "defaults.osim"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    return _run(GAIT2392 / "subject01_gait2392.osim", tmp_path_factory.mktemp("original"))


KNEE_LOADS = ("peak_mcf_bw", "peak_lcf_bw", "mcf_peak1_bw", "lcf_peak1_bw", "total_peak2_bw")


@pytest.mark.parametrize("defaults", [{"knee_angle_l": -1.2}, {"hip_flexion_l": 1.0, "knee_angle_l": -1.0}],
                         ids=["knee flexed 69°", "hip and knee flexed"])
def test_a_flexed_default_pose_changes_no_knee_load(original, tmp_path, defaults):
    ours = _run(_with_defaults(tmp_path, defaults), tmp_path / "out")
    for key in KNEE_LOADS:
        assert ours[key] == pytest.approx(original[key], rel=1e-9), key
    # the brace's inertia about the knee is taken with the knee extended, not at a flexed default
    assert ours["required_torque_nm"] == pytest.approx(original["required_torque_nm"], rel=1e-6)


def _z_up(tmp_path: Path) -> tuple[Path, Path]:
    """The model with gravity along −Z and its pelvis's ground frame turned +90° about x; the GRF turned alike."""
    import dataclasses

    from pipeline.opensim.storage import read_storage, write_storage

    text = (GAIT2392 / "subject01_gait2392.osim").read_text()
    text, count = re.subn(r"<gravity>[^<]*</gravity>", "<gravity>0 0 -9.8066499999999994</gravity>", text, count=1)
    assert count == 1
    text, count = re.subn(r'(<PhysicalOffsetFrame name="ground_offset">(?:(?!</PhysicalOffsetFrame>).)*?<orientation>)[^<]*'
                          r"(</orientation>)", rf"\g<1>{np.pi / 2!r} 0 0\g<2>", text, count=1, flags=re.S)
    assert count == 1
    (tmp_path / "zup.osim").write_text(text)
    grf = read_storage(GAIT2392 / "subject01_walk1_grf.mot")
    data = grf.data.copy()
    for prefix in ("", "1_"):
        for kind in ("force_v", "force_p", "torque_"):
            x, y, z = (grf.columns.index(f"{prefix}ground_{kind}{a}") for a in "xyz")
            data[:, [y, z]] = np.column_stack([-data[:, z], data[:, y]])  # (x, y, z) → (x, −z, y): +90° about x
    write_storage(tmp_path / "subject01_walk1_grf.mot", dataclasses.replace(grf, data=data))
    (tmp_path / "grf.xml").write_text((GAIT2392 / "subject01_walk1_grf.xml").read_text())
    return tmp_path / "zup.osim", tmp_path / "grf.xml"


def test_a_z_up_model_with_its_z_up_ground_reactions_runs(original, tmp_path):
    model, loads = _z_up(tmp_path)
    ours = _run(model, tmp_path / "out", loads)
    for key in ("peak_mcf_bw", "peak_lcf_bw"):
        assert ours[key] == pytest.approx(original[key], rel=0.02), key  # gait events read ground y (as before): near
