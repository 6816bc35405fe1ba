"""`unloader compare` on measured files as labs write them: units, dropouts, time bases, column names.

Closed forms throughout: a measured file holding the run's own curves, in any unit or layout,
must give RMSE 0 and r 1 once read; a file with dropouts must give the metrics of the same file
without them (within what the missing samples carry); what cannot be read unambiguously is refused
with one line naming the file, the column and what to do.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from pipeline.compare import compare_run, read_measured, read_run
from pipeline.errors import UnloaderError
from pipeline.units import STANDARD_GRAVITY

MASS = 72.6
BW = MASS * STANDARD_GRAVITY
T = np.linspace(0.5, 2.5, 121)  # the run: 60 Hz, trial clock from 0.5 s
CYCLE = (1.2452, 2.4588)
TOE_OFF = CYCLE[0] + 0.6 * (CYCLE[1] - CYCLE[0])
LBF_N = 0.45359237 * 9.80665  # the pound-force by definition (avoirdupois pound × standard gravity), not the module's


def two_peaks(t):
    """A knee-like total curve over the gait cycle (BW): peaks 2.6 and 2.3 BW, a valley, swing ~0.3 BW."""
    p = (np.asarray(t) - CYCLE[0]) / (CYCLE[1] - CYCLE[0]) % 1.0
    stance = 2.6 * np.exp(-((p - 0.15) / 0.07) ** 2) + 2.3 * np.exp(-((p - 0.47) / 0.07) ** 2) + 1.2 * np.exp(-((p - 0.3) / 0.12) ** 2)
    return 0.3 + stance


MEDIAL_BW = 0.68 * two_peaks(T)
LATERAL_BW = 0.32 * two_peaks(T) + 0.05 * np.sin(2 * np.pi * (T - 0.5))
TOTAL_BW = MEDIAL_BW + LATERAL_BW


@pytest.fixture
def run_file(tmp_path):
    return make_run(tmp_path / "run.h5")


def make_run(path, side="l", trial_start=0.5):
    with h5py.File(path, "w") as f:
        c = f.create_group("contact")
        c["time"], c["MCF"], c["LCF"], c["F_axial"] = T, MEDIAL_BW * BW, LATERAL_BW * BW, TOTAL_BW * BW
        ingest = f.create_group("ingest")
        ingest.attrs["subject_mass"] = MASS
        ingest["time"] = np.linspace(trial_start, 4.0, 211)
        events = ingest.create_group("events")
        events.attrs.update({"cycle_start": CYCLE[0], "cycle_end": CYCLE[1], "side": side})
        events["toe_offs"] = [CYCLE[0] - 0.5, TOE_OFF]
    return path


def write_csv(path, names, columns, delimiter=",", fmt="{:.10g}", units_row=None):
    lines = [delimiter.join(names)]
    if units_row:
        lines.append(delimiter.join(units_row))
    for row in zip(*columns):
        lines.append(delimiter.join(fmt.format(v) if isinstance(v, float) and np.isfinite(v) else ("" if v != v else str(v)) for v in row))
    path.write_text("\n".join(lines) + "\n")
    return path


def compare_file(run_file, path, **kwargs):
    run = read_run(run_file)
    offset, over = kwargs.pop("time_offset", None), kwargs.pop("over", "cycle")
    measured = read_measured(path, body_weight_n=run.mass_kg * STANDARD_GRAVITY, side=run.side, **kwargs)
    return compare_run(run, measured, time_offset=offset, over=over)


def assert_identical(result, compartments=("medial", "lateral", "total")):
    assert set(result.metrics) == set(compartments)
    for m in result.metrics.values():
        assert m.rmse_bw == pytest.approx(0.0, abs=1e-6) and m.r == pytest.approx(1.0, abs=1e-9)
        assert m.first_peak_error_bw == pytest.approx(0.0, abs=1e-6) and m.second_peak_error_bw == pytest.approx(0.0, abs=1e-6)


# --------------------------------------------------------------------------- units


PER_UNIT = {"N": BW, "kN": BW / 1000.0, "lbf": BW / LBF_N, "kgf": MASS, "BW": 1.0, "%BW": 100.0}  # one BW in each


@pytest.mark.parametrize(
    "names, unit",
    [
        (("medial_N", "lateral_N", "total_N"), "N"),
        (("medial (kN)", "lateral (kN)", "total (kN)"), "kN"),
        (("medial (lbf)", "lateral (lbf)", "total (lbf)"), "lbf"),
        (("medial [kg]", "lateral [kg]", "total [kg]"), "kgf"),
        (("medial [kgf]", "lateral [kgf]", "total [kgf]"), "kgf"),
        (("MCF_BW", "LCF_BW", "TCF_BW"), "BW"),
        (("Medial [%BW]", "Lateral [%BW]", "Total [%BW]"), "%BW"),
        (("medial %BW", "lateral %BW", "total %BW"), "%BW"),
        (("medial_pctBW", "lateral_pctBW", "total_pctBW"), "%BW"),
    ],
)
def test_labelled_units_give_the_run_back(run_file, tmp_path, names, unit):
    """The run's own curves written in N, kN, lbf, kgf, BW or %BW and labelled: RMSE 0, r 1."""
    k = PER_UNIT[unit]
    p = write_csv(tmp_path / "m.csv", ("time", *names), (T, MEDIAL_BW * k, LATERAL_BW * k, TOTAL_BW * k))
    result = compare_file(run_file, p)
    assert_identical(result)
    assert any(f"unit: {unit} (from the column names)" in n for n in result.notes)


