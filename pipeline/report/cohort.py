"""The cohort page: one sortable row per trial, failures with their reason, mean ± SD curves,
the distributions of the required torque and the correction, links to each trial's page.

:func:`write_cohort_page` takes the batch's summary rows (``pipeline.trial_summary.TrialSummary``
objects or dicts with the same keys) and reads each finished trial's ``/gait_cycle`` group
from its results file (contact forces in BW = mass × 9.80665 m/s², moments in N·m/kg,
angles in degrees, torque in N·m, all on 0–100 % of the gait cycle). A trial whose file is
missing or has no gait-cycle curves still gets its row; its curves are left out and
counted in the figure legends (n). Writes ``OUT/cohort.html``.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from pipeline.files import atomic_write_bytes
from pipeline.report import figures
from pipeline.report.html import SORT_JS, escape, number, page, table
from pipeline.units import STANDARD_GRAVITY

log = logging.getLogger("unloader.report")

COHORT_PAGE = "cohort.html"
CURVES = (  # (gait_cycle dataset, figure, label, unit conversion)
    ("MCF", "medial contact force", "before", "bw"),
    ("MCF_corrected", "medial contact force", "corrected", "bw"),
    ("LCF", "lateral contact force", "before", "bw"),
    ("LCF_corrected", "lateral contact force", "corrected", "bw"),
    ("kam_per_kg", "knee adduction moment", "KAM", "1"),
    ("theta_des", "desired adduction angle", "θ_des", "deg"),
    ("brace_torque", "brace torque", "T_brace", "1"),
)


def _row(summary) -> dict:
    return dataclasses.asdict(summary) if dataclasses.is_dataclass(summary) else dict(summary)


def read_cycle_curves(result_file: str | Path, mass_kg: float) -> dict[str, np.ndarray]:
    """The cohort's curves of one trial's ``/gait_cycle`` (converted, see the module docstring); {} if none."""
    import h5py

    try:
        with h5py.File(result_file, "r") as h5:
            group = h5.get("gait_cycle")
            if not isinstance(group, h5py.Group) or "percent" not in group:
                return {}
            out = {"percent": np.asarray(group["percent"][()], dtype=float)}
            for key, _, _, unit in CURVES:
                if isinstance(group.get(key), h5py.Dataset):
                    values = np.asarray(group[key][()], dtype=float)
                    out[key] = values / (mass_kg * STANDARD_GRAVITY) if unit == "bw" else np.degrees(values) if unit == "deg" else values
            return out
    except OSError as error:
        log.warning("cohort page: cannot read %s (%s); its curves are left out", result_file, error)
        return {}


def trial_page_link(row: dict, out_dir: Path) -> str | None:
    """The relative link to the trial's page (``<results>.html``) when it exists."""
    result = row.get("result_file") or ""
    if not result:
        return None
    page_path = Path(result).with_suffix(".html")
    if not page_path.is_file():
        return None
    return Path(os.path.relpath(page_path.resolve(), out_dir.resolve())).as_posix()


def cohort_figures(curves: list[dict], rows: list[dict]) -> list[str]:
    """Mean ± SD curves and the two distributions, inline SVG."""
    out = []
    with_curves = [c for c in curves if c]
    c = figures.COLORS
    if with_curves:
        percent = with_curves[0]["percent"]
        same = [k for k in with_curves if len(k["percent"]) == len(percent)]

        def stack(key):
            return np.array([k[key] for k in same if key in k])

        for title, keys, unit in (("Medial contact force", ("MCF", "MCF_corrected"), "contact force [BW]"),
                                  ("Lateral contact force", ("LCF", "LCF_corrected"), "contact force [BW]")):
            groups = [(label, stack(key), color) for key, label, color in
                      ((keys[0], "before", c["grey"]), (keys[1], "corrected", c["medial"] if "MCF" in keys[0] else c["lateral"]))
                      if len(stack(key))]
            if groups:
                out.append(figures.mean_sd(percent, groups, title, unit))
        for key, title, unit, color in (("kam_per_kg", "External knee adduction moment", "moment [N·m/kg]", c["medial"]),
                                        ("theta_des", "Desired knee adduction angle", "angle [deg]", c["other"]),
                                        ("brace_torque", "Brace torque, last simulated cycle", "torque [N·m]", c["brace"])):
            if len(stack(key)):
                out.append(figures.mean_sd(percent, [(title.split(",")[0].lower(), stack(key), color)], title, unit))
    done = [r for r in rows if r.get("status") in COMPUTED]
    out.append(figures.distribution(np.array([r.get("required_torque_nm", np.nan) for r in done], dtype=float),
                                    "Required brace torque", "required torque [N·m]", c["brace"]))
    out.append(figures.distribution(np.array([r.get("correction_deg", np.nan) for r in done], dtype=float),
                                    "Correction (peak separation angle)", "correction [deg]", c["other"]))
    return out


