"""The cohort summary table: one row per trial, as CSV (and Parquet when pyarrow is installed).

The table: every :class:`pipeline.trial_summary.TrialSummary` field and, from the trial specs, the
subject's ``height_m``, ``oa_fraction`` and braced ``side`` after ``mass_kg``. The batch writes
the CSV with the ``csv`` module (the text pandas' ``to_csv`` writes, without importing pandas
after the last trial); :func:`summary_table` is the same table as a pandas DataFrame (the
Parquet file's). Both files are written to a temporary name and renamed into place.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import io
from pathlib import Path

from pipeline.errors import read_input_bytes
from pipeline.files import publish, temporary_beside
from pipeline.job import TrialSpec
from pipeline.trial_summary import TrialSummary

SUMMARY_NAME = "cohort_summary.csv"
PARQUET_NAME = "cohort_summary.parquet"
SPEC_COLUMNS = ("height_m", "oa_fraction", "side")  # inserted after mass_kg when the specs are known


def summary_rows(summaries: list[TrialSummary], specs: list[TrialSpec] | None = None) -> list[dict]:
    """The summary table as dicts: every TrialSummary field and, when the specs are given,
    each trial's ``height_m``, ``oa_fraction`` and ``side`` after ``mass_kg``."""
    by_trial = {(s.subject, s.trial): s for s in specs or []}
    rows = []
    for summary in summaries:
        row = dataclasses.asdict(summary)
        if specs is not None:
            spec = by_trial.get((summary.subject, summary.trial))
            extra = dict.fromkeys(SPEC_COLUMNS)
            if spec is not None:
                extra = {"height_m": spec.height, "oa_fraction": spec.oa_fraction, "side": spec.side}
            row = _insert_after(row, "mass_kg", extra)
        rows.append(row)
    return rows


def _insert_after(row: dict, key: str, extra: dict) -> dict:
    items = list(row.items())
    at = list(row).index(key) + 1
    return dict(items[:at] + list(extra.items()) + items[at:])


def summary_table(rows: list[dict]):
    """The rows as a pandas DataFrame, columns in the TrialSummary order even when empty."""
    import pandas as pd

    columns = list(rows[0]) if rows else [f.name for f in dataclasses.fields(TrialSummary)]
    return pd.DataFrame(rows, columns=columns)


def write_summaries(out_dir: Path, summaries: list[TrialSummary], specs: list[TrialSpec] | None = None) -> Path:
    """``OUT/cohort_summary.csv`` (and ``.parquet`` when pyarrow is installed); returns the CSV.

    The CSV is written without pandas (:func:`csv_text`, the same text as ``DataFrame.to_csv``):
    importing pandas took half a second at the end of every batch, after the last trial.
    """
    rows = summary_rows(summaries, specs)
    columns = list(rows[0]) if rows else [f.name for f in dataclasses.fields(TrialSummary)]
    path = Path(out_dir) / SUMMARY_NAME
    _atomic_write(path, lambda temporary: _write_csv(temporary, rows, columns))
    if importlib.util.find_spec("pyarrow") is not None:
        write_summary_parquet(Path(out_dir) / PARQUET_NAME, summary_table(rows))
    return path


def _write_csv(path: Path, rows: list[dict], columns: list[str]) -> None:
    with open(path, "w", encoding="utf-8", newline="") as stream:
        stream.write(csv_text(rows, columns))


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and value != value)


def _column_cells(values: list) -> list[str]:
    """One column's cells as pandas writes them (``to_csv(index=False, na_rep="nan")``): a column of
    bools as True/False; of ints without gaps as ints; of numbers (or numbers and gaps) as floats
    in their shortest repr, gaps ``nan``; anything else as ``str``, gaps ``nan``."""
    present = [v for v in values if not _missing(v)]
    if present and len(present) == len(values) and all(isinstance(v, bool) for v in present):
        return [str(v) for v in values]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        if present and len(present) == len(values) and all(isinstance(v, int) for v in present):
            return [str(v) for v in values]
        return ["nan" if _missing(v) else repr(float(v)) for v in values]
    return ["nan" if _missing(v) else str(v) for v in values]


def csv_text(rows: list[dict], columns: list[str]) -> str:
    """The summary rows as CSV text, cell for cell what ``summary_table(rows).to_csv(index=False,
    na_rep="nan")`` writes (tests/batch/test_summary.py compares them)."""
    cells = [_column_cells([_plain(row.get(name)) for row in rows]) for name in columns]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows(zip(*cells))
    return buffer.getvalue()


def _plain(value):
    """numpy scalars as the Python numbers they hold."""
    return value.item() if hasattr(value, "item") and not isinstance(value, (str, bytes)) else value


def _atomic_write(path: Path, write) -> Path:
    """Call ``write(temporary_path)``, then rename the temporary file onto ``path``."""
    temporary = temporary_beside(path, suffix="")
    try:
        write(temporary)
        return publish(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_summary_csv(path: Path, rows) -> Path:
    """One row per trial (a DataFrame, dicts or TrialSummary), written atomically; NaN as ``nan``."""
    if not hasattr(rows, "to_csv"):
        rows = summary_table([dataclasses.asdict(r) if dataclasses.is_dataclass(r) else r for r in rows])
    return _atomic_write(Path(path), lambda temporary: rows.to_csv(temporary, index=False, na_rep="nan"))


def write_summary_parquet(path: Path, rows) -> Path:
    """The same table as Parquet (needs pyarrow), written atomically."""
    if not hasattr(rows, "to_parquet"):
        rows = summary_table(list(rows))
    return _atomic_write(Path(path), lambda temporary: rows.to_parquet(temporary, index=False))


def read_summary_csv(path: str | Path) -> list[dict]:
    """The rows of a cohort summary CSV, numbers as floats (``nan`` for missing)."""
    text = read_input_bytes(path, "a cohort summary CSV").decode("utf-8-sig")
    return [{key: _number_or_text(value) for key, value in row.items()} for row in csv.DictReader(io.StringIO(text))]


def _number_or_text(value: str):
    try:
        return float(value)
    except ValueError:
        return value