def test_a_measured_curve_in_kn_with_an_offset_keeps_its_offset(run_file, tmp_path):
    """0.1 BW above the run, written in kN: RMSE 0.1 BW exactly (kN read as BW would give ~0.1·(1 − 0.71) off)."""
    k = BW / 1000.0
    p = write_csv(tmp_path / "m.csv", ("time", "medial (kN)"), (T, (MEDIAL_BW - 0.1) * k))
    m = compare_file(run_file, p).metrics["medial"]
    assert m.rmse_bw == pytest.approx(0.1, abs=1e-9) and m.r == pytest.approx(1.0)


def test_units_row_and_storage_header(run_file, tmp_path):
    p = write_csv(tmp_path / "m.csv", ("time", "medial", "lateral"), (T, MEDIAL_BW * BW / 1000, LATERAL_BW * BW / 1000),
                  units_row=("s", "kN", "kN"))
    result = compare_file(run_file, p)
    assert_identical(result, ("medial", "lateral"))
    assert any("kN (from the units row)" in n for n in result.notes)
    rows = "\n".join(f"{t:.8f}\t{m:.10g}" for t, m in zip(T, MEDIAL_BW * BW / LBF_N))
    sto = tmp_path / "m.sto"
    sto.write_text(f"implant\nversion=1\nunits=lbf\nendheader\ntime\tmedial\n{rows}\n")
    assert_identical(compare_file(run_file, sto), ("medial",))


def test_unlabelled_units_inferred_only_when_one_reading_is_plausible(run_file, tmp_path):
    """No labels: N and BW are each the only reading giving a walking knee's peaks for 72.6 kg;
    %BW peaks (100-600) read as 1-6 BW in %BW and as 1.6-9 BW·0.62 in lbf: refused, with --unit as the way out."""
    for k, unit in ((BW, "N"), (1.0, "BW")):
        p = write_csv(tmp_path / f"{unit}.csv", ("time", "medial", "lateral", "total"), (T, MEDIAL_BW * k, LATERAL_BW * k, TOTAL_BW * k))
        result = compare_file(run_file, p)
        assert_identical(result)
        assert any(f"unit: {unit} (assumed from the values" in n for n in result.notes)
    pct = write_csv(tmp_path / "pct.csv", ("percent", "medial", "lateral", "total"),
                    (100 * np.linspace(0, 1, 101), *(100 * np.interp(CYCLE[0] + np.linspace(0, 1, 101) * (CYCLE[1] - CYCLE[0]), T, c)
                                                     for c in (MEDIAL_BW, LATERAL_BW, TOTAL_BW))))
    with pytest.raises(UnloaderError, match=r"more than one unit.*as %BW: .*total 3\.\d\d BW.*as lbf.*--unit \(%BW/lbf\)") as err:
        compare_file(run_file, pct)
    assert "\n" not in str(err.value) and "pct.csv" in str(err.value)
    result = compare_file(run_file, pct, unit="%BW")
    for m in result.metrics.values():  # the run sampled at 1 % of the cycle: only interpolation error
        assert m.rmse_bw < 0.02 and m.r > 0.999


