"""Report pages (pipeline.report): the trial page and the cohort page, from real results files.

The results files are produced here by the pipeline itself on the two shipped trials
(subject01 walk1 on Gait2354; lenhart2015 overground 17), once per module. The browser
tests open the pages in headless Chromium (``browser_check``) and check that no JavaScript
error occurs on the page nor inside the embedded playback, that the figures and tables are
there, that the playback draws the whole subject (pixel statistics of the screenshot) and
that the cohort table sorts.
"""

from __future__ import annotations

import html
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from browser_check import CHROMIUM, SKIP_REASON, pixels, run_page, uncaught

from pipeline.errors import UnloaderError
from pipeline.report import write_cohort_page, write_trial_report
from pipeline.report.trial import read_report_data, warnings_of


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{trial: (results file, summary row)} of the two shipped trials, computed by the pipeline."""
    from pipeline.config import default_config
    from pipeline.job import compute_and_write, shipped_spec

    out = tmp_path_factory.mktemp("runs")
    made = {}
    for name in ("subject01_walk1", "lenhart2015_overground17"):
        _, path, row = compute_and_write(shipped_spec(name), default_config(), out)
        made[name] = (path, row)
    return out, made


@pytest.fixture(scope="module")
def subject01_page(runs):
    _, made = runs
    path, _ = made["subject01_walk1"]
    page, size = write_trial_report(path)
    return path, page, size


def _svgs(text: str) -> list[str]:
    return re.findall(r"<svg .*?</svg>", text, flags=re.S)


def _labels(svg: str) -> list[str]:
    """The text of an inline SVG figure (matplotlib writes text as <text> with svg.fonttype none)."""
    return [html.unescape(t) for t in re.findall(r"<text[^>]*>([^<]*)</text>", svg)]


# --------------------------------------------------------------------------- the trial page


def test_trial_page_shows_the_results_files_numbers(subject01_page):
    path, page, size = subject01_page
    text = page.read_text()
    assert page == path.with_suffix(".html") and size == page.stat().st_size
    with h5py.File(path) as h5:
        s = dict(h5["summary"].attrs)
        message = h5["unloading"].attrs["message"]
        sha = h5["provenance/inputs/kinematics"].attrs["sha256"]
    assert f"{s['peak_mcf_n']:.0f} N ({s['peak_mcf_bw']:.2f} BW)" in text
    assert f"{s['peak_mcf_after_n']:.0f} N ({s['peak_mcf_after_bw']:.2f} BW)" in text
    assert f"{s['correction_deg']:.2f} deg" in text and f"{s['required_torque_nm']:.1f} N·m" in text
    assert html.escape(message, quote=True) in text  # the stage's message, verbatim (a warning only when no correction is chosen)
    assert sha in text and "subject01_walk1_ik.mot" in text  # provenance: the inputs with their hashes
    assert "[control]" in text  # the resolved configuration


def test_trial_page_gives_first_and_second_peaks_and_where_they_fall(subject01_page):
    """The page's peak rows are the results file's own curves: each compartment's first and second
    peak of stance (BW) and its % of the gait cycle; the higher of the two is the curve's stance
    maximum, the first falls in loading response and the second in push-off."""
    from pipeline.units import STANDARD_GRAVITY

    path, page, _ = subject01_page
    text = html.unescape(page.read_text())
    data = read_report_data(path)
    bw = data["mass_kg"] * STANDARD_GRAVITY
    with h5py.File(path) as h5:
        events = dict(h5["ingest/events"].attrs)
        frames = {k: h5[f"contact/{k}"][:] for k in ("time", "MCF", "LCF", "F_axial")}
    percent = 100 * (frames["time"] - events["cycle_start"]) / (events["cycle_end"] - events["cycle_start"])
    for key, label in (("MCF", "medial"), ("LCF", "lateral"), ("F_axial", "total")):
        match = re.search(label + r" contact force, 1st · 2nd peak of stance, before \(at % of the gait cycle\)</td>\s*<td[^>]*>"
                          r"([\d.]+) BW at (\d+) % · ([\d.]+) BW at (\d+) %", text)
        assert match, label
        first, first_pct, second, second_pct = (float(g) for g in match.groups())
        stance = (percent >= 0) & (percent <= 62)  # subject01's right toe-off at 62 % of its cycle
        assert max(first, second) == pytest.approx(np.nanmax(frames[key][stance]) / bw, abs=0.006)
        assert 8 <= first_pct <= 25 and 40 <= second_pct <= 58
    assert f"{data['summary']['peak_total_bw']:.2f} BW" in text


def test_trial_page_has_the_papers_cases_beside_ours(subject01_page):
    _, page, _ = subject01_page
    text = page.read_text()
    table = text[text.index("The paper's cases beside ours"):]
    table = table[:table.index("</table>")]
    row = re.search(r"<tr><td class=\"text\">case2</td>(.*?)</tr>", table).group(1)
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", row)
    assert cells[1] == "1.70" and cells[3] == "1.18" and cells[5] == "1.14"  # the paper's Table 1 column
    assert "ours: medial minimum" in table


def test_every_figure_has_units_on_both_axes(subject01_page):
    _, page, _ = subject01_page
    figures = _svgs(page.read_text())
    assert len(figures) >= 6
    for svg in figures:
        labels = _labels(svg)
        with_units = [t for t in labels if re.search(r"\[[^\]]+\]", t)]
        assert len(with_units) >= 2, labels  # x and y axis labels carry their unit


def test_trial_page_is_self_contained(subject01_page):
    _, page, _ = subject01_page
    text = page.read_text()
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)\s*=\s*["']?(https?:)?//""", text)
    inner = html.unescape(re.search(r'<iframe class="playback"[^>]*srcdoc="([^"]*)"', text).group(1))
    assert "MeshCat.Viewer" in inner and '"Knee": "bodies/' in inner and '{"Whole body": "bodies/' in inner  # its views


