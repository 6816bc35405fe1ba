"""The cohort summary: atomic CSV, optional Parquet, the printed report."""

from __future__ import annotations

import importlib.util

import pandas as pd

import pytest

from batch_cohort import BROKEN_TRIALS
from batch_helpers import comparable, temporary_files
from pipeline import batch, cohort_summary


def test_summary_csv_is_replaced_atomically(serial_run, tmp_path, monkeypatch):
    """A write that fails half-way leaves the previous summary whole and no temporary file."""
    report, _ = serial_run
    path = batch.write_summaries(tmp_path, report.summaries)
    previous = path.read_bytes()

    def fail_half_way(path, rows, columns):
        with open(path, "w") as stream:
            stream.write(",".join(columns) + "\n")
        raise KeyboardInterrupt

    monkeypatch.setattr(cohort_summary, "_write_csv", fail_half_way)
    with pytest.raises(KeyboardInterrupt):
        batch.write_summaries(tmp_path, report.summaries[:1])
    assert path.read_bytes() == previous
    assert temporary_files(tmp_path) == []


def test_parquet_summary_when_pyarrow_is_installed(serial_run, tmp_path):
    report, _ = serial_run
    batch.write_summaries(tmp_path, report.summaries)
    parquet = tmp_path / batch.PARQUET_NAME
    if importlib.util.find_spec("pyarrow") is None:
        assert not parquet.exists()
        return
    import pandas as pd

    table = pd.read_parquet(parquet)
    rows = batch.read_summary_csv(tmp_path / batch.SUMMARY_NAME)
    assert [comparable(r) for r in table.to_dict("records")] == [comparable(r) for r in rows]


def test_report_names_each_failure_and_its_log(serial_run):
    report, out = serial_run
    text = batch.report_text(report, [])
    assert text.splitlines()[0].endswith("3 done, 0 unchanged (skipped), 2 failed")
    for subject, trial in BROKEN_TRIALS:
        assert f"FAILED   {subject}/{trial}: " in text and str(out / subject / f"{trial}.log") in text


def test_summary_csv_is_what_pandas_writes(serial_run, tmp_path):
    """The CSV is written without pandas; its text is the DataFrame's ``to_csv`` of the same rows:
    done and failed trials (gaps as nan), skipped ones, spec columns given, absent and mixed, ints,
    bools, numpy scalars, and text that needs quoting."""
    import dataclasses

    import numpy as np

    from pipeline.job import TrialSpec

    report, _ = serial_run
    specs = [TrialSpec(subject=s.subject, trial=s.trial, kinematics="k.mot", external_loads="g.xml", mass=s.mass_kg,
                       height=1.7 + 0.01 * i, oa_fraction=(None if i % 2 else 0.25 * i)) for i, s in enumerate(report.summaries)]
    odd = dataclasses.replace(report.summaries[0], status="skipped", error='a "quoted", comma\nline', elapsed_s=np.float64(1e-5),
                              peak_mcf_n=12345678901234567.0)
    for summaries, given in ((report.summaries, specs), (report.summaries + [odd], None), (report.summaries[:1], specs),
                             ([], None)):
        rows = cohort_summary.summary_rows(summaries, given)
        columns = list(rows[0]) if rows else [f.name for f in dataclasses.fields(batch.TrialSummary)]
        expected = pd.DataFrame(rows, columns=columns).to_csv(index=False, na_rep="nan")
        assert cohort_summary.csv_text(rows, columns) == expected
    extra = [{"a": 1, "b": True, "c": 1.5, "d": None, "e": "x"}, {"a": 2, "b": False, "c": float("nan"), "d": 3, "e": None}]
    assert cohort_summary.csv_text(extra, list(extra[0])) == pd.DataFrame(extra).to_csv(index=False, na_rep="nan")
    gaps = [{"a": 1, "b": True}, {"a": None, "b": None}]
    assert cohort_summary.csv_text(gaps, ["a", "b"]) == pd.DataFrame(gaps).to_csv(index=False, na_rep="nan")
    path = batch.write_summaries(tmp_path, report.summaries, specs)
    assert path.read_text() == cohort_summary.summary_table(cohort_summary.summary_rows(report.summaries, specs)).to_csv(
        index=False, na_rep="nan")


def test_summary_has_each_compartments_stance_peaks_from_the_trials_own_curves(serial_run):
    """The summary's first and second peaks of stance (BW, % of the gait cycle) are the results
    file's contact-stage frames at those percents: the higher of the two is the summary's peak
    over the cycle, the first falls in loading response, the second in push-off (the cohort's
    copies of subject01)."""
    import h5py
    import numpy as np

    from pipeline.units import STANDARD_GRAVITY

    report, _ = serial_run
    done = [row for row in report.summaries if row.status == "done"]
    assert done
    for row in done:
        with h5py.File(row.result_file) as h5:
            start, end = (float(h5["ingest/events"].attrs[k]) for k in ("cycle_start", "cycle_end"))
            percent = 100 * (h5["contact/time"][:] - start) / (end - start)
            curves = {name: h5[f"contact/{key}"][:] / (row.mass_kg * STANDARD_GRAVITY)
                      for name, key in (("mcf", "MCF"), ("lcf", "LCF"), ("total", "F_axial"))}
        for name, curve in curves.items():
            for k in ("peak1", "peak2"):
                value, pct = getattr(row, f"{name}_{k}_bw"), getattr(row, f"{name}_{k}_pct")
                assert value == pytest.approx(curve[np.argmin(abs(percent - pct))], abs=1e-9)
            assert 8 <= getattr(row, f"{name}_peak1_pct") <= 25 and 40 <= getattr(row, f"{name}_peak2_pct") <= 58
        assert max(row.mcf_peak1_bw, row.mcf_peak2_bw) == pytest.approx(row.peak_mcf_bw, abs=1e-12)
        assert max(row.total_peak1_bw, row.total_peak2_bw) == pytest.approx(row.peak_total_bw, abs=1e-12)
    columns = pd.read_csv(report.summary_csv).columns
    assert {"mcf_peak1_bw", "mcf_peak1_pct", "total_peak2_bw", "lcf_peak2_pct"} <= set(columns)


def test_a_row_refused_before_it_ran_points_to_no_log(serial_run):
    """A manifest row refused as written (a mass of -5 kg) never ran, so it has no log to point to."""
    import dataclasses

    from pipeline.trial_summary import TrialSummary

    report, out = serial_run
    refused = TrialSummary(subject="bad", trial="negmass", status="failed",
                           error="manifest.csv:11: subject mass -5 kg is outside 1-700 kg")
    text = batch.report_text(dataclasses.replace(report, summaries=[*report.summaries, refused]), [])
    line = next(line for line in text.splitlines() if line.startswith("FAILED   bad/negmass"))
    assert "(log:" not in line and not (out / "bad" / "negmass.log").exists()
