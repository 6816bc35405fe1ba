"""`unloader compare` refusing what it cannot read unambiguously (red team 10, E, J, H).

The measured files are made from a shipped run's own curves: lenhart2015 overground_17's
contact stage (the estimate with mesh arms, 62 kg, total peak 4.19 BW), written in a unit or
layout; read right, such a file gives RMSE 0 and r 1. What has two readings is refused with one
line naming them and the way out (``--unit``).
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from pipeline.compare import compare_run, read_measured, read_run
from pipeline.errors import UnloaderError
from pipeline.units import STANDARD_GRAVITY

MASS = 62.0  # kg, lenhart2015's subject
BW = MASS * STANDARD_GRAVITY
CYCLE, TOE_OFF = (1.2628, 2.3105), 1.9417  # its right gait cycle and toe off (s)


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    """(results file, time, MCF, LCF) of the shipped lenhart2015 run's contact stage (N)."""
    from contact_evidence import contact_for

    c = contact_for("lenhart2015_overground17", "estimate", "mesh")
    path = tmp_path_factory.mktemp("run") / "run.h5"
    write_results(path, c.time, c.MCF, c.LCF)
    return path, np.asarray(c.time), np.asarray(c.MCF), np.asarray(c.LCF)


def write_results(path, time, mcf, lcf):
    """A results file as `unloader run` writes the parts `compare` reads."""
    with h5py.File(path, "w") as f:
        contact = f.create_group("contact")
        contact["time"], contact["MCF"], contact["LCF"], contact["F_axial"] = time, mcf, lcf, mcf + lcf
        ingest = f.create_group("ingest")
        ingest.attrs["subject_mass"] = MASS
        events = ingest.create_group("events")
        events.attrs.update({"cycle_start": CYCLE[0], "cycle_end": CYCLE[1], "side": "r"})
        events["toe_offs"] = [TOE_OFF]
    return path


def write_csv(path, names, columns):
    rows = (",".join(f"{v:.10g}" for v in row) for row in zip(*columns))
    path.write_text("\n".join([",".join(names), *rows]) + "\n")
    return path


def compare_file(results, measured, **kwargs):
    run = read_run(results)
    m = read_measured(measured, body_weight_n=run.mass_kg * STANDARD_GRAVITY, side=run.side, **kwargs)
    return compare_run(run, m)


def assert_identical(result):
    for k, m in result.metrics.items():
        assert m.rmse_bw == pytest.approx(0.0, abs=1e-6), k
        assert m.r == pytest.approx(1.0, abs=1e-9), k


# --------------------------------------------------------------------------- E: unlabelled kN


def test_an_unlabelled_file_plausible_in_bw_and_kn_is_read_as_bw_and_says_kn(shipped, tmp_path):
    """The run's own forces in kN without a label: for 62 kg (608 N) the total's 2.55 reads as 2.55 BW
    or 4.19 BW, both a walking knee's. BW is read (implant data are normalised to body weight far more
    often than written in kN) and the note names the kN reading and --unit kN, which scores it exactly."""
    results, t, mcf, lcf = shipped
    p = write_csv(tmp_path / "kn.csv", ("time", "medial", "lateral", "total"), (t, mcf / 1000, lcf / 1000, (mcf + lcf) / 1000))
    result = compare_file(results, p)
    (note,) = [n for n in result.notes if n.startswith("unit: BW (assumed")]
    assert f"total {(mcf + lcf).max() / 1000:.2f} BW" in note and f"total {(mcf + lcf).max() / BW:.2f} BW" in note
    assert "--unit kN" in note
    assert_identical(compare_file(results, p, unit="kN"))


def test_an_unlabelled_bw_file_reads_when_kn_would_be_too_high(shipped, tmp_path):
    """The same run in BW: its total 4.19 read as kN would be 6.9 BW (over 6), its medial 3.28 5.4 BW
    (over 5): BW is the only plausible reading and is taken, RMSE 0, with no word of kN."""
    results, t, mcf, lcf = shipped
    p = write_csv(tmp_path / "bw.csv", ("time", "medial", "lateral", "total"), (t, mcf / BW, lcf / BW, (mcf + lcf) / BW))
    result = compare_file(results, p)
    assert_identical(result)
    assert any(n.startswith("unit: BW (assumed from the values: the only one of BW/%BW/N/lbf/kN") for n in result.notes)