def test_missing_stages_leave_their_sections_out(runs, tmp_path):
    """A file without control, sweep, unloading-curve and gait-cycle groups still gets a page, with a note."""
    _, made = runs
    path = tmp_path / "partial.h5"
    shutil.copy(made["subject01_walk1"][0], path)
    with h5py.File(path, "a") as h5:
        for group in ("control", "control_sweep", "brace_unloading", "gait_cycle"):
            del h5[group]
    data = read_report_data(path)
    assert any("control, control_sweep" in note for note in warnings_of(data))
    page, _ = write_trial_report(path, tmp_path / "partial.html", playback=False)
    text = page.read_text()
    assert "stages not in this results file: control, control_sweep, brace_unloading" in text
    assert len(_svgs(text)) == 0 and "<h2>Figures</h2>" not in text and "<iframe" not in text


def test_the_unloading_curve_is_drawn_when_the_file_has_it(runs, tmp_path):
    """The run's own ``brace_unloading`` group gives the curve figure and the paper-torque summary value."""
    _, made = runs
    path = made["subject01_walk1"][0]
    with h5py.File(path, "r") as h5:
        at_paper = float(h5["brace_unloading"].attrs["paper_t_max_medial_unloading_bw"])
    page, _ = write_trial_report(path, tmp_path / "curve.html", playback=False)
    titles = [t for svg in _svgs(page.read_text()) for t in _labels(svg)]
    assert "Unloading against the brace torque" in titles and "load change at the 2nd MCF peak [BW]" in titles
    assert f"{at_paper:.2f} BW" in page.read_text()  # the summary row at the paper's 27.6 N·m


def test_bad_results_file_is_a_clear_error(tmp_path):
    with pytest.raises(UnloaderError, match="cannot read"):
        write_trial_report(tmp_path / "missing.h5")
    with h5py.File(tmp_path / "empty.h5", "w"):
        pass
    with pytest.raises(UnloaderError, match="not a results file"):
        write_trial_report(tmp_path / "empty.h5")
    assert not (tmp_path / "empty.html").exists()  # nothing half-written


def test_cli_report(subject01_page, tmp_path, capsys):
    from pipeline.cli import main

    path, _, _ = subject01_page
    assert main(["report", str(path), "-o", str(tmp_path / "r.html"), "--no-playback"]) == 0
    assert (tmp_path / "r.html").is_file() and "wrote" in capsys.readouterr().out
    assert main(["report", str(tmp_path / "nothing.h5")]) != 0
    assert "cannot read results file" in capsys.readouterr().err


# --------------------------------------------------------------------------- the cohort page


