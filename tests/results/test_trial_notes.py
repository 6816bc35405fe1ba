"""A done trial's summary keeps ``error`` empty and says what the reader must know in ``note``;
the report page warns about that, not about the unloading stage's message of a chosen correction."""

from __future__ import annotations

import numpy as np

from pipeline.report.trial import warnings_of


def _data(summary, message):
    return {"unloading": {"message": message}, "provenance": {"cycle_coverage_pct": 100.0, "adduction_source": "measured"},
            "summary": summary, "control": {}, "sweep": {}, "stages": ["dynamics", "contact", "unloading", "control", "control_sweep", "brace_unloading"]}


def test_a_chosen_correction_is_no_warning_and_a_missed_one_is():
    ok = "unloading: peak separation 0.472° keeps δ_M ≤ h_s1; lateral δ_L ≤ 0.857 mm, LCF ≤ 2.82 BW within limits"
    assert not any("within limits" in n for n in warnings_of(_data({"note": "", "error": ""}, ok)))
    missed = "no correction meets both limits: the smallest that keeps δ_M ≤ h_s1 (2.228°) gives LCF 3.11 BW (limit 3 BW)"
    assert missed in warnings_of(_data({"note": missed, "error": ""}, missed))
    assert missed in warnings_of(_data({"error": missed}, missed))  # results files written before "note"


def test_the_default_run_summary_has_no_error(tmp_path):
    from pipeline.cli import main
    from pipeline.results import read_stage  # noqa: F401 - the summary is read below with h5py

    import h5py

    assert main(["-q", "run", "-o", str(tmp_path), "--no-html", "--no-plots"]) == 0
    with h5py.File(tmp_path / "subject01" / "subject01_walk1.h5") as f:
        summary = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f["summary"].attrs.items()}
    assert summary["status"] == "done" and summary.get("error", "") == "" and summary.get("note", "") == ""
    assert np.isfinite(float(summary["peak_mcf_n"]))
