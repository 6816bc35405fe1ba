"""When a user's JointReaction file is used, and that its use does not depend on how it is sampled.

Through the CLI, as a user runs it, on subject01 (Gait2354) and OpenSim 4.6's static-optimisation
JointReaction of that walk (0.5-1.6 s, 79.6 % of the right gait cycle):

- a file that covers less of the braced gait cycle than ``unloading.min_cycle_coverage_pct``
  (50 %) is set aside for the estimate (``axial_source = 'auto'``) or refused ('joint_reaction');
- a file whose compressive peak is more than 2.5 times the IK + GRF estimate's (a JointReaction
  made without the optimisation's muscle forces) or below 0.4 times it (a file in body weights or
  kN) is set aside, or used with a warning when asked;
- the contact stage runs on the analysed frames, so a file sampled at a third of the rate gives
  the same estimate and nearly the same loads;
- where the file has no frames inside the analysed window, F_axial is the estimate: the loads
  span the whole window (here 0.4-0.5 s, before the file's first frame).
"""

from __future__ import annotations

import dataclasses
import logging
import re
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
    np.testing.assert_array_equal(thin.time, full.time)
    np.testing.assert_array_equal(thin.F_estimate, full.F_estimate)
    inside = (full.time >= table.time[sparse][0] - 1e-9) & (full.time <= table.time[sparse][-1] + 1e-9)
    assert np.max(thin.MCF[inside]) == pytest.approx(np.max(full.MCF[inside]), rel=0.01)


def test_a_file_far_below_the_estimate_is_set_aside(tmp_path, caplog):
    """The file divided by the body weight, as a MATLAB re-export in BW would be (peak 4.4)."""
    table = read_storage(JR)
    data = table.data / (72.6 * 9.80665)
    path = _write(tmp_path, "in_bw.sto", dataclasses.replace(table, data=data))
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path)
    assert code == 0 and contact.sources["F_axial"].startswith("muscle-group estimate")
    assert any("set aside" in r.message and "a file in body weights or kN" in r.message for r in caplog.records)


def test_frames_the_file_does_not_cover_get_the_estimate(tmp_path, caplog):
    """The file cut at 1.40 s, at the toe off (1.409 s): every analysed frame keeps its loads, the
    file's force where it has frames (the same as the whole file's there), the IK + GRF estimate in
    the swing after it."""
    table = read_storage(JR)
    part = table.time <= 1.40
    path = _write(tmp_path, "part.sto", dataclasses.replace(table, time=table.time[part], data=table.data[part], row_lines=None))
    _, whole = _run(tmp_path, JR, name="whole")
    with caplog.at_level(logging.WARNING):
        code, cut = _run(tmp_path, path, name="cut")
    assert code == 0
    assert any("F_axial is the muscle-group estimate (IK + GRF) outside it" in r.message for r in caplog.records)
    ik = read_storage(SUBJECT01 / "subject01_walk1_ik.mot")
    assert cut.time[0] == pytest.approx(ik.time[0]) and cut.time[-1] == pytest.approx(ik.time[-1])
    np.testing.assert_array_equal(cut.time, whole.time)
    in_file = (cut.time >= table.time[0] - 1e-9) & (cut.time <= 1.40 + 1e-9)
    np.testing.assert_allclose(cut.F_axial[in_file], whole.F_axial[in_file], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cut.F_axial[~in_file], cut.F_estimate[~in_file], rtol=0, atol=1e-9)
    assert (~in_file).sum() > 10 and "the muscle-group estimate outside" in cut.sources["F_axial"]
    import h5py

    with h5py.File(tmp_path / "cut" / "me" / "subject01_walk1.h5", "r") as h5:  # the cohort summary's note says it
        assert "F_axial from the JointReaction file over 0.618-1.400 s of the gait cycle 0.618-1.852 s" in h5["summary"].attrs["note"]


def test_a_file_that_leaves_a_peak_of_stance_out_is_set_aside_or_refused(tmp_path, caplog):
    """Red team 10: a file from mid-stance on covered 74 % of the cycle: its first peak came from the
    estimate, with a 650-N step where the file began, all labelled JointReaction. It must span both
    peaks of the braced foot's vertical GRF in stance (0.812 s, 1.233 s); a file ending after the second
    (the previous test, 1.40 s) or starting a few frames after the heel strike (red team 11: 3 frames at
    60 Hz set a file aside under an earlier rule) is used."""
    table = read_storage(JR)
    late = (table.time >= 0.67) & (table.time <= 1.6)
    path = _write(tmp_path, "late.sto", dataclasses.replace(table, time=table.time[late], data=table.data[late], row_lines=None))
    code, contact = _run(tmp_path, path, name="late")
    assert code == 0 and contact.sources["F_axial"].startswith("OpenSim JointReaction")
    part = (table.time >= 0.9) & (table.time <= 1.6)  # 57 % of the cycle, from after the first peak
    path = _write(tmp_path, "part.sto", dataclasses.replace(table, time=table.time[part], data=table.data[part], row_lines=None))
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path, name="auto")
    assert code == 0 and contact.sources["F_axial"].startswith("muscle-group estimate")
    assert any("does not reach the first peak of stance (0.812 s)" in r.message for r in caplog.records)
    code, _ = _run(tmp_path, path, "-c", _config(tmp_path, '[contact]\naxial_source = "joint_reaction"\n'), name="asked")
    assert code == 2