def _cohort_rows(runs):
    from pipeline.trial_summary import TrialSummary

    _, made = runs
    rows = [row for _, row in made.values()]
    rows.append(TrialSummary(subject="s9", trial="broken_walk", status="failed", error="walk.mot line 12: 'abc' is not a number"))
    return rows


def test_cohort_page_rows_failures_and_links(runs, subject01_page):
    out, made = runs
    page, _ = write_cohort_page(out, _cohort_rows(runs))
    text = page.read_text()
    assert page == out / "cohort.html"
    body = text[text.index("<tbody>"):text.index("</tbody>")]
    assert body.count("<tr") == 3  # one row per trial, the failed one included
    assert "walk.mot line 12: &#x27;abc&#x27; is not a number" in text  # the failure with its reason
    assert text.count('class="failed"') == 1
    href = re.search(r'<a href="([^"]+)">subject01_walk1</a>', text).group(1)
    assert (out / href).resolve() == made["subject01_walk1"][0].with_suffix(".html").resolve()
    assert "lenhart2015_overground17</a>" not in text  # no page written for it: no link
    legends = [t for svg in _svgs(text) for t in _labels(svg)]
    assert any("n = 2" in t for t in legends)  # mean ± SD over the two finished trials
    assert any(t.startswith("Required brace torque (n = 2)") for t in legends)


def test_cohort_page_counts_unchanged_trials_and_shows_notes(runs, tmp_path):
    """A rerun batch reports its unchanged trials as skipped: they have results files, so the
    figures keep them; a done trial's note (a JointReaction file set aside) is shown."""
    import dataclasses

    out, _ = runs
    rows = _cohort_rows(runs)
    rows = [dataclasses.replace(rows[0], status="skipped"),
            dataclasses.replace(rows[1], note="walk_jr.sto: the JointReaction file is set aside: mostly tensile"), rows[2]]
    page, _ = write_cohort_page(out, rows, path=tmp_path / "rerun.html")
    text = page.read_text()
    legends = [t for svg in _svgs(text) for t in _labels(svg)]
    assert any("n = 2" in t for t in legends) and any(t.startswith("Required brace torque (n = 2)") for t in legends)
    assert "the JointReaction file is set aside: mostly tensile" in text


def test_cohort_mean_and_sd_are_those_of_the_trials(runs):
    """The mean ± SD band drawn for the medial force is numpy's over the trials' /gait_cycle (BW)."""
    from pipeline.report import cohort, figures

    rows = [r for r in map(cohort._row, _cohort_rows(runs)) if r["status"] == "done"]
    curves = [cohort.read_cycle_curves(r["result_file"], r["mass_kg"]) for r in rows]
    recorded = {}
    original = figures.mean_sd

    def record(percent, groups, title, unit):
        recorded[title] = groups
        return ""

    figures.mean_sd = record
    try:
        cohort.cohort_figures(curves, rows)
    finally:
        figures.mean_sd = original
    (label, values, _), _ = recorded["Medial contact force"]
    expected = []
    for r in rows:
        with h5py.File(r["result_file"]) as h5:
            expected.append(h5["gait_cycle/MCF"][()] / (r["mass_kg"] * 9.80665))
    assert label == "before" and np.allclose(values, np.array(expected), equal_nan=True)


# --------------------------------------------------------------------------- in a real browser


_INNER_ERRORS = ('<script>window.__errors = []; window.addEventListener("error", e => window.__errors.push(e.message));'
                 'window.addEventListener("unhandledrejection", e => window.__errors.push("rejection: " + e.reason));</script>')


