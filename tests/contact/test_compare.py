"""`unloader compare`: metrics with closed forms, the readers, the command, and a JAM curve."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from pipeline.compare import (
    RunForces,
    compare_curves,
    compare_forces,
    compare_run,
    parse_columns,
    peak_pair,
    percent_of_cycle,
    read_measured,
    read_run,
)
from pipeline.errors import UnloaderError
from pipeline.units import STANDARD_GRAVITY

X = np.linspace(0.0, 1.0, 401)
TWO_PEAKS = 2.5 * np.exp(-((X - 0.25) / 0.08) ** 2) + 2.0 * np.exp(-((X - 0.75) / 0.08) ** 2) + 0.8 * np.exp(-((X - 0.5) / 0.3) ** 2)


def test_offset_curve_closed_forms():
    m = compare_curves(X, TWO_PEAKS + 0.3, TWO_PEAKS)
    assert m.rmse_bw == pytest.approx(0.3) and m.r == pytest.approx(1.0)
    assert m.first_peak_error_bw == pytest.approx(0.3) and m.second_peak_error_bw == pytest.approx(0.3)
    assert m.first_peak_dt == 0 and m.second_peak_dt == 0


def test_scaled_curve_closed_forms():
    """model = k·measured: r = 1, RMSE = |k − 1|·rms(measured), peak errors (k − 1)·peaks."""
    k = 0.8
    m = compare_curves(X, k * TWO_PEAKS, TWO_PEAKS)
    assert m.r == pytest.approx(1.0)
    assert m.rmse_bw == pytest.approx(0.2 * np.sqrt(np.mean(TWO_PEAKS**2)))
    first, second = m.measured_peaks_bw
    assert m.first_peak_error_bw == pytest.approx(-0.2 * first) and m.second_peak_error_bw == pytest.approx(-0.2 * second)


def test_orthogonal_curves_have_zero_correlation():
    x = np.arange(400) / 400.0
    m = compare_curves(x, 1.0 + np.sin(2 * np.pi * x), 1.0 + np.cos(2 * np.pi * x))
    assert m.r == pytest.approx(0.0, abs=1e-12)
    assert m.rmse_bw == pytest.approx(1.0)  # rms of sin − cos = sqrt(2)·(1/sqrt(2))


def test_shifted_peaks_give_their_time_error():
    shifted = np.interp(X - 0.02, X, TWO_PEAKS)  # model late by 0.02
    m = compare_curves(X, shifted, TWO_PEAKS)
    assert m.first_peak_dt == pytest.approx(0.02, abs=1e-9) and m.second_peak_dt == pytest.approx(0.02, abs=1e-9)


def test_peaks_found_in_each_half_of_the_loaded_span():
    i1, i2 = peak_pair(X, TWO_PEAKS)
    assert X[i1] == pytest.approx(0.25, abs=0.01) and X[i2] == pytest.approx(0.75, abs=0.01)


def test_model_interpolated_on_the_measured_samples_inside_the_window():
    t_model = np.linspace(0.1, 0.9, 81)
    c = compare_forces(t_model, {"medial": np.interp(t_model, X, TWO_PEAKS)}, X, {"medial": TWO_PEAKS})
    assert c.x.min() >= 0.1 and c.x.max() <= 0.9 and c.metrics["medial"].rmse_bw < 5e-3
    assert "outside the run's window" in c.notes[0]
    with pytest.raises(UnloaderError, match="overlap"):
        compare_forces(t_model + 10.0, {"medial": t_model}, X, {"medial": TWO_PEAKS})


def test_percent_of_cycle():
    np.testing.assert_allclose(percent_of_cycle([1.0, 1.5, 2.0], 1.0, 2.0), [0.0, 50.0, 100.0])
    with pytest.raises(UnloaderError):
        percent_of_cycle([1.0], 2.0, 1.0)


def write(path, text):
    path.write_text(text)
    return path


def test_csv_percent_cycle_in_bw_detected_by_name(tmp_path):
    p = write(tmp_path / "m.csv", "gait_cycle_pct,medial_BW,lateral_BW,total_BW\n0,1,0.5,1.5\n50,2,1,3\n100,1,0.5,1.5\n")
    m = read_measured(p)
    assert m.x_kind == "percent" and m.unit == "BW" and set(m.curves) == {"medial", "lateral", "total"}
    assert m.columns["unit"].startswith("BW (from the column names")


def test_sto_in_newtons_and_percent_bw(tmp_path):
    sto = write(tmp_path / "m.sto", "forces\nversion=1\nendheader\ntime\tMCF_N\tLCF_N\n0.0\t1000\t500\n0.1\t1500\t600\n")
    m = read_measured(sto)
    assert m.x_kind == "time" and m.unit == "N" and m.columns["medial"] == "MCF_N"
    pct = write(tmp_path / "p.csv", "time;medial %BW;lateral %BW\n0;150;50\n0.1;200;60\n")
    assert read_measured(pct).curves["medial"].tolist() == [1.5, 2.0]


def test_unit_assumed_from_values_and_declared(tmp_path):
    p = write(tmp_path / "m.csv", "t,med,lat\n0,1.2,0.4\n0.1,2.2,0.9\n")
    m = read_measured(p)
    assert m.unit == "BW" and "assumed" in m.columns["unit"]
    assert read_measured(p, unit="N").unit == "N"


def test_reader_errors_are_one_line_user_errors(tmp_path):
    with pytest.raises(UnloaderError, match="no medial, lateral or total"):
        read_measured(write(tmp_path / "a.csv", "time,force\n0,1\n1,2\n"))
    with pytest.raises(UnloaderError, match="several medial"):
        read_measured(write(tmp_path / "b.csv", "time,MCF_trial1,MCF_trial2\n0,1,1\n1,2,2\n"))
    with pytest.raises(UnloaderError, match="increase"):
        read_measured(write(tmp_path / "c.csv", "time,MCF\n1,1\n0,2\n"))
    with pytest.raises(UnloaderError, match="not a number") as err:
        read_measured(write(tmp_path / "d.csv", "time,MCF\n0,1\n1,abc\n"))
    assert ":3" in str(err.value)  # the line
    with pytest.raises(UnloaderError, match="no column 'X'"):
        read_measured(write(tmp_path / "e.csv", "time,MCF\n0,1\n1,2\n"), columns={"medial": "X"})
    with pytest.raises(UnloaderError, match=r"\.sto, \.mot or \.csv"):
        read_measured(write(tmp_path / "f.xlsx", "x"))
    with pytest.raises(UnloaderError, match="--columns"):
        parse_columns("medial")


def fake_results(path, time, medial, lateral, total, mass=60.0, cycle=(0.0, 1.0), toe_offs=None):
    with h5py.File(path, "w") as f:
        c = f.create_group("contact")
        c["time"], c["MCF"], c["LCF"], c["F_axial"] = time, medial, lateral, total
        ingest = f.create_group("ingest")
        ingest.attrs["subject_mass"] = mass
        events = ingest.create_group("events")
        events.attrs.update({"cycle_start": cycle[0], "cycle_end": cycle[1]})
        if toe_offs is not None:
            events["toe_offs"] = list(toe_offs)
    return path


def test_compare_command_end_to_end(tmp_path, capsys):
    from pipeline.cli import main

    bw = 60.0 * STANDARD_GRAVITY
    t = np.linspace(0.5, 1.5, 101)  # cycle 0.5-1.5 s: percent = 100 (t − 0.5)
    medial = np.interp((t - 0.5), X, TWO_PEAKS) * bw
    h5 = fake_results(tmp_path / "run.h5", t, medial, 0.5 * medial, 1.5 * medial, cycle=(0.5, 1.5))
    rows = "\n".join(f"{100 * x:.4f},{y - 0.1:.6f},{0.5 * y:.6f}" for x, y in zip(X, TWO_PEAKS))
    measured = write(tmp_path / "implant.csv", "percent_gait_cycle,medial_bw,lateral_bw\n" + rows + "\n")
    assert main(["compare", str(h5), str(measured), "--figure", str(tmp_path / "cmp.png")]) == 0
    out = capsys.readouterr().out
    medial_line = next(line for line in out.splitlines() if line.startswith("medial"))
    assert float(medial_line.split()[1]) == pytest.approx(0.1, abs=2e-3)  # the 0.1 BW offset
    assert (tmp_path / "cmp.png").stat().st_size > 1000
    assert main(["compare", str(h5), str(write(tmp_path / "bad.csv", "time,force\n0,1\n1,2\n"))]) == 2
    assert "no medial, lateral or total" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "implant.csv"), str(measured), "--no-plot"]) == 2


def test_compare_against_jam_comak_curves(tmp_path):
    """The lenhart2015 run's estimate with mesh arms against JAM's COMAK regional forces, through
    the file readers. Over JAM's whole record inside the run (``--over window``, 101 samples) the
    evidence table's numbers: medial RMSE 0.43 BW (r 0.98), lateral 0.20 BW (r 0.82); over the
    run's gait cycle (the default; 2 of JAM's samples, 1.26 s and 2.32 s, lie just outside it)
    medial 0.43 BW, lateral 0.20 BW. Peaks in the halves of the right stance (heel strike 1.263 s, toe off 1.942 s)."""
    from contact_evidence import contact_for, jam_reference

    c = contact_for("lenhart2015_overground17", "estimate", "mesh")
    h5 = fake_results(tmp_path / "run.h5", c.time, c.MCF, c.LCF, c.F_axial, mass=62.0, cycle=(1.2628, 2.3105),
                      toe_offs=(1.9417,))
    jam = jam_reference()
    rows = "\n".join(f"{t:.4f},{m:.3f},{l:.3f},{s:.3f}" for t, m, l, s in zip(jam["time"], jam["medial"], jam["lateral"], jam["total"]))
    measured = read_measured(write(tmp_path / "jam.csv", "time,medial_N,lateral_N,total_N\n" + rows + "\n"))
    window = compare_run(read_run(h5), measured, over="window")
    assert window.metrics["medial"].rmse_bw == pytest.approx(0.43, abs=0.005) and window.metrics["medial"].r == pytest.approx(0.98, abs=0.01)
    assert window.metrics["lateral"].rmse_bw == pytest.approx(0.20, abs=0.005) and window.metrics["lateral"].r == pytest.approx(0.82, abs=0.01)
    assert window.metrics["medial"].samples == 101
    result = compare_run(read_run(h5), measured)
    assert result.metrics["medial"].samples == 99 and result.metrics["medial"].rmse_bw == pytest.approx(0.43, abs=0.01)
    assert result.metrics["lateral"].rmse_bw == pytest.approx(0.20, abs=0.005)
    assert result.metrics["total"].r == pytest.approx(0.97, abs=0.01)
    # JAM's second medial peak is higher than ours (COMAK's gastrocnemius carries the knee flexion)
    assert result.metrics["medial"].second_peak_error_bw < 0
    # the first peak is in early stance, not the second's shoulder (the old loaded-span split gave 3.64 and 3.61 BW)
    first, second = result.metrics["medial"].measured_peaks_bw
    assert first < second - 0.5


def test_run_forces_in_bw():
    run = RunForces(np.array([0.0, 0.5, 1.0]), {"medial": np.array([0.0, 9.80665, 0.0]) * 100}, 100.0, 0.0, 1.0)
    x = np.linspace(0, 100, 11)
    from pipeline.compare import MeasuredForces

    meas = MeasuredForces(x, "percent", {"medial": 1.0 - np.abs(x - 50) / 50}, "BW", {})
    assert compare_run(run, meas).metrics["medial"].rmse_bw == pytest.approx(0.0, abs=1e-12)


def test_total_is_what_a_tibial_tray_measures(tmp_path):
    """At lift-off the loaded condyle carries the tissue's tension too: the run's total is MCF + LCF
    (what an instrumented tray measures), not F_axial."""
    t = np.linspace(0.0, 1.0, 11)
    mcf, lcf = 1500.0 + 100 * t, np.zeros(11)
    h5 = fake_results(tmp_path / "run.h5", t, mcf, lcf, mcf - 200.0, mass=60.0)
    rows = "\n".join(f"{a:.3f},{m:.3f}" for a, m in zip(t, mcf))
    measured = read_measured(write(tmp_path / "m.csv", "time,total_N\n" + rows + "\n"))
    assert compare_run(read_run(h5), measured).metrics["total"].rmse_bw == pytest.approx(0.0, abs=1e-9)