def _with_cells(tmp_path, name: str, edits: list[tuple[str, int, str]]) -> Path:
    """The shipped JointReaction file with each (column, data row, cell text) of ``edits`` written in."""
    lines = JR.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader") + 2
    names = lines[start - 1].split("\t")
    for column, row, cell in edits:
        cells = lines[start + row].split("\t")
        cells[names.index(column)] = cell
        lines[start + row] = "\t".join(cells)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_rows_where_the_optimisation_failed_are_left_out(tmp_path, caplog):
    """OpenSim writes nan (and ~1e304) on the frames where static optimisation failed: those rows
    of the knee's columns are left out and the load interpolated across them."""
    table = read_storage(JR)
    broken = [20, 21, 40]
    path = _with_cells(tmp_path, "broken.sto", [(FY, 20, "nan"), (FY, 21, "-nan"),
                                                ("knee_r_on_tibia_r_in_tibia_r_mx", 40, "4.4e304")])
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path, name="nan")
    assert code == 0 and contact.sources["F_axial"].startswith("OpenSim JointReaction")
    assert any(f"3 of {len(table.time)} rows of the knee_r columns are not finite" in r.message for r in caplog.records)
    keep = np.ones(len(table.time), bool)
    keep[broken] = False
    inside = (contact.time >= table.time[0]) & (contact.time <= table.time[-1])
    expected = np.interp(contact.time[inside], table.time[keep], -table.column(FY)[keep])
    np.testing.assert_allclose(contact.F_axial[inside], expected, rtol=1e-12)


def test_a_nan_in_another_joints_column_does_not_matter(tmp_path, caplog):
    path = _with_cells(tmp_path, "hip_nan.sto", [("hip_r_on_femur_r_in_femur_r_fy", 5, "nan")])
    with caplog.at_level(logging.WARNING):
        code, _ = _run(tmp_path, path, name="hip")
    assert code == 0 and not any("not finite" in r.message for r in caplog.records)


def test_a_file_on_another_clock_is_set_aside(tmp_path, caplog):
    """The file's rows a quarter of a stride late against its time column (0.3 s: another clock, the rows
    still spanning the stance): its force no longer follows the IK + GRF estimate's course as it stands
    (r < 0.3; the true file gives 0.96), but does 0.3 s apart: set aside, the shift named."""
    table = read_storage(JR)
    late = int(round(0.3 / float(np.median(np.diff(table.time)))))
    path = _write(tmp_path, "shifted.sto", dataclasses.replace(table, data=np.roll(table.data, late, axis=0), row_lines=None))
    _, true = _run(tmp_path, JR, name="true")
    inside = (true.time >= table.time[0]) & (true.time <= table.time[-1])
    assert np.corrcoef(true.F_axial[inside], true.F_estimate[inside])[0, 1] > 0.9
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path, name="shifted")
    assert code == 0 and contact.sources["F_axial"].startswith("muscle-group estimate")
    said = " ".join(r.message for r in caplog.records)
    shift = re.search(r"best (\d+\.\d+) s apart", said)
    assert "on another clock" in said and shift and 0.25 < float(shift.group(1)) < 0.35, said


def test_a_loosely_following_file_on_the_right_clock_is_kept():
    """Red team 10: the same OpenSim file was set aside cut to the stance (r 0.29) and used whole (r 0.61):
    the verdict hung on how much swing it held. Closed-form curves: one that follows the estimate loosely
    on its clock is kept (the caller warns); the same moved by 0.3 s, or running against it, is not."""
    from pipeline.contact import implausible_joint_reaction, shape_correlation

    t = np.arange(0.0, 0.8, 0.01)
    estimate = 2000.0 + 1000.0 * np.sin(2 * np.pi * t / 0.8)
    loose = estimate + 4000.0 * np.sin(2 * np.pi * t / 0.06)  # its own poor optimisation, on the trial's clock
    assert 0.0 < shape_correlation(loose, estimate) < 0.3
    assert implausible_joint_reaction(loose, estimate, t) == ""
    assert implausible_joint_reaction(2000.0 + 1000.0 * np.sin(2 * np.pi * (t - 0.3) / 0.8), estimate, t).endswith(
        "on another clock than the kinematics?")
    rising = np.linspace(1000.0, 3000.0, t.size)
    assert "runs against" in implausible_joint_reaction(rising[::-1], rising, t)


