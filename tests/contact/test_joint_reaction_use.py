"""When a user's JointReaction file is used, and that its use does not depend on how it is sampled.

Through the CLI, as a user runs it, on subject01 (Gait2354) and OpenSim 4.6's static-optimisation
JointReaction of that walk (0.5-1.6 s, 79.6 % of the right gait cycle):

- a file that covers less of the braced gait cycle than ``unloading.min_cycle_coverage_pct``
  (50 %) is set aside for the estimate (``axial_source = 'auto'``) or refused ('joint_reaction');
- a file whose compressive peak is more than 2.5 times the IK + GRF estimate's (a JointReaction
  made without the optimisation's muscle forces) is set aside, or used with a warning when asked;
- the contact stage runs on the analysed frames, so a file sampled at a third of the rate gives
  the same estimate and nearly the same loads.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

from pipeline.contact import ContactResult
from pipeline.opensim.storage import read_storage, write_storage
from pipeline.results import read_stage

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "datasets" / "subject01"
JR = SUBJECT01 / "subject01_walk1_jr_knee_in_tibia.sto"
FY = "knee_r_on_tibia_r_in_tibia_r_fy"


def _run(tmp_path, jr_path: Path, *extra: str, name: str = "run"):
    from pipeline.cli import main

    out = tmp_path / name
    argv = ["-q", "run", "--kinematics", str(SUBJECT01 / "subject01_walk1_ik.mot"),
            "--loads", str(SUBJECT01 / "subject01_walk1_grf.xml"), "--model", str(SUBJECT01 / "subject01_simbody.osim"),
            "--mass", "72.6", "--height", "1.8", "--subject", "me", "-o", str(out),
            "--joint-reaction", str(jr_path), "--no-html", "--no-plots", *extra]
    code = main(argv)
    contact = read_stage(out / "me" / "subject01_walk1.h5", "contact", ContactResult) if code == 0 else None
    return code, contact


def _write(tmp_path, name: str, table) -> Path:
    return write_storage(tmp_path / name, table)


def _config(tmp_path, text: str) -> str:
    path = tmp_path / "config.toml"
    path.write_text(text)
    return str(path)


def test_a_file_of_too_little_of_the_cycle_is_set_aside_or_refused(tmp_path, caplog, capsys):
    table = read_storage(JR)
    short = (table.time >= 0.5) & (table.time <= 0.9)  # 0.4 s of a 1.1 s cycle
    path = _write(tmp_path, "short.sto", dataclasses.replace(table, time=table.time[short], data=table.data[short],
                                                             row_lines=None))
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path)
    assert code == 0 and contact.sources["F_axial"].startswith("muscle-group estimate")
    assert any("% is needed: F_axial from the muscle-group estimate" in r.message for r in caplog.records)
    code, _ = _run(tmp_path, path, "-c", _config(tmp_path, '[contact]\naxial_source = "joint_reaction"\n'), name="strict")
    assert code == 2 and "of the r gait cycle" in capsys.readouterr().err


def test_an_implausible_file_is_set_aside_unless_asked_for(tmp_path, caplog):
    table = read_storage(JR)
    data = table.data.copy()
    data[:, table.columns.index(FY)] *= 10.0  # 44 BW: no static optimisation gives that
    path = _write(tmp_path, "tenfold.sto", dataclasses.replace(table, data=data))
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path)
    assert code == 0 and contact.sources["F_axial"].startswith("muscle-group estimate")
    assert any("set aside" in r.message and "times the IK + GRF estimate" in r.message for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path, "-c", _config(tmp_path, '[contact]\naxial_source = "joint_reaction"\n'), name="asked")
    assert code == 0 and contact.sources["F_axial"].startswith("OpenSim JointReaction")
    assert np.max(contact.F_axial) == pytest.approx(31252.8, abs=0.1)  # 10 x the file's peak -fy, 3125.28 N
    assert any("used as asked" in r.message for r in caplog.records)


def test_the_loads_do_not_depend_on_the_files_sampling_rate(tmp_path):
    """Every third row of the file (20 Hz): the same frames, the same estimate, the loads within
    interpolation of the full file's (peak MCF within 1 %)."""
    table = read_storage(JR)
    sparse = np.arange(len(table.time)) % 3 == 0
    path = _write(tmp_path, "sparse.sto", dataclasses.replace(table, time=table.time[sparse], data=table.data[sparse],
                                                              row_lines=None))
    _, full = _run(tmp_path, JR, name="full")
    _, thin = _run(tmp_path, path, name="thin")
    assert thin.sources["F_axial"].startswith("OpenSim JointReaction")
    inside = (full.time >= thin.time[0] - 1e-9) & (full.time <= thin.time[-1] + 1e-9)
    np.testing.assert_array_equal(thin.time, full.time[inside])
    np.testing.assert_array_equal(thin.F_estimate, full.F_estimate[inside])
    assert np.max(thin.MCF) == pytest.approx(np.max(full.MCF[inside]), rel=0.01)
