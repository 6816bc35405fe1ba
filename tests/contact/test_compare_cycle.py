"""`unloader compare` scores over the run's gait cycle, takes the peaks in the halves of its stance,
and reads a measured time from 0 on the trial's clock when it spans the cycle (red-team F2, F3, F6).

The run's curves are piecewise linear through knots at whole percentages of a 1 s gait cycle
sampled at 100 Hz (1 % = one sample), so the right answers are known by construction: the
stance peaks are the knots (medial 1.55 BW at 15 %, 3.15 BW at 47 %; lateral 0.95 BW at 10 %,
0.90 BW at 45 %), with 0.9 BW in swing and a 1.3 BW heel-strike transient (both above 20 % of the
maximum: the loaded span the peaks used to be split by covers the whole cycle). Measured files are
built from these curves, so RMSE 0 over the cycle is the right answer when they differ only outside it.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from pipeline.compare import RunForces, compare_run, read_measured, read_run, run_stance
from pipeline.errors import UnloaderError
from pipeline.units import STANDARD_GRAVITY

MASS = 70.0
BW = MASS * STANDARD_GRAVITY
CYCLE = (1.0, 2.0)  # s: heel strike to heel strike of the braced foot
TOE_OFF = 1.62  # s: 62 % of the cycle
T = np.round(np.arange(0.5, 2.5 + 1e-9, 0.01), 10)  # the run's window, 100 Hz
MEDIAL_KNOTS = ([0, 3, 6, 15, 25, 47, 62, 80, 100], [1.0, 1.3, 0.9, 1.55, 1.1, 3.15, 0.9, 0.95, 1.0])
LATERAL_KNOTS = ([0, 10, 25, 45, 62, 80, 100], [0.3, 0.95, 0.2, 0.9, 0.2, 0.35, 0.3])
STANCE_PEAKS = {"medial": ((15, 1.55), (47, 3.15)), "lateral": ((10, 0.95), (45, 0.90))}


def percent(t):
    return np.round(100.0 * ((np.asarray(t, dtype=float) - CYCLE[0]) % 1.0), 9)


def curve(knots, t):
    """The periodic curve (BW) through ``knots`` (% cycle, BW) at times ``t`` (s)."""
    return np.interp(percent(t), *knots)


def make_run(path, trial_start=0.5, toe_offs=(0.62, TOE_OFF), medial_knots=MEDIAL_KNOTS):
    medial, lateral = curve(medial_knots, T), curve(LATERAL_KNOTS, T)
    with h5py.File(path, "w") as f:
        c = f.create_group("contact")
        c["time"], c["MCF"], c["LCF"], c["F_axial"] = T, medial * BW, lateral * BW, (medial + lateral) * BW
        ingest = f.create_group("ingest")
        ingest.attrs["subject_mass"] = MASS
        ingest["time"] = np.arange(trial_start, 2.5 + 1e-9, 1 / 60)
        events = ingest.create_group("events")
        events.attrs.update({"cycle_start": CYCLE[0], "cycle_end": CYCLE[1], "side": "r"})
        events["toe_offs"] = list(toe_offs)
    return path


@pytest.fixture
def run_file(tmp_path):
    return make_run(tmp_path / "run.h5")


def write_csv(path, x_name, x, medial, lateral):
    rows = "\n".join(f"{a:.10g},{m:.10g},{l:.10g}" for a, m, l in zip(x, medial, lateral))
    path.write_text(f"{x_name},medial_BW,lateral_BW\n{rows}\n")
    return path


def compare(run_path, measured_path, **kwargs):
    run = read_run(run_path)
    measured = read_measured(measured_path, body_weight_n=run.mass_kg * STANDARD_GRAVITY, side=run.side)
    return compare_run(run, measured, **kwargs)


# --------------------------------------------------------------------------- F2: scored over the gait cycle


def test_a_file_equal_over_the_cycle_scores_zero_though_it_differs_outside(run_file, tmp_path):
    """Measured = the run inside its cycle, +0.5 BW outside (the red team's window_outside_differs):
    RMSE 0 and r 1 over the cycle, with a note counting what was left out; over the window the
    RMSE is the closed form 0.5·sqrt(n_outside / n)."""
    outside = (T < CYCLE[0] - 1e-9) | (T > CYCLE[1] + 1e-9)
    medial, lateral = curve(MEDIAL_KNOTS, T) + 0.5 * outside, curve(LATERAL_KNOTS, T) + 0.5 * outside
    p = write_csv(tmp_path / "m.csv", "time", T, medial, lateral)
    result = compare(run_file, p)
    for k in ("medial", "lateral"):
        assert result.metrics[k].rmse_bw == pytest.approx(0.0, abs=1e-9) and result.metrics[k].r == pytest.approx(1.0)
        assert result.metrics[k].samples == 101
    assert f"{outside.sum()} of {len(T)} measured samples outside the run's gait cycle (1-2 s) were left out" in " ".join(result.notes)
    assert any(n.startswith("scored over the run's gait cycle (1-2 s)") for n in result.notes)
    window = compare(run_file, p, over="window")
    assert window.metrics["medial"].samples == len(T)
    assert window.metrics["medial"].rmse_bw == pytest.approx(0.5 * np.sqrt(outside.sum() / len(T)), rel=1e-9)
    assert not any("outside the run's" in n for n in window.notes)


def test_over_stance_scores_heel_strike_to_toe_off(run_file, tmp_path):
    """+0.3 BW in swing only: 0 over stance, 0.3·sqrt(n_swing / n_cycle) over the cycle."""
    in_cycle = (T >= CYCLE[0] - 1e-9) & (T <= CYCLE[1] + 1e-9)
    swing = in_cycle & (T > TOE_OFF + 1e-9)
    p = write_csv(tmp_path / "m.csv", "time", T, curve(MEDIAL_KNOTS, T) + 0.3 * swing, curve(LATERAL_KNOTS, T))
    stance = compare(run_file, p, over="stance")
    assert stance.metrics["medial"].rmse_bw == pytest.approx(0.0, abs=1e-9)
    assert stance.metrics["medial"].samples == 63 and stance.x.max() == pytest.approx(TOE_OFF)
    cycle = compare(run_file, p)
    assert cycle.metrics["medial"].rmse_bw == pytest.approx(0.3 * np.sqrt(swing.sum() / in_cycle.sum()), rel=1e-9)
    # the same over % of the gait cycle: --over stance keeps 0-62 %
    x = np.arange(0.0, 101.0)
    pct = write_csv(tmp_path / "pct.csv", "percent", x, np.interp(x, *MEDIAL_KNOTS) + 0.3 * (x > 62), np.interp(x, *LATERAL_KNOTS))
    assert compare(run_file, pct, over="stance").metrics["medial"].rmse_bw == pytest.approx(0.0, abs=1e-9)
    assert compare(run_file, pct).metrics["medial"].rmse_bw == pytest.approx(0.3 * np.sqrt(38 / 101), rel=1e-9)


def test_over_is_checked(run_file, tmp_path):
    p = write_csv(tmp_path / "m.csv", "time", T, curve(MEDIAL_KNOTS, T), curve(LATERAL_KNOTS, T))
    with pytest.raises(UnloaderError, match="over must be one of cycle, stance, window"):
        compare(run_file, p, over="swing")


# --------------------------------------------------------------------------- F3: peaks in the halves of stance


def assert_stance_peaks(result, to_x):
    for k, ((x1, y1), (x2, y2)) in STANCE_PEAKS.items():
        m = result.metrics[k]
        assert m.measured_peaks_bw == pytest.approx((y1, y2), abs=1e-9), k
        assert m.model_peaks_bw == pytest.approx((y1, y2), abs=1e-9), k
        assert m.first_peak_error_bw == pytest.approx(0.0, abs=1e-9) and m.second_peak_error_bw == pytest.approx(0.0, abs=1e-9)
    assert result.stance == pytest.approx((to_x(0.0), to_x(62.0)))


def test_peaks_are_the_stance_peaks_whatever_the_files_span(run_file, tmp_path):
    """The red team's three peak pairs for one curve (% cycle, time over the window, time cut to the
    cycle) are now one: the knots, in each layout and with --over window."""
    x = np.arange(0.0, 101.0)
    pct = write_csv(tmp_path / "pct.csv", "percent", x, np.interp(x, *MEDIAL_KNOTS), np.interp(x, *LATERAL_KNOTS))
    assert_stance_peaks(compare(run_file, pct), lambda p: p)
    window = write_csv(tmp_path / "w.csv", "time", T, curve(MEDIAL_KNOTS, T), curve(LATERAL_KNOTS, T))
    to_s = lambda p: CYCLE[0] + p / 100.0  # noqa: E731
    assert_stance_peaks(compare(run_file, window), to_s)
    assert_stance_peaks(compare(run_file, window, over="window"), to_s)
    cut = (T >= 0.99) & (T <= 2.01)
    assert_stance_peaks(compare(run_file, write_csv(tmp_path / "c.csv", "time", T[cut], curve(MEDIAL_KNOTS, T[cut]),
                                                    curve(LATERAL_KNOTS, T[cut]))), to_s)


def test_model_and_measured_peaks_by_the_same_definition(tmp_path):
    """A run whose medial first peak is 0.2 BW higher and 3 % later than measured, and whose second
    is 0.1 BW lower: the errors and timings are those of the knots."""
    knots = ([0, 3, 6, 18, 25, 47, 62, 80, 100], [1.0, 1.3, 0.9, 1.75, 1.1, 3.05, 0.9, 0.95, 1.0])
    run = make_run(tmp_path / "run.h5", medial_knots=knots)
    x = np.arange(0.0, 101.0)
    pct = write_csv(tmp_path / "pct.csv", "percent", x, np.interp(x, *MEDIAL_KNOTS), np.interp(x, *LATERAL_KNOTS))
    m = compare(run, pct).metrics["medial"]
    assert m.first_peak_error_bw == pytest.approx(0.2, abs=1e-9) and m.first_peak_dt == pytest.approx(3.0, abs=1e-9)
    assert m.second_peak_error_bw == pytest.approx(-0.1, abs=1e-9) and m.second_peak_dt == pytest.approx(0.0, abs=1e-9)


def test_noise_does_not_move_the_peaks(run_file, tmp_path):
    """Telemetry noise (±0.03 BW at 1 kHz): the peaks stay within 1 % of the cycle and 0.05 BW of the knots."""
    t = np.arange(0.5, 2.5, 0.001)
    noise = np.random.default_rng(13).uniform(-0.03, 0.03, (2, len(t)))
    p = write_csv(tmp_path / "n.csv", "time", t, curve(MEDIAL_KNOTS, t) + noise[0], curve(LATERAL_KNOTS, t) + noise[1])
    result = compare(run_file, p)
    for k, ((x1, y1), (x2, y2)) in STANCE_PEAKS.items():
        m = result.metrics[k]
        assert m.measured_peaks_bw == pytest.approx((y1, y2), abs=0.05), k
        assert abs(m.first_peak_dt) <= 0.01 and abs(m.second_peak_dt) <= 0.01, k


def test_stance_without_a_toe_off_in_the_cycle_is_62_percent_with_a_note(tmp_path):
    run = read_run(make_run(tmp_path / "run.h5", toe_offs=(0.62,)))
    toe_off, note = run_stance(run)
    assert toe_off == pytest.approx(1.62) and "no toe off" in note and "62 %" in note
    assert run_stance(RunForces(T, {}, MASS, None, None)) == (None, None)
    assert run_stance(read_run(make_run(tmp_path / "r2.h5", toe_offs=(0.62, 1.55)))) == (pytest.approx(1.55), None)


# --------------------------------------------------------------------------- F6: a measured time from 0


def test_a_telemetry_export_from_0_on_the_trials_clock_is_accepted(tmp_path):
    """The trial's first frame one 60 Hz frame after 0, the implant's export at 1 kHz from 0 on the
    same clock (the red team's var_t1f): read on the trial's clock, RMSE 0, with a note saying so."""
    run = make_run(tmp_path / "run.h5", trial_start=1 / 60)
    t = np.arange(0.0, 2.5, 0.001)
    result = compare(run, write_csv(tmp_path / "m.csv", "time", t, curve(MEDIAL_KNOTS, t), curve(LATERAL_KNOTS, t)))
    assert result.metrics["medial"].rmse_bw == pytest.approx(0.0, abs=1e-9)
    assert any("starts at 0 s, the trial at 0.01667 s: read on the trial's clock" in n for n in result.notes)


def test_a_file_whose_0_is_the_first_frame_is_read_so_when_that_alone_fits(tmp_path):
    """A long file whose 0 is the trial's first frame (0.5 s) spans the cycle on the trial's clock
    too, but there it is half a cycle off: the one reading that follows the run (r 1 against much
    less) is taken and said; RMSE 0 as with the offset given."""
    run = make_run(tmp_path / "run.h5", trial_start=0.5)
    t = np.arange(0.0, 3.0, 0.005)
    p = write_csv(tmp_path / "m.csv", "time", t, curve(MEDIAL_KNOTS, t + 0.5), curve(LATERAL_KNOTS, t + 0.5))
    result = compare(run, p)
    assert result.metrics["medial"].rmse_bw == pytest.approx(0.0, abs=1e-9)
    assert any("read with 0 = the trial's first frame (--time-offset 0.5)" in n for n in result.notes)
    assert compare(run, p, time_offset=0.5).metrics["medial"].rmse_bw == pytest.approx(0.0, abs=1e-9)


def test_a_file_no_reading_of_which_follows_the_run_is_refused_naming_them(tmp_path):
    """A cycle-long file from 0 (the trial's clock does not reach the cycle) whose curve follows the
    run under no reading (its time reversed): refused in one line naming every reading."""
    run = make_run(tmp_path / "run.h5", trial_start=0.5)
    t = np.arange(0.0, 1.0 + 1e-9, 0.005)
    p = write_csv(tmp_path / "m.csv", "time", t, curve(MEDIAL_KNOTS, 3.7 - t), curve(LATERAL_KNOTS, 3.7 - t))
    with pytest.raises(UnloaderError) as error:
        compare(run, p)
    message = str(error.value)
    for reading in ("--time-offset 0.5 if its 0 is the trial's first frame", "--time-offset 1 if its 0 is the cycle's heel strike",
                    "--time-offset 0 if it is on the trial's clock", "--x percent"):
        assert reading in message
    assert "\n" not in message


def test_a_file_cut_to_the_cycle_from_0_is_read_from_its_heel_strike(tmp_path):
    """The red team's cycle_from0: 0 = the cycle's heel strike, one cycle long: the trial's clock
    does not reach the cycle, the heel-strike reading spans it with r 1: taken, and said."""
    run = make_run(tmp_path / "run.h5", trial_start=0.5)
    t = np.arange(0.0, 1.0 + 1e-9, 0.01)
    p = write_csv(tmp_path / "m.csv", "time", t, curve(MEDIAL_KNOTS, t + 1.0), curve(LATERAL_KNOTS, t + 1.0))
    result = compare(run, p)
    assert any("read with 0 = the cycle's heel strike (--time-offset 1)" in n for n in result.notes)
    assert_stance_peaks(result, lambda p: CYCLE[0] + p / 100.0)


def test_command_line_over(run_file, tmp_path, capsys):
    from pipeline.cli import main

    outside = (T < CYCLE[0] - 1e-9) | (T > CYCLE[1] + 1e-9)
    p = write_csv(tmp_path / "m.csv", "time", T, curve(MEDIAL_KNOTS, T) + 0.5 * outside, curve(LATERAL_KNOTS, T))

    def medial_rmse(*options):
        assert main(["compare", str(run_file), str(p), "--no-plot", *options]) == 0
        return float(next(line for line in capsys.readouterr().out.splitlines() if line.startswith("medial")).split()[1])

    assert medial_rmse() == pytest.approx(0.0, abs=1e-3)
    assert medial_rmse("--over", "window") == pytest.approx(0.5 * np.sqrt(outside.sum() / len(T)), abs=1e-3)
    assert medial_rmse("--over", "stance") == pytest.approx(0.0, abs=1e-3)
    with pytest.raises(SystemExit) as exited:  # argparse's choices
        main(["compare", str(run_file), str(p), "--no-plot", "--over", "swing"])
    assert exited.value.code == 2 and "invalid choice: 'swing'" in capsys.readouterr().err


def test_a_stance_only_file_from_its_heel_strike_is_read_so(tmp_path):
    """An implant export of stance only (0-0.6 s from the cycle's heel strike): the heel-strike
    reading covers more than half the cycle and alone follows the run: taken, RMSE 0."""
    run = make_run(tmp_path / "run.h5", trial_start=0.5)
    t = np.arange(0.0, 0.6 + 1e-9, 0.01)
    p = write_csv(tmp_path / "m.csv", "time", t, curve(MEDIAL_KNOTS, t + 1.0), curve(LATERAL_KNOTS, t + 1.0))
    result = compare(run, p, over="stance")
    assert any("read with 0 = the cycle's heel strike (--time-offset 1)" in n for n in result.notes)
    assert result.metrics["medial"].rmse_bw == pytest.approx(0.0, abs=1e-9)
