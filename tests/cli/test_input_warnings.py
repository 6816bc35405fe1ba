"""Inputs that run but mislead get a warning: a subject mass far from the scaled model's, and a
vertical ground reaction with the force plates' sign flipped (OpenSim wants +Y up, the force of
the ground on the foot). Through the CLI, on subject01 (Gait2354, 72.6 kg model)."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "datasets" / "subject01"


def _run(tmp_path, *args, loads=None, mass="72.6"):
    from pipeline.cli import main

    return main(["-q", "run", "--kinematics", str(SUBJECT01 / "subject01_walk1_ik.mot"),
                 "--loads", str(loads or SUBJECT01 / "subject01_walk1_grf.xml"),
                 "--model", str(SUBJECT01 / "subject01_simbody.osim"), "--mass", mass, "--height", "1.8",
                 "--subject", "me", "-o", str(tmp_path / "out"), "--no-html", "--no-plots", *args])


def test_a_mass_far_from_the_models_is_said(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        assert _run(tmp_path, mass="50") == 0
    assert any("differs from the model's 72.6 kg by 31 %" in r.message for r in caplog.records)  # (72.6 - 50) / 72.6
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        assert _run(tmp_path / "near", mass="75") == 0  # 3 %: a scaled model's mass is seldom exact
    assert not any("differs from the model's" in r.message for r in caplog.records)


def test_a_downward_vertical_ground_reaction_is_refused(tmp_path, capsys):
    from pipeline.opensim.storage import read_storage, write_storage

    grf = read_storage(SUBJECT01 / "subject01_walk1_grf.mot")
    data = grf.data.copy()
    for j, name in enumerate(grf.columns):
        if name.endswith("force_vy"):
            data[:, j] = -data[:, j]
    assert np.min(data) < -500
    folder = tmp_path / "flipped"
    folder.mkdir()
    shutil.copy(SUBJECT01 / "subject01_walk1_grf.xml", folder / "subject01_walk1_grf.xml")
    import dataclasses

    write_storage(folder / "subject01_walk1_grf.mot", dataclasses.replace(grf, data=data))
    assert _run(tmp_path, loads=folder / "subject01_walk1_grf.xml") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vertical ground reaction is mostly downward" in err[0] and "sign is flipped" in err[0], err


def test_a_ground_reaction_along_z_is_refused(tmp_path, capsys):
    """A Z-up lab's GRF written without the rotation to OpenSim's Y-up (red team 8: 13 BW, exit 0)."""
    def z_up(columns, data):
        for prefix in ("", "1_"):
            for kind in ("force_v", "force_p", "torque_"):
                y, z = _columns(columns, prefix, kind)[1:]
                data[:, [y, z]] = data[:, [z, y]]

    assert _run(tmp_path, loads=_grf_variant(tmp_path, "zup", z_up)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lies mostly along ground Z" in err[0] and "ground +Y up" in err[0], err


def test_a_torque_that_leaves_more_medial_load_is_not_printed_as_negative_unloading():
    """Below ~25 N·m a saturated brace can leave more medial load than the unbraced knee
    (walk_armless' left knee at the paper's 27.6 N·m: MCF 2127 N against 2114 N)."""
    from types import SimpleNamespace

    from pipeline.run_text import paper_torque_line

    worse = paper_torque_line(SimpleNamespace(paper_t_max_nm=27.6, paper_t_max_medial_unloading_bw=-0.13,
                                               half_required_medial_unloading_bw=0.2))
    assert "-0.13" not in worse and "no medial unloading (0.13 BW more medial load than unbraced)" in worse
    assert "0.20 BW of medial unloading" in worse and "rings" in worse
    better = paper_torque_line(SimpleNamespace(paper_t_max_nm=27.6, paper_t_max_medial_unloading_bw=0.58,
                                                half_required_medial_unloading_bw=-0.001))
    assert "0.58 BW of medial unloading" in better and "0.00 BW of medial unloading" in better and "rings" not in better


def test_a_mass_the_ground_reaction_does_not_weigh_is_said(tmp_path, caplog):
    """subject01's summed vertical GRF peaks at about 1.2 body weights of its 72.6 kg; at a stated
    20 kg it would be 4.4 (more than running's 2-3), at 300 kg 0.29 (less than a stance)."""
    for mass, warned in (("20", True), ("300", True), ("72.6", False)):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="pipeline.job"):
            assert _run(tmp_path / mass, mass=mass) == 0
        said = [r.message for r in caplog.records if "the vertical ground reaction peaks at" in r.message]
        assert bool(said) == warned, (mass, said)