def _stance_time(results: Path) -> float:
    """A time (s after the playback's start) when the right foot carries more than half its peak load."""
    with h5py.File(results) as h5:
        start = h5["dynamics/time"][0]
        load = h5["ingest/external_loads/0"]
        t, fy = load["time"][()], load["force"][:, 1]
        inside = (t >= start) & (t <= h5["dynamics/time"][-1])
        k = np.flatnonzero(inside & (fy > 0.5 * fy[inside].max()))
    return float(t[k[len(k) // 2]] - start)


@pytest.mark.skipif(CHROMIUM is None, reason=SKIP_REASON)
def test_trial_page_in_chromium_draws_the_whole_subject(subject01_page, tmp_path):
    path, page, _ = subject01_page
    text = page.read_text()
    copy = tmp_path / "trial.html"  # the playback gets its own error capture, first in its <head>
    copy.write_text(text.replace("&lt;head&gt;", "&lt;head&gt;" + html.escape(_INNER_ERRORS, quote=True), 1))
    stance = _stance_time(path)
    report_js = """
    report.figures = document.querySelectorAll("svg.figure").length;
    report.tables = document.querySelectorAll("table").length;
    const frame = document.querySelector("iframe.playback");
    const r = frame.getBoundingClientRect();
    report.rect = [r.left, r.top, r.width, r.height];
    const w = frame.contentWindow, viewer = w.viewer;
    report.inner_errors = w.__errors;
    report.meshes = 0;
    viewer.scene_tree.find(["meshcat", "unloader", "bodies"]).object.traverse(o => { if (o.isMesh) report.meshes += 1; });
    report.arrows = Object.keys(viewer.scene_tree.find(["meshcat", "unloader", "arrows"]).children);
    viewer.animator.pause(); viewer.animator.seek(STANCE);
    report.grf_visible = viewer.scene_tree.find(["meshcat", "unloader", "arrows", "grf_right"]).object.visible;
    report.panel = !!w.document.getElementById("unloader-views");
    """.replace("STANCE", repr(stance))
    screenshot = tmp_path / "trial.png"
    report, stderr = run_page(copy, report_js, screenshot, size=(1100, 1700), budget_ms=10000, delay_ms=4000, timeout_s=120)
    assert report["errors"] == [] and report["inner_errors"] == [], report
    assert not uncaught(stderr) and report["external"] == []
    assert report["figures"] >= 6 and report["tables"] >= 4
    assert report["meshes"] >= 19 + 3  # every Gait2354 mesh (both legs, pelvis, torso) + knee surfaces/brace
    assert {"grf_right", "grf_left", "medial", "lateral", "medial_before", "lateral_before", "brace_torque"} <= set(report["arrows"])
    assert report["grf_visible"] is True and report["panel"] is True

    left, top, width, height = (int(round(v)) for v in report["rect"])
    assert top + height <= 1700, "the playback is not in the screenshot"
    image = pixels(screenshot)[top + 20: top + height - 20, left + 5: left + width - 5].astype(int)
    bone = (image.min(axis=2) > 195) & (image.max(axis=2) - image.min(axis=2) < 30)  # white-grey bone, not the blue sky
    rows, cols = np.nonzero(bone)
    assert len(rows) > 1500, f"no body on the screenshot ({len(rows)} bone pixels)"
    # The whole subject, head to feet: far taller than the femur and tibia alone (about half its height).
    assert rows.max() - rows.min() > 0.3 * image.shape[0], (rows.min(), rows.max(), image.shape)
    assert image.std() > 20 and len(np.unique(image.reshape(-1, 3), axis=0)) > 200  # not a blank canvas


@pytest.mark.skipif(CHROMIUM is None, reason=SKIP_REASON)
def test_cohort_page_in_chromium_sorts(runs, subject01_page, tmp_path):
    out, _ = runs
    page, _ = write_cohort_page(out, _cohort_rows(runs), path=out / "cohort_browser.html")
    report_js = """
    const table = document.querySelector("table.sortable");
    report.rows = table.tBodies[0].rows.length;
    report.figures = document.querySelectorAll("svg.figure").length;
    const header = [...table.querySelectorAll("th")].find(th => th.textContent.startsWith("required torque"));
    const column = [...header.parentNode.children].indexOf(header);
    header.click();
    report.ascending = [...table.tBodies[0].rows].map(r => r.cells[column].dataset.value);
    header.click();
    report.descending = [...table.tBodies[0].rows].map(r => r.cells[column].dataset.value);
    report.links = [...document.querySelectorAll("table.sortable a")].map(a => a.href);
    """
    report, stderr = run_page(page, report_js, tmp_path / "cohort.png", size=(1300, 900))
    assert report["errors"] == [] and not uncaught(stderr) and report["external"] == []
    assert report["rows"] == 3 and report["figures"] >= 4
    numbers = [float(v) for v in report["ascending"] if v]
    assert numbers == sorted(numbers) and len(numbers) == 2
    assert [float(v) for v in report["descending"] if v] == sorted(numbers, reverse=True)
    assert len(report["links"]) == 1 and report["links"][0].startswith("file://")
    assert Path(report["links"][0][len("file://"):]).is_file()
