"""`unloader batch` on a cohort of real third-party walking trials, braced right and again left.

Issue #11's Done-when: a CSV manifest of the shipped real trials (OpenSim's subject01 on the
shipped and the Gait2392 model, the OpenSim-JAM Lenhart 2015 subject, opensim-core's two
Rajagopal-family walker-knee subjects, the Knee Grand Challenge TKA subject DM), each with its
subject's mass and height and a ``side`` column, all ``r`` and then all ``l``. Every trial
completes, or fails with one line (no traceback) when the data cannot support it; the summary
names the gait-cycle source each used.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from pipeline.batch import read_manifest, read_summary_csv, run_batch
from pipeline.config import default_config
from pipeline.gait_events import CYCLE_SOURCES
from pipeline.job import shipped_spec

COHORT = ["subject01_walk1", "gait2392_walk1", "lenhart2015_overground17", "rajagopal_walk", "walk_armless",
          "grand_challenge_dm"]
# What the data cannot support, by (trial, side), with the one line that says so.
EXPECTED_FAILURES: dict = {
    # none: subject01 braced left, whose GRF record starts at a left heel strike (20.5 N at 0 s), has the
    # left stride 0-1.245 s, of which its IK (0.4-1.6 s) covers 68 % (it was refused when a contact under
    # way at the record's start was never a heel strike: 29 % of the stride 1.245-2.459 s)
}
FIELDS = ["subject", "trial", "model", "kinematics", "external_loads", "mass", "height", "side"]


def write_manifest(path: Path, side: str) -> Path:
    """The cohort as a user writes it: one CSV row per trial, the files the user has, ``side``."""
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        writer.writeheader()
        for name in COHORT:
            spec = shipped_spec(name)
            writer.writerow({
                "subject": name, "trial": "walk", "model": spec.model, "kinematics": spec.kinematics,
                "external_loads": spec.external_loads, "mass": spec.mass, "height": spec.height, "side": side,
            })
    return path


@pytest.fixture(scope="module", params=["r", "l"])
def cohort(request, tmp_path_factory):
    side = request.param
    out = tmp_path_factory.mktemp(f"cohort_{side}")
    specs = read_manifest(write_manifest(out / "manifest.csv", side))
    report = run_batch(specs, default_config(), out / "results", jobs=1, progress=False)
    return side, specs, report, read_summary_csv(report.summary_csv)


def test_the_manifest_side_column_braces_that_knee(cohort):
    side, specs, _, _ = cohort
    assert [spec.side for spec in specs] == [side] * len(COHORT)


def test_every_trial_completes_or_fails_with_one_line(cohort):
    side, _, report, _ = cohort
    for row in report.summaries:
        expected = EXPECTED_FAILURES.get((row.subject, side))
        if expected is None:
            assert row.status == "done", (row.subject, side, row.error)
        else:
            assert row.status == "failed" and expected in row.error, (row.subject, side, row.status, row.error)
        if row.status == "failed":
            assert "\n" not in row.error.strip() and "Traceback" not in row.error


def test_the_summary_names_each_trials_gait_cycle_source_and_plausible_loads(cohort):
    side, _, report, rows = cohort
    done = [row for row in rows if row["status"] == "done"]
    assert len(done) == len(COHORT) - sum(s == side for _, s in EXPECTED_FAILURES)
    for row in done:
        assert row["gait_cycle_source"] in CYCLE_SOURCES, row
        assert 0.5 < float(row["peak_mcf_bw"]) < 6.0 and np.isfinite(float(row["required_torque_nm"])), row
