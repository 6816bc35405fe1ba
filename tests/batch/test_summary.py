"""The cohort summary: atomic CSV, optional Parquet, the printed report."""

from __future__ import annotations

import importlib.util

import pandas as pd

import pytest

from batch_cohort import BROKEN_TRIALS
from batch_helpers import comparable, temporary_files
from pipeline import batch


def test_summary_csv_is_replaced_atomically(serial_run, tmp_path, monkeypatch):
    """A write that fails half-way leaves the previous summary whole and no temporary file."""
    report, _ = serial_run
    path = batch.write_summaries(tmp_path, report.summaries)
    previous = path.read_bytes()

    def fail_half_way(self, path, **options):
        with open(path, "w") as stream:
            stream.write(",".join(self.columns) + "\n")
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_csv", fail_half_way)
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
