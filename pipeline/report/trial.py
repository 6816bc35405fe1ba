"""One self-contained HTML page per trial, read entirely from its results file.

:func:`write_trial_report` (``unloader report RESULTS.h5``, and ``unloader run`` by
default) writes, from the HDF5 file alone (layout: README "Results file layout"):

- the subject and trial (model, side, mass, time window, gait-cycle coverage);
- the summary: peak medial and lateral contact forces before and after the correction (N
  and body weights, BW = mass × 9.80665 m/s²), the correction (peak separation angle,
  deg), the required brace torque (N·m), and the unloading-vs-torque curve when the file
  has one (group ``brace_unloading``);
- the paper's cases beside ours (Table 1: separation, medial unloading and lateral
  overloading at the second MCF peak, peak abduction torque per kg);
- the embedded playback (:mod:`pipeline.playback`, in an ``<iframe srcdoc>``, offline);
- the figures, inline SVG, units on every axis;
- the warnings (no correction meeting both limits, partial cycle coverage, saturation,
  normative adduction angle, missing stages) and the provenance (inputs with SHA-256,
  package version, creation time, the resolved configuration).

A stage missing from the file leaves its section out with a note; only an unreadable
file is an error (UnloaderError).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.files import atomic_write_bytes
from pipeline.report import figures
from pipeline.report.html import escape, number, page, table
from pipeline.units import STANDARD_GRAVITY

log = logging.getLogger("unloader.report")


# --------------------------------------------------------------------------- reading


def _attrs(h5, group: str) -> dict:
    if group not in h5:
        return {}
    return {k: (v.decode() if isinstance(v, bytes) else v.item() if isinstance(v, np.generic) else v)
            for k, v in h5[group].attrs.items()}


def _array(h5, name: str) -> np.ndarray | None:
    import h5py

    item = h5.get(name)
    return np.asarray(item[()], dtype=float) if isinstance(item, h5py.Dataset) and item.dtype.kind in "fiub" else None


def read_report_data(path: Path) -> dict:
    """Everything the trial page shows, as plain data (missing parts are None or {})."""
    import h5py

    try:
        h5 = h5py.File(path, "r")
    except OSError as error:
        raise UnloaderError(f"cannot read results file: {error}", file=path) from None
    with h5:
        provenance = _attrs(h5, "provenance")
        if not provenance and "summary" not in h5:
            raise UnloaderError("not a results file of unloader run (no provenance or summary group)", file=path)
        data = {
            "path": path,
            "provenance": provenance,
            "inputs": {role: _attrs(h5, f"provenance/inputs/{role}") for role in (h5.get("provenance/inputs") or {})},
            "config_toml": h5["provenance/config_toml"].asstr()[()] if "provenance/config_toml" in h5 else "",
            "summary": _attrs(h5, "summary"),
            "ingest": _attrs(h5, "ingest"),
            "control": _attrs(h5, "control"),
            "sweep": _attrs(h5, "control_sweep"),
            "unloading": _attrs(h5, "unloading"),
            "stages": [g for g in ("ingest", "dynamics", "contact", "unloading", "control", "control_sweep", "brace_unloading") if g in h5],
            "cases": _read_cases(h5),
            "cycle": {k: _array(h5, f"gait_cycle/{k}") for k in (h5.get("gait_cycle") or {})},
            "sweep_curve": {k: _array(h5, f"control_sweep/{k}") for k in ("t_max_nm", "max_abs_error_rad", "rms_error_rad")},
            "brace_unloading": ({k: _array(h5, f"brace_unloading/{k}") for k in h5["brace_unloading"]}
                                if isinstance(h5.get("brace_unloading"), h5py.Group) else None),
            "brace_unloading_attrs": _attrs(h5, "brace_unloading"),
        }
    data["mass_kg"] = _first_finite(data["summary"].get("mass_kg"), data["unloading"].get("body_mass"),
                                    data["ingest"].get("subject_mass"))
    return data


def _read_cases(h5) -> dict:
    """{case: {peak_separation (rad), medial_unloading (2,) N, lateral_overloading (2,) N, peak abduction torque N·m, meets}}."""
    import h5py

    cases = {}
    groups = dict(h5["unloading/cases"].items()) if isinstance(h5.get("unloading/cases"), h5py.Group) else {}
    for extra in ("chosen", "medial_minimum"):
        if isinstance(h5.get(f"unloading/{extra}"), h5py.Group):
            groups["ours: " + extra.replace("_", " ")] = h5[f"unloading/{extra}"]
    for name, group in groups.items():
        attrs = dict(group.attrs)
        torque = _array(h5, f"{group.name}/abduction_torque")
        cases[name] = {
            "peak_separation": float(attrs.get("peak_separation", np.nan)),
            "medial_unloading": _array(h5, f"{group.name}/medial_unloading"),
            "lateral_overloading": _array(h5, f"{group.name}/lateral_overloading"),
            "peak_abduction_torque": float(np.nanmax(np.abs(torque))) if torque is not None and len(torque) else np.nan,
            "meets": bool(attrs.get("meets_medial", False)) and bool(attrs.get("meets_lateral", False)),
        }
    return cases


def _first_finite(*values) -> float:
    for value in values:
        try:
            if value is not None and np.isfinite(float(value)):
                return float(value)
        except (TypeError, ValueError):
            continue
    return float("nan")


# --------------------------------------------------------------------------- sections


def summary_rows(data: dict) -> list[tuple[str, str]]:
    """(quantity, value) rows of the summary table."""
    s = data["summary"]
    rows = []
    for label, n, bw in (("peak medial contact force, before", "peak_mcf_n", "peak_mcf_bw"),
                         ("peak medial contact force, after", "peak_mcf_after_n", "peak_mcf_after_bw"),
                         ("peak lateral contact force, before", "peak_lcf_n", "peak_lcf_bw"),
                         ("peak lateral contact force, after", "peak_lcf_after_n", "peak_lcf_after_bw")):
        rows.append((label, f"{number(s.get(n), 0, 'N')} ({number(s.get(bw), 2, 'BW')})"))
    rows.append(("peak total contact force, before", number(s.get("peak_total_bw"), 2, "BW")))
    rows += peak_timing_rows(data)
    rows.append(("correction (peak separation angle)", number(s.get("correction_deg"), 2, "deg")))
    rows.append(("required brace torque (smallest T_max meeting the tracking criterion)", number(s.get("required_torque_nm"), 1, "N·m")))
    curve = data["brace_unloading_attrs"]
    if curve:
        rows.append(("medial unloading at the paper's saturation torque "
                     f"({number(curve.get('paper_t_max_nm'), 1, 'N·m')})", number(curve.get("paper_t_max_medial_unloading_bw"), 2, "BW")))
    rows.append(("status", str(s.get("status", "–"))))
    return rows


def peak_timing_rows(data: dict) -> list[tuple[str, str]]:
    """Rows of the unbraced first and second peaks (BW) of the medial, lateral and total contact
    force and where each falls in the gait cycle (%), as the results file's summary holds them
    (:mod:`pipeline.cycle_peaks`); none for a file written before the summary had them."""
    summary = data["summary"]
    rows = []
    for name, label in (("mcf", "medial"), ("lcf", "lateral"), ("total", "total")):
        if f"{name}_peak1_bw" not in summary:
            continue
        cells = []
        for k in ("peak1", "peak2"):
            value, pct = summary[f"{name}_{k}_bw"], summary[f"{name}_{k}_pct"]
            cells.append(f"{number(value, 2, 'BW')} at {number(pct, 0, '%')}" if np.isfinite(value) else "– (not in the data)")
        rows.append((f"{label} contact force, 1st · 2nd peak of stance, before (at % of the gait cycle)", " · ".join(cells)))
    return rows


def warnings_of(data: dict) -> list[str]:
    """What the reader must know before trusting the numbers."""
    notes = []
    note = data["summary"].get("note") or data["summary"].get("error")  # results files before "note" kept it in "error"
    if note:  # no correction meets both limits (the unloading message of a chosen correction is no warning)
        notes.append(str(note))
    logged = str(data["provenance"].get("warnings") or "")  # what the run warned about (JointReaction set aside, ...)
    notes += [line for line in logged.splitlines() if line.strip() and line not in notes]
    coverage = data["provenance"].get("cycle_coverage_pct")
    if coverage is not None and np.isfinite(coverage) and coverage < 99.5:
        notes.append(f"the trial covers {coverage:.0f} % of the gait cycle: the gait-cycle curves are blank elsewhere")
    if "normative" in str(data["provenance"].get("adduction_source", "")):
        notes.append(f"knee adduction angle: {data['provenance']['adduction_source']}, not measured")
    control = data["control"]
    if control:
        if not control.get("accepted", True):
            notes.append(f"the closed loop does not meet the tracking criterion at T_max = {number(control.get('t_max_nm'), 1, 'N·m')}")
        if control.get("saturated_fraction", 0) and control["saturated_fraction"] > 0:
            notes.append(f"the brace torque saturates {100 * control['saturated_fraction']:.1f} % of the simulated time")
    sweep = data["sweep"]
    if sweep and not np.isfinite(_first_finite(sweep.get("smallest_t_max_nm"))):
        notes.append("no saturation level of the sweep meets the tracking criterion")
    elif sweep and sweep.get("verified_above") is False:
        notes.append("some sweep levels above the required torque fail the tracking criterion")
    missing = [g for g in ("dynamics", "contact", "unloading", "control", "control_sweep", "brace_unloading") if g not in data["stages"]]
    if missing:
        notes.append("stages not in this results file: " + ", ".join(missing))
    return notes


def cases_table(data: dict) -> str:
    """Table 1 beside the paper's numbers (BW at the second MCF peak; N·m/kg)."""
    from pipeline.unloading import PAPER_TABLE1

    mass = data["mass_kg"]
    bw = mass * STANDARD_GRAVITY
    rows = []
    for name, case in data["cases"].items():
        paper = PAPER_TABLE1.get(name, {})
        mu, lo = case["medial_unloading"], case["lateral_overloading"]
        rows.append([
            name,
            number(np.degrees(case["peak_separation"]), 2), number(paper.get("peak_separation_deg"), 2),
            number(mu[-1] / bw if mu is not None and len(mu) else np.nan, 2), number(paper.get("medial_unloading_bw"), 2),
            number(lo[-1] / bw if lo is not None and len(lo) else np.nan, 2), number(paper.get("lateral_overloading_bw"), 2),
            number(case["peak_abduction_torque"] / mass, 2), number(paper.get("abduction_torque_nm_per_kg"), 2),
            "yes" if case["meets"] else "no",
        ])
    headers = ["case", "separation [deg]", "paper", "medial unloading [BW]", "paper", "lateral overloading [BW]", "paper",
               "ours: contact-moment change [N·m/kg]", "paper: abduction torque", "meets both limits"]
    return table(headers, rows)


