"""The cohort's figures and printed report, from a finished batch's results files."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from pipeline.units import STANDARD_GRAVITY


def cohort_curves(report) -> dict[str, np.ndarray]:
    """Per-trial gait-cycle curves (101 points) of MCF and LCF before and after, in BW.

    Returns arrays of shape (n_trials, 101) keyed ``mcf``, ``lcf``, ``mcf_after``,
    ``lcf_after``, plus ``percent`` (101,). Trials that failed are left out.
    """
    from pipeline.contact import ContactResult
    from pipeline.ingest import normalise_to_gait_cycle
    from pipeline.results import read_stage
    from pipeline.trial import Trial
    from pipeline.unloading import UnloadingResult

    curves: dict[str, list] = {"mcf": [], "lcf": [], "mcf_after": [], "lcf_after": []}
    percent = np.linspace(0.0, 100.0, 101)
    for summary in report.summaries:
        if summary.status == "failed" or not summary.result_file:
            continue
        path = summary.result_file
        events = read_stage(path, "ingest", Trial).events
        contact = read_stage(path, "contact", ContactResult)
        unloading = read_stage(path, "unloading", UnloadingResult)
        case = unloading.chosen or unloading.medial_minimum
        bw = summary.mass_kg * STANDARD_GRAVITY
        for key, values in (("mcf", contact.MCF), ("lcf", contact.LCF), ("mcf_after", case.MCF), ("lcf_after", case.LCF)):
            curves[key].append(normalise_to_gait_cycle(contact.time, values / bw, events)[1])
    out = {key: np.array(values) for key, values in curves.items()}
    out["percent"] = percent
    return out


def cohort_plots(report, out_dir: str | Path) -> list[Path]:
    """Mean ± SD over the cohort of MCF and LCF, before and after the correction (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.plots import _save

    curves = cohort_curves(report)
    if curves["mcf"].size == 0:
        return []
    fig, axes = plt.subplots(2, 1, figsize=(7, 6.4), sharex=True)
    for ax, side in zip(axes, ("mcf", "lcf")):
        for key, colour, label in ((side, "k", "unbraced"), (f"{side}_after", "tab:green", "corrected")):
            data = curves[key]
            with warnings.catch_warnings():  # gait-cycle points no trial covers are NaN: expected
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, sd = np.nanmean(data, axis=0), np.nanstd(data, axis=0)
            ax.plot(curves["percent"], mean, color=colour, label=f"{label} (mean ± SD, n = {len(data)})")
            ax.fill_between(curves["percent"], mean - sd, mean + sd, color=colour, alpha=0.2)
        ax.set_ylabel(f"{side.upper()} [BW]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title("Cohort compartment forces")
    axes[1].set_xlabel("gait cycle [%]")
    return [_save(fig, Path(out_dir) / "cohort_compartment_forces.png")]


def report_text(report, plots: list[Path]) -> str:
    """The printable end-of-batch report."""
    counts = {status: sum(s.status == status for s in report.summaries) for status in ("done", "skipped", "failed")}
    lines = [
        f"{len(report.summaries)} trials in {report.elapsed_s:.1f} s: "
        f"{counts['done']} done, {counts['skipped']} unchanged (skipped), {counts['failed']} failed",
        f"summary  {report.summary_csv}",
    ]
    lines += [f"plot     {p}" for p in plots]
    for failure in report.failed:
        trial_log = report.summary_csv.parent / failure.subject / f"{failure.trial}.log"
        where = f"  (log: {trial_log})" if trial_log.is_file() else ""  # a row refused before it ran has none
        lines.append(f"FAILED   {failure.subject}/{failure.trial}: {failure.error}{where}")
    return "\n".join(lines)