def test_newtons_are_not_taken_for_percent_body_weight(run_file, tmp_path):
    """The red-team case: %BW without a label was read as N. Now N needs the run's weight to give 1-6 BW:
    1000 (as N: 1.4 BW; as %BW: 10 BW, too high) is N; 300 (as N: 0.42 BW, too low) is not."""
    total = TOTAL_BW / TOTAL_BW.max()
    p = write_csv(tmp_path / "n.csv", ("time", "total"), (T, 1000.0 * total))
    result = compare_file(run_file, p)
    assert result.metrics["total"].model_peaks_bw[0] > 0 and "unit: N (assumed" in result.notes[1]
    q = write_csv(tmp_path / "q.csv", ("time", "total"), (T, 300.0 * total))
    assert "unit: N" not in compare_file(run_file, q, unit="%BW").notes[1]
    with pytest.raises(UnloaderError, match="more than one unit"):
        compare_file(run_file, q)  # 3 BW as %BW, 3·4.45/7.12 = 1.9 BW as lbf


@pytest.mark.parametrize("label", ["kips", "N/BW", "dyn", "volts"])
def test_unknown_unit_labels_are_refused(run_file, tmp_path, label):
    p = write_csv(tmp_path / "m.csv", ("time", f"medial ({label})"), (T, MEDIAL_BW * BW))
    with pytest.raises(UnloaderError, match=r"not one I read \(N, kN, lbf") as err:
        compare_file(run_file, p)
    assert label in str(err.value) and f"column medial ({label})" in str(err.value) and "m.csv" in str(err.value)


def test_declared_unit_must_agree_with_a_label_and_absurd_peaks_are_refused(run_file, tmp_path):
    p = write_csv(tmp_path / "m.csv", ("time", "medial_N"), (T, MEDIAL_BW * BW))
    with pytest.raises(UnloaderError, match="--unit kN but the column says 'N'"):
        compare_file(run_file, p, unit="kN")
    wrong = write_csv(tmp_path / "w.csv", ("time", "medial_BW"), (T, MEDIAL_BW * BW))  # newtons labelled BW
    with pytest.raises(UnloaderError, match=r"peaks at 1\.5\de\+03 BW.*not a knee's load"):
        compare_file(run_file, wrong)


def test_compression_negative_is_flipped(run_file, tmp_path):
    p = write_csv(tmp_path / "m.csv", ("time", "MCF_N", "LCF_N"), (T, -MEDIAL_BW * BW, -LATERAL_BW * BW))
    result = compare_file(run_file, p)
    assert_identical(result, ("medial", "lateral"))
    assert any("'MCF_N' is negative in compression: sign flipped" in n for n in result.notes)


# --------------------------------------------------------------------------- dropouts


def measured_with_error():
    """A measured curve that differs from the run (an offset and a wobble): metrics not trivially 0."""
    return MEDIAL_BW * 0.9 + 0.1 + 0.08 * np.sin(9 * T), LATERAL_BW + 0.05 * np.cos(7 * T)


@pytest.mark.parametrize("blank", ["", "NaN", "NA", "nan", "-"])
def test_dropouts_are_left_out_per_column(run_file, tmp_path, blank):
    """Telemetry dropouts in the medial column only: lateral keeps all its samples and its exact metrics;
    medial's metrics move no more than the 9 missing samples (of 121) can move them. Scored over the
    run's window (--over window: all 121 samples; the default, the gait cycle, is tested below)."""
    medial, lateral = measured_with_error()
    full = compare_file(run_file, write_csv(tmp_path / "full.csv", ("time", "medial_N", "lateral_N"), (T, medial * BW, lateral * BW)),
                        over="window")
    cells = [f"{v:.10g}" for v in medial * BW]
    for i in (3, 40, 41, 42, 43, 44, 80, 81, 110):
        cells[i] = blank
    p = write_csv(tmp_path / "gap.csv", ("time", "medial_N", "lateral_N"), (T, cells, lateral * BW))
    gapped = compare_file(run_file, p, over="window")
    assert gapped.metrics["lateral"].samples == 121 and gapped.metrics["medial"].samples == 112
    assert gapped.metrics["lateral"].rmse_bw == full.metrics["lateral"].rmse_bw
    assert gapped.metrics["medial"].rmse_bw == pytest.approx(full.metrics["medial"].rmse_bw, rel=0.05)
    assert gapped.metrics["medial"].r == pytest.approx(full.metrics["medial"].r, abs=0.005)
    for a, b in zip(gapped.metrics["medial"].measured_peaks_bw, full.metrics["medial"].measured_peaks_bw):
        assert a == pytest.approx(b, abs=0.02)
    assert any("medial: compared on the 112 of 121 samples" in n for n in gapped.notes)