def test_a_long_gap_of_failed_rows_gets_the_estimate(tmp_path, caplog):
    """Static optimisation fails in blocks (the Grand Challenge subject's over 0.3 s of stance): a
    gap of 20 rows is not bridged by a straight line: the IK + GRF estimate fills it, shifted by
    the file-minus-estimate difference at the gap's edges (linear across), so there is no step at
    its seams; one or two missing rows are interpolated across (the previous test)."""
    table = read_storage(JR)
    gap = list(range(10, 30))
    path = _with_cells(tmp_path, "gap.sto", [(FY, r, "nan") for r in gap])
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path, name="gap")
    assert code == 0 and any("matched to the file at their edges, fills them" in r.message for r in caplog.records)
    kept = np.delete(table.time, gap)
    distance = np.min(np.abs(contact.time[:, None] - kept[None, :]), axis=1)
    inside_gap = np.flatnonzero(distance > 1.5 * np.median(np.diff(table.time)) + 1e-9)  # the file says nothing there
    assert inside_gap.size >= 10 and np.all(np.diff(inside_gap) == 1)
    edges = [int(inside_gap[0] - 1), int(inside_gap[-1] + 1)]
    difference = contact.F_axial - contact.F_estimate
    expected = np.interp(contact.time[inside_gap], contact.time[edges], difference[edges])
    np.testing.assert_allclose(difference[inside_gap], expected, rtol=0, atol=1e-6)
    step = np.abs(np.diff(contact.F_axial[edges[0]:edges[1] + 1]))
    assert step.max() < 3 * np.abs(np.diff(contact.F_estimate[edges[0]:edges[1] + 1])).max() + 1.0  # no seam
    _, whole = _run(tmp_path, JR, name="whole")
    outside = (contact.time > table.time[32]) & (contact.time <= table.time[-1])
    np.testing.assert_allclose(contact.F_axial[outside], whole.F_axial[outside], rtol=1e-12)


def test_a_file_whose_knee_rows_all_failed_is_set_aside(tmp_path, caplog):
    table = read_storage(JR)
    path = _with_cells(tmp_path, "all_nan.sto", [(FY, r, "nan") for r in range(len(table.time))])
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path, name="all")
    assert code == 0 and contact.sources["F_axial"].startswith("muscle-group estimate")
    assert any("no row of the knee_r columns is a finite number" in r.message for r in caplog.records)


def test_a_sign_flipped_file_is_set_aside_and_the_summary_says_why(tmp_path, caplog):
    import h5py

    table = read_storage(JR)
    path = _write(tmp_path, "flipped.sto", dataclasses.replace(table, data=-table.data))
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path, name="flipped")
    assert code == 0 and contact.sources["F_axial"].startswith("muscle-group estimate")
    assert any("mostly tensile" in r.message for r in caplog.records)
    with h5py.File(tmp_path / "flipped" / "me" / "subject01_walk1.h5", "r") as f:
        note = f["summary"].attrs["note"]
    assert "flipped.sto: the JointReaction file is set aside: its axial force is mostly tensile" in note


def test_a_file_of_three_rows_is_set_aside_not_refused(tmp_path, caplog):
    table = read_storage(JR)
    few = slice(30, 33)
    path = _write(tmp_path, "three.sto", dataclasses.replace(table, time=table.time[few], data=table.data[few], row_lines=None))
    with caplog.at_level(logging.WARNING):
        code, contact = _run(tmp_path, path, name="three")
    assert code == 0 and contact.sources["F_axial"].startswith("muscle-group estimate")
    assert any("% is needed: F_axial from the muscle-group estimate" in r.message for r in caplog.records)


def test_a_re_zeroed_file_is_named_as_such(tmp_path, caplog):
    """Red team 11: a JointReaction file whose times were reset to start at 0 (the kinematics start at 0.4 s)
    was only set aside as "of another trial or leg?": the warning names the likely slip and the fix."""
    table = read_storage(JR)
    path = _write(tmp_path, "zero.sto", dataclasses.replace(table, time=table.time - table.time[0], row_lines=None))
    with caplog.at_level(logging.WARNING):
        code, _ = _run(tmp_path, path, name="zero")
    assert code == 0
    assert any("starts at 0 s" in r.message and "re-zeroed?" in r.message and "add 0.400 s" in r.message
               for r in caplog.records)