def test_a_force_plate_assigned_to_the_other_foot_is_said(tmp_path, caplog):
    """Both ExternalForces applied to calcn_l (a copy-paste slip), subject01 on Gait2392 braced left:
    the right plate's centre of pressure lies half a metre from calcn_l while it is loaded."""
    from pipeline.cli import main

    gait2392 = ROOT / "datasets" / "gait2392"
    folder = tmp_path / "slip"
    folder.mkdir()
    xml = (gait2392 / "subject01_walk1_grf.xml").read_text()
    assert "calcn_r" in xml
    (folder / "subject01_walk1_grf.xml").write_text(xml.replace("calcn_r", "calcn_l"))
    shutil.copy(gait2392 / "subject01_walk1_grf.mot", folder / "subject01_walk1_grf.mot")

    def run(loads, out):
        return main(["-q", "run", "--kinematics", str(gait2392 / "subject01_walk1_ik.mot"), "--loads", str(loads),
                     "--model", str(gait2392 / "subject01_gait2392.osim"), "--mass", "72.6", "--side", "l",
                     "-o", str(out), "--no-html", "--no-plots"])

    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        assert run(folder / "subject01_walk1_grf.xml", tmp_path / "a") == 0
    said = [r.message for r in caplog.records if "is it the other foot's force plate?" in r.message]
    assert len(said) == 1 and "from calcn_l" in said[0]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        assert run(gait2392 / "subject01_walk1_grf.xml", tmp_path / "b") == 0
    assert not any("other foot's force plate" in r.message for r in caplog.records)


def _grf_variant(tmp_path, name: str, change) -> Path:
    """subject01's GRF with ``change(columns, data)`` applied, beside a copy of its ExternalLoads file."""
    import dataclasses

    from pipeline.opensim.storage import read_storage, write_storage

    grf = read_storage(SUBJECT01 / "subject01_walk1_grf.mot")
    data = grf.data.copy()
    change(list(grf.columns), data)
    folder = tmp_path / name
    folder.mkdir()
    shutil.copy(SUBJECT01 / "subject01_walk1_grf.xml", folder / "subject01_walk1_grf.xml")
    write_storage(folder / "subject01_walk1_grf.mot", dataclasses.replace(grf, data=data))
    return folder / "subject01_walk1_grf.xml"


def _columns(columns: list[str], prefix: str, kind: str) -> list[int]:
    return [columns.index(f"{prefix}ground_{kind}{axis}") for axis in "xyz"]


def test_a_centre_of_pressure_in_millimetres_is_refused(tmp_path, capsys):
    def millimetres(columns, data):
        for prefix in ("", "1_"):
            data[:, _columns(columns, prefix, "force_p")] *= 1000.0

    loads = _grf_variant(tmp_path, "mm", millimetres)
    assert _run(tmp_path, loads=loads) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "subject01_walk1_grf.xml" in err[0] and "look like millimetres" in err[0], err
    assert not (tmp_path / "out" / "me").exists()  # nothing written


def test_a_wrench_about_the_plates_origin_is_read_as_the_same_loads(tmp_path, caplog):
    """Some exports give each plate's force at the plate's fixed origin with the whole moment about it
    (T' = T + (p − p0) × F): the same loads, and no "other foot's plate" warning."""
    origin = {"": np.array([1.2, 0.0, 0.5]), "1_": np.array([1.2, 0.0, -0.5])}  # ~1 m from the feet

    def plate_origin(columns, data):
        for prefix, p0 in origin.items():
            F, p, T = (_columns(columns, prefix, kind) for kind in ("force_v", "force_p", "torque_"))
            data[:, T] = data[:, T] + np.cross(data[:, p] - p0, data[:, F])
            data[:, p] = p0

    loads = _grf_variant(tmp_path, "plate", plate_origin)
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        assert _run(tmp_path / "a", loads=loads) == 0
    assert not any("other foot's force plate" in r.message for r in caplog.records)
    assert _run(tmp_path / "b") == 0
    import h5py

    with h5py.File(tmp_path / "a" / "out" / "me" / "subject01_walk1.h5", "r") as a, \
            h5py.File(tmp_path / "b" / "out" / "me" / "subject01_walk1.h5", "r") as b:
        for key in ("peak_mcf_bw", "peak_lcf_bw", "required_torque_nm"):
            assert a["summary"].attrs[key] == pytest.approx(b["summary"].attrs[key], rel=1e-6), key


def test_a_centre_of_pressure_near_no_foot_is_refused(tmp_path, capsys):
    """Both plates' CoP 1.5 m off the kinematics (a treadmill's origin not aligned): far from either foot,
    so no plate assignment explains it (red team 9: 45 BW, exit 0 with "other foot's plate?" warnings)."""
    def shifted(columns, data):
        for prefix in ("", "1_"):
            data[:, columns.index(f"{prefix}ground_force_px")] += 1.5

    assert _run(tmp_path, loads=_grf_variant(tmp_path, "offset", shifted)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no loaded body is within 1 m" in err[0] and "not in one frame" in err[0], err