def test_a_single_nan_leaves_the_metrics_and_too_many_are_refused(run_file, tmp_path):
    medial = MEDIAL_BW.copy()
    medial[60] = np.nan
    assert_identical(compare_file(run_file, write_csv(tmp_path / "one.csv", ("time", "medial_BW"), (T, medial))), ("medial",))
    medial[:85] = np.nan  # the run's gait cycle is samples 45-117 (73): 33 of them left
    with pytest.raises(UnloaderError, match="numbers in 33 of its 73 samples in the run's gait cycle.*too few"):
        compare_file(run_file, write_csv(tmp_path / "many.csv", ("time", "medial_BW"), (T, medial)))
    with pytest.raises(UnloaderError, match="numbers in 36 of its 121 samples in the run's window.*too few"):
        compare_file(run_file, write_csv(tmp_path / "many.csv", ("time", "medial_BW"), (T, medial)), over="window")


def test_words_in_cells_are_refused_with_line_and_column(run_file, tmp_path):
    cells = [f"{v:.10g}" for v in MEDIAL_BW]
    cells[40] = "n.a"
    with pytest.raises(UnloaderError, match=r"m\.csv:42:column medial_BW: not a number: 'n\.a'"):
        compare_file(run_file, write_csv(tmp_path / "m.csv", ("time", "medial_BW"), (T, cells)))


def test_decimal_commas_with_semicolons(run_file, tmp_path):
    rows = "\n".join(f"{t:.8f};{m:.8f}".replace(".", ",") for t, m in zip(T, MEDIAL_BW * BW))
    p = tmp_path / "eu.csv"
    p.write_text("time;medial_N\n" + rows + "\n")
    result = compare_file(run_file, p)
    assert result.metrics["medial"].rmse_bw < 1e-6 and "decimal commas read as points" in result.notes


@pytest.mark.parametrize("delimiter, decimal", [(",", "."), (";", ","), ("\t", "."), (" ", ".")])
def test_every_field_quoted_as_csv_quote_all_writes_it(run_file, tmp_path, delimiter, decimal):
    """A file written by the csv module with QUOTE_ALL (every cell "1.2500", as pandas/MATLAB/DAQ exports
    can write): read as the csv module reads it back, the run's own curves again; a quoted word is still refused."""
    import csv

    path = tmp_path / "quoted.csv"
    rows = [[f"{v:.10g}".replace(".", decimal) for v in row] for row in zip(T, MEDIAL_BW * BW, LATERAL_BW * BW)]
    with path.open("w", newline="") as f:
        writer = csv.writer(f, delimiter=delimiter, quoting=csv.QUOTE_ALL)
        writer.writerows([["Time (s)", "Medial force (N)", "Lateral force (N)"], *rows])
    assert path.read_text().splitlines()[1].startswith('"0' + decimal + '5"' + delimiter)
    read_back = np.array([[float(c.replace(",", ".")) for c in r] for r in list(csv.reader(path.open(), delimiter=delimiter))[1:]])
    measured = read_measured(path, body_weight_n=BW, side="l")
    np.testing.assert_array_equal(measured.x, read_back[:, 0])
    np.testing.assert_array_equal(measured.curves["medial"], read_back[:, 1])
    assert_identical(compare_file(run_file, path), ("medial", "lateral"))
    text = path.read_text().splitlines()
    text[30] = text[30].replace(text[30].split(delimiter)[1], '"n.a"', 1)
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(UnloaderError, match=r"quoted\.csv:31:column Medial force \(N\): not a number: 'n\.a'"):
        compare_file(run_file, path)


# --------------------------------------------------------------------------- time base


def on_cycle(fraction, curve):
    return np.interp(CYCLE[0] + fraction * (CYCLE[1] - CYCLE[0]), T, curve)