def figure_list(data: dict) -> list[str]:
    """The page's figures (inline SVG) for which the file has data."""
    cycle, out = data["cycle"], []
    percent = cycle.get("percent")
    bw = data["mass_kg"] * STANDARD_GRAVITY

    def have(*keys):
        return percent is not None and all(cycle.get(k) is not None and np.isfinite(cycle[k]).any() for k in keys)

    c = figures.COLORS
    if have("MCF", "LCF"):
        lines = [("medial, before", cycle["MCF"] / bw, {"color": c["medial"], "linestyle": "--"}),
                 ("lateral, before", cycle["LCF"] / bw, {"color": c["lateral"], "linestyle": "--"})]
        if have("MCF_corrected", "LCF_corrected"):
            lines += [("medial, corrected", cycle["MCF_corrected"] / bw, {"color": c["medial"]}),
                      ("lateral, corrected", cycle["LCF_corrected"] / bw, {"color": c["lateral"]})]
        out.append(figures.cycle_lines(percent, lines, "Compartment contact forces", "contact force [BW]"))
    if have("kam_per_kg"):
        lines = [("adduction (KAM)", cycle["kam_per_kg"], {"color": c["medial"]})]
        if have("kfm_per_kg"):
            lines.append(("flexion (KFM)", cycle["kfm_per_kg"], {"color": c["grey"]}))
        out.append(figures.cycle_lines(percent, lines, "External knee moments", "moment [N·m/kg]"))
    if have("theta_des"):
        lines = [("desired θ_des", np.degrees(cycle["theta_des"]), {"color": c["other"], "linestyle": "--"})]
        if have("theta_controlled"):
            lines.append(("closed loop θ", np.degrees(cycle["theta_controlled"]), {"color": c["brace"]}))
        if have("adduction_angle"):
            lines.append(("natural (unbraced)", np.degrees(cycle["adduction_angle"]), {"color": c["grey"]}))
        out.append(figures.cycle_lines(percent, lines, "Knee adduction angle", "angle [deg]"))
    if have("brace_torque"):
        t_max = data["control"].get("t_max_nm")
        out.append(figures.cycle_lines(percent, [("applied T_brace", cycle["brace_torque"], {"color": c["brace"]})],
                                       "Brace torque, last simulated cycle", "torque [N·m]",
                                       hline=(float(t_max), f"saturation T_max = {t_max:.1f} N·m") if t_max else None))
    if have("delta_M", "delta_L"):
        out.append(figures.cycle_lines(percent, [("medial δ_M", 1e3 * cycle["delta_M"], {"color": c["medial"]}),
                                                 ("lateral δ_L", 1e3 * cycle["delta_L"], {"color": c["lateral"]})],
                                       "Cartilage penetration, unbraced", "depth [mm]"))
    sweep = data["sweep_curve"]
    if sweep.get("t_max_nm") is not None and sweep.get("max_abs_error_rad") is not None and len(sweep["t_max_nm"]):
        order = np.argsort(sweep["t_max_nm"])
        lines = [("max |e|", sweep["t_max_nm"][order], np.degrees(sweep["max_abs_error_rad"][order]), {"color": c["brace"]})]
        if sweep.get("rms_error_rad") is not None:
            lines.append(("RMS e", sweep["t_max_nm"][order], np.degrees(sweep["rms_error_rad"][order]), {"color": c["grey"]}))
        limit = data["sweep"].get("max_error_deg")
        out.append(figures.xy_lines(lines, "Tracking error against the saturation torque", "saturation torque T_max [N·m]",
                                    "tracking error [deg]", vline=(_first_finite(data["summary"].get("required_torque_nm")), "required torque"),
                                    hline=(float(limit), f"criterion {limit:g} deg") if limit else None))
    curve = data["brace_unloading"]
    if curve and curve.get("t_max_nm") is not None and curve.get("medial_unloading_bw") is not None:
        order = np.argsort(curve["t_max_nm"])
        lines = [("medial unloading", curve["t_max_nm"][order], curve["medial_unloading_bw"][order], {"color": c["medial"]})]
        if curve.get("lateral_overloading_bw") is not None:
            lines.append(("lateral overloading", curve["t_max_nm"][order], curve["lateral_overloading_bw"][order], {"color": c["lateral"]}))
        out.append(figures.xy_lines(lines, "Unloading against the brace torque", "saturation torque T_max [N·m]",
                                    "load change at the 2nd MCF peak [BW]",
                                    vline=(_first_finite(data["brace_unloading_attrs"].get("required_t_max_nm")), "required torque")))
    return out