def test_an_unlabelled_bw_file_that_reads_as_kn_too_is_read_as_bw(shipped, tmp_path):
    """The run's curves at 0.6 of their size in BW (total 2.5 BW; as kN 4.1 BW): read as BW, as written."""
    results, t, mcf, lcf = shipped
    k = 0.6 / BW
    p = write_csv(tmp_path / "bw.csv", ("time", "medial", "lateral", "total"), (t, k * mcf, k * lcf, k * (mcf + lcf)))
    result = compare_file(results, p)
    assert result.metrics["total"].r == pytest.approx(1.0)
    model, measured = result.metrics["total"].model_peaks_bw, result.metrics["total"].measured_peaks_bw
    assert np.allclose(measured, 0.6 * np.asarray(model), rtol=1e-6)  # read as BW: 0.6 of the run's, not 0.6 × 1.65


def test_a_file_plausible_only_in_kn_is_not_assumed_kn(shipped, tmp_path):
    """Peaks of 0.9 (total) read as BW are under the 1 BW floor, as kN (1.48 BW) plausible: kN is never
    assumed, the message says so and gives --unit kN."""
    results, t, mcf, lcf = shipped
    k = 0.9 / (mcf + lcf).max()
    p = write_csv(tmp_path / "m.csv", ("time", "medial", "lateral", "total"), (t, k * mcf, k * lcf, k * (mcf + lcf)))
    with pytest.raises(UnloaderError, match=r"read plausibly only as kN .*total 1\.48 BW.*--unit kN") as err:
        compare_file(results, p)
    assert "\n" not in str(err.value)


def test_the_command_says_the_kn_reading_of_an_unlabelled_file(shipped, tmp_path, capsys):
    from pipeline.cli import main

    results, t, mcf, lcf = shipped
    p = write_csv(tmp_path / "kn.csv", ("time", "medial", "lateral"), (t, mcf / 1000, lcf / 1000))
    assert main(["compare", str(results), str(p), "--no-plot"]) == 0
    assert "give --unit kN if the file is in kN" in capsys.readouterr().out
    assert main(["compare", str(results), str(p), "--no-plot", "--unit", "kN"]) == 0
    assert "unit: kN (declared)" in capsys.readouterr().out


# --------------------------------------------------------------------------- J: shares of the total in %


def shares(mcf, lcf):
    total = mcf + lcf
    return 100 * mcf / np.maximum(total, 1.0), 100 * lcf / np.maximum(total, 1.0)


def test_medial_and_lateral_shares_in_percent_are_refused(shipped, tmp_path):
    """`Medial (%)`/`Lateral (%)` holding 100·MCF/total and 100·LCF/total beside `Total (N)`: they sum to 100
    on every loaded row, which no two compartment forces in %BW do; read as %BW (as before) they scored
    the run's own shares against its forces."""
    results, t, mcf, lcf = shipped
    medial, lateral = shares(mcf, lcf)
    p = write_csv(tmp_path / "share.csv", ("Time (s)", "Total (N)", "Medial (%)", "Lateral (%)"), (t, mcf + lcf, medial, lateral))
    with pytest.raises(UnloaderError) as err:
        compare_file(results, p)
    text = str(err.value)
    assert "\n" not in text and "share.csv" in text and "'Medial (%)'" in text and "'Lateral (%)'" in text
    assert "sum to 100 on every loaded row" in text and "shares of the total, not forces; give the compartment forces (N or BW)" in text


def test_shares_without_a_total_and_zero_in_swing_are_refused_unless_a_unit_is_given(shipped, tmp_path):
    """No total column, both shares written 0 where the knee is unloaded: the loaded rows still sum to 100.
    With --unit the file is read as declared (the user's word)."""
    results, t, mcf, lcf = shipped
    medial, lateral = shares(mcf, lcf)
    swing = (mcf + lcf) < 0.2 * (mcf + lcf).max()
    medial[swing], lateral[swing] = 0.0, 0.0
    p = write_csv(tmp_path / "share.csv", ("time", "Medial (%)", "Lateral (%)"), (t, medial, lateral))
    with pytest.raises(UnloaderError, match="sum to 100 on every loaded row"):
        compare_file(results, p)
    result = compare_file(results, p, unit="%BW")
    assert set(result.metrics) == {"medial", "lateral"} and any("unit: %BW (declared)" in n for n in result.notes)


def test_forces_in_percent_body_weight_labelled_percent_still_read(shipped, tmp_path):
    """The run's own forces in %BW under a bare `(%)` label: their sum is the total (40-420 %BW), not 100: read, RMSE 0."""
    results, t, mcf, lcf = shipped
    p = write_csv(tmp_path / "pct.csv", ("time", "Medial (%)", "Lateral (%)"), (t, 100 * mcf / BW, 100 * lcf / BW))
    result = compare_file(results, p)
    assert_identical(result)
    assert any("unit: %BW (from the column names)" in n for n in result.notes)