@pytest.mark.parametrize("name", ["stride_fraction", "cycle", "gait_cycle", "fraction"])
def test_a_0_1_fraction_of_the_cycle_is_percent(run_file, tmp_path, name):
    f = np.linspace(0, 1, 101)
    frac = compare_file(run_file, write_csv(tmp_path / "f.csv", (name, "medial_BW"), (f, on_cycle(f, MEDIAL_BW))))
    pct = compare_file(run_file, write_csv(tmp_path / "p.csv", ("percent", "medial_BW"), (100 * f, on_cycle(f, MEDIAL_BW))))
    assert frac.x_kind == "percent" and frac.x.max() == pytest.approx(100.0)
    assert frac.metrics["medial"].rmse_bw == pytest.approx(pct.metrics["medial"].rmse_bw, abs=1e-12)
    assert frac.metrics["medial"].rmse_bw < 0.01
    assert frac.metrics["medial"].r > 0.999


def test_percent_given_as_time_is_refused_then_read_with_x_percent(run_file, tmp_path):
    f = np.linspace(0, 1, 101)
    p = write_csv(tmp_path / "m.csv", ("time", "medial_BW"), (100 * f, on_cycle(f, MEDIAL_BW)))
    with pytest.raises(UnloaderError, match=r"covers 100 % of the run's gait cycle .* with 1 samples.*--x percent"):
        compare_file(run_file, p)
    assert compare_file(run_file, p, x_kind="percent").metrics["medial"].r > 0.999


def test_a_time_on_its_own_clock_is_read_from_the_first_frame_when_that_alone_fits(run_file, tmp_path):
    """Measured time from 0 while the trial starts at 0.5 s: compared as is, the curves would be
    0.5 s apart (the red-team's r = -0.55); the first-frame reading alone spans the cycle and
    follows the run: taken, with a note; --time-offset 0.5 says the same."""
    p = write_csv(tmp_path / "m.csv", ("time", "medial_N"), (T - 0.5, MEDIAL_BW * BW))
    taken = compare_file(run_file, p)
    assert_identical(taken, ("medial",))
    assert any("starts at 0 s, the trial at 0.5 s: read with 0 = the trial's first frame (--time-offset 0.5)" in n
               for n in taken.notes)
    assert_identical(compare_file(run_file, p, time_offset=0.5), ("medial",))
    as_is = compare_file(run_file, p, time_offset=0.0)  # the user says: same clock
    assert as_is.metrics["medial"].r < 0.5 and any("shifted by +0 s" in n for n in as_is.notes)
    assert any(n.startswith("time base? the medial curves agree best with the measured x moved by +") for n in as_is.notes)
    # a trial whose own clock starts at 0 is not suspect
    assert_identical(compare_file(make_run(tmp_path / "zero.h5", trial_start=0.0), write_csv(tmp_path / "z.csv", ("time", "medial_N"), (T, MEDIAL_BW * BW))), ("medial",))


def test_a_time_from_its_first_sample_period_is_read_like_one_from_0(run_file, tmp_path):
    """A DAQ export's first row at one sample period (0.01 s at 100 Hz) while its 0 is the trial's
    first frame: read from the first frame as a file from exactly 0 is (on the trial's clock the
    red team's eTibia file scored 0.8 BW RMSE, r 0.41)."""
    step = float(T[1] - T[0])
    for periods in (1, 2, 3):
        keep = T - 0.5 >= periods * step - 1e-12
        p = write_csv(tmp_path / "m.csv", ("time", "medial_N"), ((T - 0.5)[keep], (MEDIAL_BW * BW)[keep]))
        taken = compare_file(run_file, p)
        assert taken.metrics["medial"].rmse_bw < 1e-6 and taken.metrics["medial"].r > 0.999999
        assert any(f"starts at {(T - 0.5)[keep][0]:g} s, the trial at 0.5 s: read with 0 = the trial's first frame" in n
                   for n in taken.notes), taken.notes


def test_medial_and_lateral_exchanged_get_a_note(run_file, tmp_path):
    """A right-knee file's columns for a left knee (or labels swapped): scored as labelled, with a
    note that they fit exchanged; correctly labelled curves get no such note."""
    swapped = compare_file(run_file, write_csv(tmp_path / "s.csv", ("time", "medial_BW", "lateral_BW"), (T, LATERAL_BW, MEDIAL_BW)))
    assert swapped.metrics["medial"].rmse_bw > 0.1
    assert any(n.startswith("medial and lateral? the run's medial curve agrees with the measured lateral") for n in swapped.notes)
    right = compare_file(run_file, write_csv(tmp_path / "r.csv", ("time", "medial_BW", "lateral_BW"),
                                             (T, MEDIAL_BW + 0.05, 0.9 * LATERAL_BW)))
    assert not any(n.startswith("medial and lateral?") for n in right.notes)