def provenance_section(data: dict) -> str:
    p = data["provenance"]
    facts = [(k, p[k]) for k in ("package_version", "created_utc", "input_key", "axial_source", "moment_source",
                                 "adduction_source", "arms_source") if k in p]
    rows = [(role, f"<code>{escape(info.get('path', ''))}</code>", f"<code>{escape(info.get('sha256', ''))}</code>")
            for role, info in sorted(data["inputs"].items())]
    return (table(["", ""], [(k, v) for k, v in facts], text_columns=(0, 1))
            + table(["input", "file", "SHA-256"], rows, text_columns=(0, 1, 2), html_cells=True)
            + (f"<details><summary>configuration (resolved)</summary><pre>{escape(data['config_toml'])}</pre></details>"
               if data["config_toml"] else ""))


def playback_iframe(path: Path, brace_model=None) -> tuple[str, str | None]:
    """(the ``<iframe srcdoc>`` of the trial's playback, or "", the reason it is missing)."""
    try:
        from pipeline.playback.page import page_html
        from pipeline.playback.results import LEGEND, playback_scene

        vis, trial, views = playback_scene(path, brace_model=brace_model)
        inner = page_html(vis, title=f"playback: {trial['name']}", views=views, legend=LEGEND)
    except UnloaderError as error:
        return "", f"playback not available: {error}"
    return f'<iframe class="playback" title="playback" srcdoc="{escape(inner)}"></iframe>', None


