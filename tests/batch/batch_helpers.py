"""Comparisons shared by the batch tests."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import h5py
import numpy as np

from pipeline.job import STAGES

# datasets compared between runs: the forces before, the correction, the brace's tracking
DATASETS = ("contact/MCF", "contact/LCF", "dynamics/kam", "unloading/adduction_angle", "control/torque")
RUN_DEPENDENT = ("result_file", "elapsed_s")  # differ between two runs of the same trial


def comparable(summary) -> dict:
    """A summary (TrialSummary or CSV row dict) without run-dependent fields, NaN as 'nan'."""
    row = dataclasses.asdict(summary) if dataclasses.is_dataclass(summary) else dict(summary)
    return {
        key: ("nan" if isinstance(value, float) and math.isnan(value) else value)
        for key, value in row.items()
        if key not in RUN_DEPENDENT
    }


def by_trial(summaries) -> dict:
    return {(s.subject, s.trial): s for s in summaries}


def assert_same_datasets(a: Path, b: Path) -> None:
    """The DATASETS of two results files are bitwise equal."""
    with h5py.File(a, "r") as first, h5py.File(b, "r") as second:
        for name in DATASETS:
            assert np.array_equal(first[name][()], second[name][()]), f"{name} differs: {a} vs {b}"


def is_complete_result(path: Path) -> bool:
    """A readable results file with every stage and an input key."""
    with h5py.File(path, "r") as h5:
        return all(stage in h5 for stage in STAGES) and "input_key" in h5["provenance"].attrs


def temporary_files(out_dir: Path) -> list[Path]:
    """Every temporary file (``.*.partial``, ``.cohort_summary.csv.*``) under ``out_dir``."""
    return [p for p in out_dir.rglob(".*") if p.is_file() and p.name not in (".unloader-batch.lock", ".unloader-publish.lock")]