def test_milliseconds_and_frames(run_file, tmp_path):
    assert_identical(compare_file(run_file, write_csv(tmp_path / "ms.csv", ("time (ms)", "medial_N"), (1000 * T, MEDIAL_BW * BW))), ("medial",))
    with pytest.raises(UnloaderError, match="covers 0 % of the run's gait cycle.*'time \\(ms\\)' for ms"):
        compare_file(run_file, write_csv(tmp_path / "ms2.csv", ("time", "medial_N"), (1000 * T, MEDIAL_BW * BW)))
    with pytest.raises(UnloaderError, match="column 'frame' counts frames"):
        compare_file(run_file, write_csv(tmp_path / "fr.csv", ("frame", "medial_N"), (np.arange(121.0), MEDIAL_BW * BW)))


@pytest.mark.parametrize("name, scale", [("percent_stance", 100.0), ("% stance", 100.0), ("stance_fraction", 1.0)])
def test_percent_of_stance_runs_from_heel_strike_to_the_next_toe_off(run_file, tmp_path, name, scale):
    f = np.linspace(0, 1, 101)
    stance = np.interp(CYCLE[0] + f * (TOE_OFF - CYCLE[0]), T, MEDIAL_BW)  # the run over its stance
    result = compare_file(run_file, write_csv(tmp_path / "st.csv", (name, "medial_BW"), (scale * f, stance)))
    assert result.x_kind == "stance" and result.metrics["medial"].rmse_bw < 0.01 and result.metrics["medial"].r > 0.999
    gait = compare_file(run_file, write_csv(tmp_path / "gc.csv", ("percent", "medial_BW"), (100 * f, stance)))
    assert gait.metrics["medial"].rmse_bw > 0.3  # the same numbers over the gait cycle are another curve


def test_a_long_recording_on_the_runs_clock_is_compared_where_they_overlap(run_file, tmp_path):
    t = np.arange(0.0, 8.0, 0.005)  # 200 Hz from 0 s to 8 s; the trial on the same clock from 0.5 s
    p = write_csv(tmp_path / "m.csv", ("time", "medial_N"), (t, np.interp(t, T, MEDIAL_BW * BW)))
    result = compare_file(run_file, p, time_offset=0.0)
    in_cycle = np.count_nonzero((t >= CYCLE[0]) & (t <= CYCLE[1]))
    assert result.metrics["medial"].rmse_bw < 1e-9 and result.metrics["medial"].samples == in_cycle == 242
    assert not any(n.startswith("time base?") for n in result.notes)
    assert any(n.startswith(f"{len(t) - 242} of {len(t)} measured samples outside the run's gait cycle") for n in result.notes)
    assert compare_file(run_file, p, time_offset=0.0, over="window").metrics["medial"].samples == 401


def test_a_late_measured_curve_is_flagged(run_file, tmp_path):
    """Measured 0.1 s late (8 % of the cycle): compared as given, with a note naming the shift that fixes it."""
    p = write_csv(tmp_path / "m.csv", ("time", "total_N"), (T + 0.1, TOTAL_BW * BW))
    note = next(n for n in compare_file(run_file, p).notes if n.startswith("time base?"))
    assert "moved by -0.1 s (r 1.00 against" in note


def test_a_measured_curve_covering_under_half_the_cycle_is_refused(run_file, tmp_path):
    inside = (T > 1.3) & (T < 1.8)  # 38 % of the gait cycle
    p = write_csv(tmp_path / "m.csv", ("time", "medial_N"), (T[inside], MEDIAL_BW[inside] * BW))
    with pytest.raises(UnloaderError, match=r"covers 38 % of the run's gait cycle.*at least 50 % and 10 needed"):
        compare_file(run_file, p)


# --------------------------------------------------------------------------- column names