COMPUTED = ("done", "skipped")  # rows with a results file: computed now, or unchanged since an earlier run


def cohort_page_html(out_dir: str | Path, summary_rows: Iterable, *, title: str = "cohort") -> str:
    """The cohort page as text (see :func:`write_cohort_page`)."""
    out_dir = Path(out_dir)
    rows = [_row(s) for s in summary_rows]
    curves = [read_cycle_curves(r["result_file"], float(r.get("mass_kg", np.nan)))
              if r.get("status") in COMPUTED and r.get("result_file") and Path(r["result_file"]).is_file() else {} for r in rows]
    table_rows, classes = [], []
    for r in rows:
        link = trial_page_link(r, out_dir)
        name = escape(r.get("trial", ""))
        trial_cell = (f'<a href="{escape(link)}">{name}</a>' if link else name, r.get("trial", ""))
        values = [(number(r.get(k), d), _sort_value(r.get(k))) for k, d in (
            ("mass_kg", 1), ("peak_mcf_bw", 2), ("peak_mcf_after_bw", 2), ("peak_lcf_bw", 2), ("peak_lcf_after_bw", 2),
            ("correction_deg", 2), ("required_torque_nm", 1))]
        table_rows.append([escape(r.get("subject", "")), trial_cell, escape(r.get("status", "")), *values,
                           escape(r.get("error", "") or r.get("note", "") or "")])
        classes.append("failed" if r.get("status") == "failed" else "")
    headers = ["subject", "trial", "status", "mass [kg]", "peak MCF before [BW]", "peak MCF after [BW]",
               "peak LCF before [BW]", "peak LCF after [BW]", "correction [deg]", "required torque [N·m]", "note"]
    failed = [r for r in rows if r.get("status") == "failed"]
    counts = {s: sum(r.get("status") == s for r in rows) for s in ("done", "skipped", "failed")}
    body = [f"<h1>unloader cohort: {escape(title)}</h1>",
            f'<p class="sub">{len(rows)} trials: {counts["done"]} done, {counts["skipped"]} skipped, {counts["failed"]} failed. '
            "Click a column header to sort.</p>",
            "<h2>Trials</h2>",
            table(headers, table_rows, sortable=True, text_columns=(0, 1, 2, 10), row_classes=classes, html_cells=True)]
    if failed:
        body += ["<h2>Failures</h2>",
                 table(["subject", "trial", "reason"], [(r.get("subject", ""), r.get("trial", ""), r.get("error", "") or "unknown")
                                                        for r in failed], text_columns=(0, 1, 2))]
    body += ["<h2>Figures</h2>", '<div class="figures">' + "".join(cohort_figures(curves, rows)) + "</div>"]
    return page(f"unloader cohort: {title}", "\n".join(body), script=SORT_JS)


def _sort_value(value) -> str:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return ""
    return repr(x) if np.isfinite(x) else ""


def write_cohort_page(out_dir: str | Path, summary_rows: Iterable, *, title: str | None = None,
                      path: str | Path | None = None) -> tuple[Path, int]:
    """Write the cohort page ``OUT/cohort.html`` (or ``path``); (path, size in bytes).

    ``summary_rows``: one ``TrialSummary`` (or dict) per trial, as the batch returns them;
    ``title`` defaults to the output folder's name. Written atomically.

    Example
    -------
    >>> # write_cohort_page("results", report.summaries)   # at the end of a batch
    """
    out_dir = Path(out_dir)
    target = out_dir / COHORT_PAGE if path is None else Path(path)
    payload = cohort_page_html(out_dir, summary_rows, title=title or out_dir.resolve().name).encode("utf-8")
    atomic_write_bytes(target, payload)
    log.debug("wrote %s (%.0f kB)", target, len(payload) / 1e3)
    return target, len(payload)