# --------------------------------------------------------------------------- the page


def trial_page_html(path: str | Path, *, brace_model=None, playback: bool = True) -> str:
    """The trial page of results file ``path`` as text (see the module docstring)."""
    path = Path(path)
    data = read_report_data(path)
    p, s = data["provenance"], data["summary"]
    name = str(p.get("trial") or f"{s.get('subject', '')}/{s.get('trial', path.stem)}")
    facts = [f"model <b>{escape(p.get('model', '–'))}</b>", f"side {escape(p.get('side', '–'))}",
             f"mass {number(data['mass_kg'], 1, 'kg')}",
             f"time {number(p.get('start_time_s'), 2)}–{number(p.get('end_time_s'), 2)} s",
             f"gait cycle covered {number(p.get('cycle_coverage_pct'), 0, '%')}"]
    notes = warnings_of(data)
    iframe, missing = playback_iframe(path, brace_model) if playback else ("", None)
    if missing:
        notes.append(missing)
    body = [f"<h1>unloader report: {escape(name)}</h1>", f'<p class="sub">{" · ".join(facts)}</p>',
            "<h2>Summary</h2>", table(["quantity", "value"], summary_rows(data), text_columns=(0,))]
    message = data["unloading"].get("message") or p.get("unloading_message")
    if message and message not in notes:  # the unloading stage's verdict on the chosen correction
        body.append(f'<p class="sub">{escape(str(message))}</p>')
    if notes:
        body += ["<h2>Warnings</h2>"] + [f'<div class="warning">{escape(n)}</div>' for n in notes]
    if iframe:
        body += ["<h2>Playback</h2>",
                 '<p class="sub">The subject as the model moves it, braced knee following the controller. Arrows: ground '
                 "reactions at the centre of pressure; medial and lateral knee contact forces before (translucent) and after "
                 "the correction; the commanded brace torque about the knee's antero-posterior axis. Time controls: "
                 "<i>Open Controls → Animations</i>; <i>Knee</i> jumps the camera to the knee.</p>", iframe]
    if data["cases"]:
        body += ["<h2>The paper's cases beside ours</h2>",
                 '<p class="sub">Medial unloading and lateral overloading at the second MCF peak (BW), as Table 1 of the paper.</p>',
                 cases_table(data)]
    plots = figure_list(data)
    if plots:
        body += ["<h2>Figures</h2>", '<div class="figures">' + "".join(plots) + "</div>"]
    body += ["<h2>Provenance</h2>", provenance_section(data)]
    return page(f"unloader report: {name}", "\n".join(body))