@pytest.mark.parametrize(
    "names",
    [
        ("MCF", "LCF", "TCF"),
        ("Fz_medial", "Fz_lateral", "Fz"),
        ("Fmed", "Flat", "Ftot"),
        ("medial_force", "lateral_force", "total_force"),
        ("MEDIAL", "LATERAL", "TOTAL"),
        ("Med", "Lat", "Tot"),
        ("medial", "lateral", "axial"),
        ("medial_l", "lateral_l", "F_res"),
        ("left_medial", "left_lateral", "knee_contact_force"),
        ("medialContactForce", "lateralContactForce", "tibiofemoral"),
        ("MF", "LF", "TF"),
        ("MKCF_r", "LKCF_r", "KCF_r"),
    ],
)
def test_column_names_as_labs_write_them(run_file, tmp_path, names):
    p = write_csv(tmp_path / "m.csv", ("Time", *names), (T, MEDIAL_BW * BW, LATERAL_BW * BW, TOTAL_BW * BW))
    result = compare_file(run_file, p, unit="N")
    assert_identical(result)
    used = result.notes[0]
    assert f"medial = {names[0]!r}" in used and f"lateral = {names[1]!r}" in used and f"total = {names[2]!r}" in used


@pytest.mark.parametrize("side, other", [("l", "r"), ("r", "l")])
def test_both_knees_in_one_file_the_runs_knee_is_used(tmp_path, side, other):
    run_file = make_run(tmp_path / "run.h5", side=side)
    names = ("time", f"medial_{other}", f"lateral_{other}", f"medial_{side}", f"lateral_{side}")
    p = write_csv(tmp_path / "m.csv", names, (T, 2 * MEDIAL_BW, 2 * LATERAL_BW, MEDIAL_BW, LATERAL_BW))
    result = compare_file(run_file, p, unit="BW")
    assert_identical(result, ("medial", "lateral"))
    assert f"medial = 'medial_{side}'" in result.notes[0]


def test_sd_and_moment_columns_are_not_forces_and_a_surer_total_wins(run_file, tmp_path):
    names = ("time", "medial_mean", "medial_sd", "lateral_mean", "lateral_sd", "Fz", "F", "Mx", "total")
    cols = (T, MEDIAL_BW, 0 * T + 0.1, LATERAL_BW, 0 * T + 0.1, 0.95 * TOTAL_BW, 1.05 * TOTAL_BW, 0 * T + 0.02, TOTAL_BW)
    result = compare_file(run_file, write_csv(tmp_path / "m.csv", names, cols), unit="BW")
    assert_identical(result)
    assert "total = 'total'" in result.notes[0]
    assert any("columns not used: medial_sd, lateral_sd, Fz, F, Mx" in n for n in result.notes)
    with pytest.raises(UnloaderError, match=r"several total columns \(Fz, axial\)"):
        compare_file(run_file, write_csv(tmp_path / "t.csv", ("time", "Fz", "axial"), (T, TOTAL_BW, TOTAL_BW)), unit="BW")