# --------------------------------------------------------------------------- H: a folder or another file as the results


def test_a_run_folder_names_the_results_file_inside(shipped, tmp_path, capsys):
    """`unloader compare OUT_DIR MEASURED` with the run's -o folder (its .h5 one level down, beside its .sto files)."""
    from pipeline.cli import main

    results, t, mcf, lcf = shipped
    out = tmp_path / "out"
    (out / "walk1").mkdir(parents=True)
    inside = write_results(out / "walk1" / "walk1.h5", t, mcf, lcf)
    (out / "walk1" / "walk1_knee_loads.sto").write_text("knee loads\nendheader\ntime\tMCF\n0\t1\n")
    measured = write_csv(tmp_path / "m.csv", ("time", "medial_N"), (t, mcf))
    with pytest.raises(UnloaderError, match="is a folder: give the results file \\(.h5\\) inside it") as err:
        read_run(out)
    assert str(inside) in str(err.value) and "Errno" not in str(err.value)
    assert main(["compare", str(out), str(measured), "--no-plot"]) == 2
    text = capsys.readouterr().err
    assert text.count("\n") == 1 and "is a folder" in text and str(inside) in text and "errno" not in text.lower()
    assert main(["compare", str(inside), str(measured), "--no-plot"]) == 0


def test_a_folder_of_several_runs_or_none_is_refused_without_naming_one(shipped, tmp_path):
    results, t, mcf, lcf = shipped
    for name in ("a", "b"):
        (tmp_path / "batch" / name).mkdir(parents=True)
        write_results(tmp_path / "batch" / name / f"{name}.h5", t, mcf, lcf)
    with pytest.raises(UnloaderError, match=r"is a folder: give the results file \(.h5\) inside it \(it holds several\)"):
        read_run(tmp_path / "batch")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "other.h5").write_bytes(b"not hdf5")
    with pytest.raises(UnloaderError, match=r"inside it \(it holds none\)"):
        read_run(tmp_path / "empty")


def test_a_file_that_is_not_hdf5_is_named_so(shipped, tmp_path):
    """The run's _knee_loads.sto given instead of its .h5: one line, the .h5 beside it named; any other file: one line."""
    results, t, mcf, lcf = shipped
    run = write_results(tmp_path / "walk1.h5", t, mcf, lcf)
    sto = tmp_path / "walk1_knee_loads.sto"
    sto.write_text("knee loads\nendheader\ntime\tMCF\n0\t1\n")
    with pytest.raises(UnloaderError) as err:
        read_run(sto)
    assert str(err.value) == f"{sto}: not an HDF5 results file of `unloader run` (the one beside it is {run})"
    (tmp_path / "alone").mkdir()
    other = tmp_path / "alone" / "notes.txt"
    other.write_text("hello\n")
    with pytest.raises(UnloaderError) as err:
        read_run(other)
    assert str(err.value) == f"{other}: not an HDF5 results file of `unloader run`"
    with pytest.raises(UnloaderError, match="file not found"):
        read_run(tmp_path / "missing.h5")


def test_shares_as_fractions_and_columns_named_as_shares_are_refused(shipped, tmp_path):
    """Red team 11: fractions summing to 1 were read as BW, a lone `Medial share (%)` beside `Total (N)` as
    %BW and `medial_fraction` beside `total_N` as newtons: each scored a share against a force."""
    results, t, mcf, lcf = shipped
    medial, lateral = (s / 100 for s in shares(mcf, lcf))
    fractions = write_csv(tmp_path / "f.csv", ("time", "medial", "lateral"), (t, medial, lateral))
    with pytest.raises(UnloaderError, match="sum to 1 on every loaded row"):
        compare_file(results, fractions)
    for names in (("Time (s)", "Total (N)", "Medial share (%)"), ("time", "total_N", "medial_fraction"),
                  ("time", "medial_ratio", "lateral_ratio")):
        p = write_csv(tmp_path / "s.csv", names, (t, mcf + lcf, 100 * medial) if len(names) == 3 and "Total" in names[1]
                      else (t, mcf + lcf, medial) if "total" in names[1] else (t, medial, lateral))
        with pytest.raises(UnloaderError, match="(is named as a share|shares) of the total, not (a force|forces)"):
            compare_file(results, p)
