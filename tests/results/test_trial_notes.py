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


def test_what_the_run_warned_about_is_on_its_page(tmp_path):
    """A JointReaction file of the other knee (Gait2392's knee_r, the left knee braced) is set aside with a warning: the results file keeps
    it (provenance ``warnings``) and the report page lists it under Warnings, once."""
    import h5py

    from pipeline.cli import main

    folder = __import__("pathlib").Path(__file__).resolve().parents[2] / "datasets" / "gait2392"
    argv = ["-q", "run", "--kinematics", str(folder / "subject01_walk1_ik.mot"), "--loads", str(folder / "subject01_walk1_grf.xml"),
            "--model", str(folder / "subject01_gait2392.osim"), "--mass", "72.6", "--height", "1.8", "--subject", "me",
            "--joint-reaction", str(folder / "subject01_walk1_jr_knee_in_tibia.sto"), "--side", "l", "-o", str(tmp_path),
            "--no-plots"]
    assert main(argv) == 0
    with h5py.File(tmp_path / "me" / "subject01_walk1.h5") as f:
        logged = f["provenance"].attrs["warnings"]
    logged = logged.decode() if isinstance(logged, bytes) else str(logged)
    assert "no columns of the braced knee" in logged
    page = (tmp_path / "me" / "subject01_walk1.html").read_text()
    warnings = page[page.index("<h2>Warnings</h2>"):]
    assert warnings.count("no columns of the braced knee") == 1