def test_a_file_without_a_column_line_is_refused(run_file, tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("\n".join(f"{t},{m}" for t, m in zip(T, MEDIAL_BW * BW)) + "\n")
    with pytest.raises(UnloaderError, match=r"m\.csv:1: the first line is numbers, not a column line"):
        compare_file(run_file, p)


def test_command_line(run_file, tmp_path, capsys):
    from pipeline.cli import main

    p = write_csv(tmp_path / "m.csv", ("time", "MCF", "LCF", "TCF"), (T - 0.5, MEDIAL_BW * 100, LATERAL_BW * 100, TOTAL_BW * 100))
    assert main(["compare", str(run_file), str(p), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--unit" in err and "Traceback" not in err
    assert main(["compare", str(run_file), str(p), "--no-plot", "--unit", "%BW"]) == 0  # its 0 read as the first frame
    assert "read with 0 = the trial's first frame (--time-offset 0.5)" in capsys.readouterr().out
    assert main(["compare", str(run_file), str(p), "--no-plot", "--unit", "%BW", "--time-offset", "0.5"]) == 0
    out = capsys.readouterr().out
    assert float(next(line for line in out.splitlines() if line.startswith("lateral")).split()[1]) == pytest.approx(0.0, abs=1e-6)
    assert "columns: medial = 'MCF', lateral = 'LCF', total = 'TCF'" in out and "unit: %BW (declared)" in out


def test_a_title_line_and_a_units_row_around_the_column_line(run_file, tmp_path):
    rows = "\n".join(f"{t:.8f},{m:.10g},{l:.10g}" for t, m, l in zip(T, MEDIAL_BW * BW / LBF_N, LATERAL_BW * BW / LBF_N))
    p = tmp_path / "m.csv"
    p.write_text(f"eTibia subject 5, walk 3\nsampled at 60 Hz\nTime,Medial,Lateral\ns,lbf,lbf\n{rows}\n")
    result = compare_file(run_file, p)
    assert_identical(result, ("medial", "lateral"))
    assert "2 line(s) before the column line (line 3) skipped" in result.notes and "unit: lbf (from the units row)" in result.notes


def test_columns_by_position_in_a_file_without_a_column_line(run_file, tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("\n".join(f"{t},{m},{l}" for t, m, l in zip(T, MEDIAL_BW * BW, LATERAL_BW * BW)) + "\n")
    result = compare_file(run_file, p, columns={"x": "1", "medial": "2", "lateral": "3"})
    assert_identical(result, ("medial", "lateral"))


def test_an_orthoload_style_file_gives_its_axial_force_as_the_total(run_file, tmp_path):
    """Whitespace columns Time[s] Fx[N] Fy[N] Fz[N] F[N] Mx[Nm]: Fz (the axial force) is the total,
    the resultant F and the moment are reported as not used; Mx's Nm is no force unit but is not read."""
    fz = TOTAL_BW * BW
    cols = (T, 0.05 * fz, 0.1 * fz, fz, 1.01 * fz, 0 * T + 3.0)
    rows = "\n".join(" ".join(f"{v:.8f}" for v in row) for row in zip(*cols))
    p = tmp_path / "K5R_walk.txt"
    p.write_text("Time[s] Fx[N] Fy[N] Fz[N] F[N] Mx[Nm]\n" + rows + "\n")
    result = compare_file(run_file, p)
    assert_identical(result, ("total",))
    assert "total = 'Fz[N]'" in result.notes[0] and "columns not used: Fx[N], Fy[N], F[N], Mx[Nm]" in result.notes


def test_time_found_by_name_wherever_it_is_and_mixed_units(run_file, tmp_path):
    """x need not be the first column; medial in N beside lateral in %BW, each converted by its label."""
    p = write_csv(tmp_path / "m.csv", ("frame", "medial_N", "lateral [%BW]", "Time (s)"),
                  (np.arange(121.0), MEDIAL_BW * BW, 100 * LATERAL_BW, T))
    result = compare_file(run_file, p)
    assert_identical(result, ("medial", "lateral"))
    assert "x = 'Time (s)'" in result.notes[0] and "unit: %BW/N (from the column names)" in result.notes[1]


def test_an_unloaded_compartment_is_compared_but_a_file_of_zeros_is_not(run_file, tmp_path):
    lateral = np.where(np.arange(121) % 2 == 0, 0.0, 0.04)  # a lifted-off lateral side, 0.04 BW at most
    result = compare_file(run_file, write_csv(tmp_path / "m.csv", ("time", "medial_BW", "lateral_BW"), (T, MEDIAL_BW, lateral)))
    assert result.metrics["lateral"].rmse_bw > 0.3
    with pytest.raises(UnloaderError, match="not a knee's load"):
        compare_file(run_file, write_csv(tmp_path / "z.csv", ("time", "medial_BW"), (T, 0.001 * MEDIAL_BW)))


def test_an_empty_column_is_left_out_the_others_compared(run_file, tmp_path):
    p = write_csv(tmp_path / "m.csv", ("time", "medial_N", "lateral_N", "total_N"), (T, MEDIAL_BW * BW, LATERAL_BW * BW, T * np.nan))
    result = compare_file(run_file, p)
    assert_identical(result, ("medial", "lateral"))
    assert "total column 'total_N' has no numbers: left out" in result.notes


def test_the_runs_own_knee_loads_file_is_read_with_its_unbraced_curves(run_file, tmp_path):
    """unloader's ``_knee_loads.sto`` holds MCF_N beside MCF_corrected_N: the unbraced curve is
    taken (with a note), not refused as ambiguous (red team 8, M2)."""
    path = write_csv(tmp_path / "walk_knee_loads.csv", ["time", "MCF_N", "LCF_N", "F_axial_N", "MCF_corrected_N",
                                                        "LCF_corrected_N"],
                     [T, MEDIAL_BW * BW, LATERAL_BW * BW, TOTAL_BW * BW, 0.5 * MEDIAL_BW * BW, 1.5 * LATERAL_BW * BW])
    result = compare_file(run_file, path)
    assert_identical(result)
    assert any("MCF_N, the unbraced curve" in n for n in result.notes)