def write_trial_report(h5_path: str | Path, out_path: str | Path | None = None, *, brace_model=None,
                       playback: bool = True) -> tuple[Path, int]:
    """Write the trial page of ``h5_path`` (default: beside it, ``.html``); (path, size in bytes).

    ``brace_model`` reuses a loaded model for the playback; ``playback=False`` leaves it out.
    Written atomically (temporary name, then rename).

    Example
    -------
    >>> # write_trial_report("results/subject01/subject01_walk1.h5")
    """
    h5_path = Path(h5_path)
    out = h5_path.with_suffix(".html") if out_path is None else Path(out_path)
    payload = trial_page_html(h5_path, brace_model=brace_model, playback=playback).encode("utf-8")
    atomic_write_bytes(out, payload)
    log.debug("wrote %s (%.0f kB)", out, len(payload) / 1e3)
    return out, len(payload)


def warm_up_trial_report(model: str, side: str | None = None) -> None:
    """Pay a process's one-time costs of :func:`write_trial_report` for a trial of ``model``
    (a shipped name or a model file) braced on ``side``: the playback's modules imported (meshcat,
    trimesh), the model loaded and its display meshes read (both kept per process). The run's
    page process calls it while the trial is being computed."""
    from pipeline.playback.display_geometry import display_model
    from pipeline.playback.meshes import display_mesh
    from pipeline.playback.page import page_html  # noqa: F401 - imported for its one-time cost
    from pipeline.playback.results import playback_scene  # noqa: F401

    brace_model = display_model(model, side=side)
    for geometry in brace_model.visual_model.geometryObjects:
        display_mesh(geometry)
