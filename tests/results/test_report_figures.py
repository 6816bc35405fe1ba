"""The report pages' inline SVG figures (pipeline.report.figures), read back from the SVG.

A figure is drawn from data the test makes up; the curve's path is mapped back to data
coordinates through the figure's own tick labels (the text and the position of the ticks
the reader sees), so the test fails if the curve, the ticks or their labels are misplaced.
"""

from __future__ import annotations

import html
import re

import numpy as np
import pytest

from pipeline.report import figures


def _ticks(svg: str) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """(x ticks [(pixel x, value)], y ticks [(pixel y, value)]) from the tick labels' <text>."""
    xs, ys = [], []
    for x, y, size, anchor, text in re.findall(r'<text x="([^"]+)" y="([^"]+)" font-size="([^"]+)" text-anchor="([^"]+)">([^<]*)</text>', svg):
        if size != "10":
            continue
        value = float(html.unescape(text).replace("\u2212", "-"))
        if anchor == "middle":
            xs.append((float(x), value))
        else:
            ys.append((float(y) - 3.5, value))  # the label's baseline sits 3.5 px under its tick
    return xs, ys


def _to_data(ticks: list[tuple[float, float]], pixels: np.ndarray) -> np.ndarray:
    """Pixels to data values by the line through the ticks (least squares)."""
    p, v = np.array(ticks).T
    slope, offset = np.polyfit(p, v, 1)
    assert np.allclose(slope * p + offset, v, atol=1e-4 * np.ptp(v)), "ticks not evenly spaced"
    return slope * pixels + offset


def _paths(svg: str, color: str) -> list[np.ndarray]:
    """Each curve of ``color`` as (points, 2) pixels, broken at every M."""
    out = []
    for d in re.findall(rf'<path d="([^"]+)" fill="none" stroke="{color}"', svg):
        for piece in d.split("M")[1:]:
            out.append(np.array([[float(a) for a in point.split()] for point in piece.split("L")]))
    return out


def test_a_cycle_curve_reads_back_as_its_data():
    percent = np.linspace(0, 100, 101)
    values = 1.7 * np.sin(percent / 15) + 0.3
    svg = figures.cycle_lines(percent, [("medial", values, {"color": "#e8590c"})], "Title", "force [BW]")
    xticks, yticks = _ticks(svg)
    assert len(xticks) >= 3 and len(yticks) >= 3
    (curve,) = _paths(svg, "#e8590c")
    x, y = _to_data(xticks, curve[:, 0]), _to_data(yticks, curve[:, 1])
    span = np.ptp(values)
    assert np.allclose(x, percent, atol=0.02) and np.allclose(y, values, atol=1e-4 * span + 0.01 * span / 260)


def test_a_gap_in_the_data_breaks_the_curve():
    percent = np.linspace(0, 100, 101)
    values = percent / 10.0
    values[40:60] = np.nan  # outside the trial's coverage of the cycle
    svg = figures.cycle_lines(percent, [("a", values, {"color": "#111111"}), ("b", -values, {"color": "#222222"})], "T", "y [1]")
    pieces = _paths(svg, "#111111")
    assert [len(p) for p in pieces] == [40, 41]
    xticks, _ = _ticks(svg)
    assert np.allclose(_to_data(xticks, pieces[1][:, 0]), percent[60:], atol=0.02)


def test_xy_figure_marks_and_legend():
    x = np.array([20.0, 25.0, 27.5, 28.0])
    y = np.array([0.43, 0.40, 0.36, 0.35])
    svg = figures.xy_lines([("max |e|", x, y, {"color": "#ae3ec9"})], "Sweep", "T_max [N·m]", "error [deg]",
                           vline=(55.4, "required torque"), hline=(0.1, "criterion 0.1 deg"))
    xticks, yticks = _ticks(svg)
    (vertical,) = _paths(svg, "#868e96")[:1]  # the required-torque line, then the criterion's
    assert np.allclose(_to_data(xticks, vertical[:, 0]), 55.4, atol=1e-2)
    assert np.allclose(_to_data(yticks, _paths(svg, "#868e96")[1][:, 1]), 0.1, atol=1e-3)
    (curve,) = _paths(svg, "#ae3ec9")
    assert np.allclose(_to_data(yticks, curve[:, 1]), y, atol=1e-3)
    assert svg.count('<circle') == len(x) + 1  # a marker per point, one in the legend
    labels = [html.unescape(t) for t in re.findall(r"<text[^>]*>([^<]*)</text>", svg)]
    assert {"Sweep", "T_max [N·m]", "error [deg]", "max |e|", "required torque", "criterion 0.1 deg"} <= set(labels)


def test_mean_sd_band_is_the_trials_mean_and_sd():
    percent = np.linspace(0, 100, 11)
    trials = np.array([np.linspace(1, 2, 11), np.linspace(1.5, 3, 11), np.linspace(0.5, 1, 11)])
    svg = figures.mean_sd(percent, [("before", trials, "#868e96")], "Medial", "force [BW]")
    _, yticks = _ticks(svg)
    (mean,) = _paths(svg, "#868e96")
    assert np.allclose(_to_data(yticks, mean[:, 1]), trials.mean(axis=0), atol=1e-3)
    points = re.search(r'<polygon points="([^"]+)"', svg).group(1).split()
    band = _to_data(yticks, np.array([float(p.split(",")[1]) for p in points]))
    sd = trials.std(axis=0)
    assert np.allclose(band[:11], trials.mean(axis=0) + sd, atol=1e-3)
    assert np.allclose(band[11:][::-1], trials.mean(axis=0) - sd, atol=1e-3)
    assert "before (mean ± SD, n = 3)" in html.unescape(svg)


def test_distribution_counts_every_finite_value():
    values = np.array([10.0, 12.0, 12.5, 30.0, np.nan])
    svg = figures.distribution(values, "Required brace torque", "torque [N·m]", "#ae3ec9")
    assert "Required brace torque (n = 4)" in svg
    _, yticks = _ticks(svg)
    heights = [float(h) for h in re.findall(r'<rect x="[^"]+" y="[^"]+" width="[^"]+" height="([^"]+)" fill="#ae3ec9"', svg)]
    counts = np.histogram(values[np.isfinite(values)], bins=4)[0]
    scale = abs(_to_data(yticks, np.array([0.0, 1.0])) @ np.array([-1.0, 1.0]))  # data per pixel
    assert sorted(np.round(np.array(heights) * scale, 2)) == sorted(c for c in counts if c)
    assert re.search(r'<path d="((M[0-9.]+ [0-9.]+v12){4})"', svg)  # a tick per trial


@pytest.mark.parametrize("low, high", [(0.0, 1.0), (-3.3, 3.4), (0.1, 0.45), (18.2, 57.0), (-0.03, 0.0), (1e-4, 3e-4), (-760.0, 580.0)])
def test_nice_ticks(low, high):
    ticks = figures.nice_ticks(low, high)
    assert 3 <= len(ticks) <= 8 and ticks[0] >= low - 1e-12 and ticks[-1] <= high + 1e-12
    step = np.diff(ticks)
    assert np.allclose(step, step[0])
    mantissa = step[0] / 10 ** np.floor(np.log10(step[0]))
    assert any(np.isclose(mantissa, m) for m in (1, 2, 2.5, 5))
    labels = [figures.tick_label(t, ticks) for t in ticks]
    assert len(set(labels)) == len(labels)  # enough decimals to tell them apart
