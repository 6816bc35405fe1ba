"""Inline SVG figures for the report pages, written directly (no plotting library).

Every figure has a title, axis labels with units and a legend where it has more than one
line; each function returns the ``<svg class="figure">`` element to put straight into a
page, text kept as ``<text>``. The curves are the data themselves, mapped linearly onto the
plot area (0.01 px resolution); a non-finite value breaks a curve (a blank stretch, as in
matplotlib). Axis ranges are the data's (and the marker lines') with a 5 % margin, ticks at
1, 2, 2.5 or 5 × 10^k. Drawing with matplotlib cost ~0.2 s per figure and its import 0.3 s,
the largest part of a page (``benchmarks/bench_run.py``); this costs ~1 ms.

Styles are given as matplotlib's keywords: ``color``, ``linestyle`` ("-", "--", ":", "-."),
``marker`` ("o") and ``markersize`` (pt).
"""

from __future__ import annotations

import html
import math

import numpy as np

COLORS = {"medial": "#e8590c", "lateral": "#1c7ed6", "brace": "#ae3ec9", "other": "#2f9e44", "grey": "#868e96"}
WIDTH, HEIGHT = 640, 340  # px, the viewBox: two per row on a wide screen, one on a narrow one
LEFT, RIGHT, TOP, BOTTOM = 72, 628, 30, 290  # the plot area's edges, px
MARGIN = 0.05  # of the data range, on each side (matplotlib's default)
DASHES = {"-": "", "--": "6 3", ":": "1.5 2.5", "-.": "6 2.5 1.5 2.5"}
TICK_STEPS = (1.0, 2.0, 2.5, 5.0, 10.0)


# --------------------------------------------------------------------------- axes


def nice_ticks(low: float, high: float, most: int = 8) -> np.ndarray:
    """Tick values inside [low, high] at a step of 1, 2, 2.5 or 5 × 10^k, at most ``most`` of them."""
    span = high - low
    raw = span / max(most - 1, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(s * power for s in TICK_STEPS if s * power * (most - 1) >= span * (1 - 1e-9))
    first = math.ceil(low / step - 1e-9)
    ticks = (first + np.arange(int(math.floor(high / step + 1e-9)) - first + 1)) * step
    return np.where(np.abs(ticks) < step * 1e-9, 0.0, ticks)


def tick_label(value: float, ticks: np.ndarray) -> str:
    """``value`` with as many decimals as the tick step needs; minus as U+2212 (as matplotlib)."""
    step = float(np.min(np.diff(ticks))) if len(ticks) > 1 else 1.0
    decimals = 0
    while decimals < 10 and abs(round(step, decimals) - step) > 1e-9 * max(1.0, abs(step)):
        decimals += 1
    text = f"{value:.{decimals}f}"
    return text.replace("-", "\u2212") if value < 0 else text


def data_range(values: list[np.ndarray], fixed: tuple[float, float] | None = None) -> tuple[float, float]:
    """The axis range: ``fixed``, else the finite values' range widened by MARGIN on each side."""
    if fixed is not None:
        return fixed
    finite = np.concatenate([np.asarray(v, dtype=float).ravel() for v in values] or [np.zeros(0)])
    finite = finite[np.isfinite(finite)]
    if not len(finite):
        return -0.05, 0.05
    low, high = float(finite.min()), float(finite.max())
    if high - low <= 1e-12 * max(1.0, abs(high)):
        half = 0.05 * abs(low) if low != 0 else 0.05
        return low - half, high + half
    pad = MARGIN * (high - low)
    return low - pad, high + pad


class Axes:
    """A linear map from data (x, y) to the plot area (px, y down) and the SVG pieces drawn on it."""

    def __init__(self, xlim: tuple[float, float], ylim: tuple[float, float]):
        self.xlim, self.ylim = xlim, ylim
        self.parts: list[str] = []

    def px(self, x) -> np.ndarray:
        x0, x1 = self.xlim
        return LEFT + (np.asarray(x, dtype=float) - x0) * (RIGHT - LEFT) / (x1 - x0)

    def py(self, y) -> np.ndarray:
        y0, y1 = self.ylim
        return BOTTOM - (np.asarray(y, dtype=float) - y0) * (BOTTOM - TOP) / (y1 - y0)

    def line(self, x, y, style: dict, width: float = 1.5) -> None:
        """A curve through (x, y), broken where either is not finite; markers if the style has one."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        px, py = self.px(x), self.py(y)
        ok = np.isfinite(px) & np.isfinite(py)
        color = _color(style)
        dash = DASHES.get(style.get("linestyle", style.get("ls", "-")), "")
        commands = []
        for k in range(len(px)):
            if ok[k]:
                commands.append(f"{'L' if k and ok[k - 1] else 'M'}{px[k]:.2f} {py[k]:.2f}")
        if commands:
            self.parts.append(f'<path d="{"".join(commands)}" fill="none" stroke="{color}" stroke-width="{width}"'
                              f'{f" stroke-dasharray={chr(34)}{dash}{chr(34)}" if dash else ""} stroke-linejoin="round"/>')
        if style.get("marker") == "o":
            radius = 0.5 * float(style.get("markersize", style.get("ms", 6))) * 4 / 3  # pt -> px
            self.parts += [f'<circle cx="{a:.2f}" cy="{b:.2f}" r="{radius:.2f}" fill="{color}"/>'
                           for a, b in zip(px[ok], py[ok])]

    def band(self, x, low, high, color: str, opacity: float = 0.2) -> None:
        """The region between ``low`` and ``high`` over ``x``, one polygon per finite stretch."""
        x, low, high = (np.asarray(v, dtype=float) for v in (x, low, high))
        ok = np.isfinite(x) & np.isfinite(low) & np.isfinite(high)
        for run in _runs(ok):
            xs, top, bottom = self.px(x[run]), self.py(high[run]), self.py(low[run])
            points = [f"{a:.2f},{b:.2f}" for a, b in zip(xs, top)] + [f"{a:.2f},{b:.2f}" for a, b in zip(xs[::-1], bottom[::-1])]
            self.parts.append(f'<polygon points="{" ".join(points)}" fill="{color}" fill-opacity="{opacity}" stroke="none"/>')

    def hline(self, y: float, color: str, linestyle: str) -> None:
        self.line([self.xlim[0], self.xlim[1]], [y, y], {"color": color, "linestyle": linestyle}, width=1.2)

    def vline(self, x: float, color: str, linestyle: str) -> None:
        self.line([x, x], [self.ylim[0], self.ylim[1]], {"color": color, "linestyle": linestyle}, width=1.2)


def _runs(mask: np.ndarray) -> list[slice]:
    """The slices of consecutive True values of ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2])]


def _color(style: dict) -> str:
    return str(style.get("color", style.get("c", "#1f77b4")))


def _text(x: float, y: float, text: str, size: float = 11, anchor: str = "middle", extra: str = "") -> str:
    return (f'<text x="{x:.2f}" y="{y:.2f}" font-size="{size}" text-anchor="{anchor}"{extra}>'
            f"{html.escape(str(text), quote=False)}</text>")


def _frame(axes: Axes, title: str, xlabel: str, ylabel: str) -> list[str]:
    """Background, grid, ticks with their labels, the box, the title and both axis labels."""
    parts = [f'<rect width="{WIDTH}" height="{HEIGHT}" fill="#ffffff"/>']
    xticks, yticks = nice_ticks(*axes.xlim), nice_ticks(*axes.ylim)
    grid = []
    for value in xticks:
        x = float(axes.px(value))
        grid.append(f"M{x:.2f} {TOP}V{BOTTOM}")
        parts.append(_text(x, BOTTOM + 16, tick_label(value, xticks), 10))
    for value in yticks:
        y = float(axes.py(value))
        grid.append(f"M{LEFT} {y:.2f}H{RIGHT}")
        parts.append(_text(LEFT - 6, y + 3.5, tick_label(value, yticks), 10, "end"))
    ticks = "".join(f"M{float(axes.px(v)):.2f} {BOTTOM}v4" for v in xticks) + "".join(
        f"M{LEFT} {float(axes.py(v)):.2f}h-4" for v in yticks)
    parts.append(f'<path d="{"".join(grid)}" stroke="#b0b0b0" stroke-opacity="0.5" stroke-width="0.8" fill="none"/>')
    parts.append(f'<path d="{ticks}" stroke="#000000" stroke-width="0.8" fill="none"/>')
    parts.append(_text((LEFT + RIGHT) / 2, TOP - 10, title, 13))
    parts.append(_text((LEFT + RIGHT) / 2, BOTTOM + 34, xlabel, 11))
    ymid = (TOP + BOTTOM) / 2
    parts.append(_text(18, ymid, ylabel, 11, extra=f' transform="rotate(-90 18 {ymid:.1f})"'))
    return parts


def _legend(axes: Axes, entries: list[tuple[str, dict]], occupied: list[tuple[np.ndarray, np.ndarray]]) -> list[str]:
    """A legend box in the corner of the plot area where the fewest data points lie."""
    if not entries:
        return []
    row, size = 14, 9
    width = 34 + max(len(label) for label, _ in entries) * 0.55 * size
    height = 6 + row * len(entries)
    xs = np.concatenate([axes.px(x) for x, _ in occupied] or [np.zeros(0)])
    ys = np.concatenate([axes.py(y) for _, y in occupied] or [np.zeros(0)])
    corners = [(RIGHT - 6 - width, TOP + 6), (LEFT + 6, TOP + 6), (RIGHT - 6 - width, BOTTOM - 6 - height),
               (LEFT + 6, BOTTOM - 6 - height)]

    def covered(corner):
        x, y = corner
        return int(np.sum((xs >= x) & (xs <= x + width) & (ys >= y) & (ys <= y + height)))

    x, y = min(corners, key=covered)  # the first (upper right) on a tie
    parts = [f'<rect x="{x:.1f}" y="{y:.1f}" width="{width:.1f}" height="{height:.1f}" fill="#ffffff" fill-opacity="0.8" '
             'stroke="#cccccc" stroke-width="0.8" rx="2"/>']
    for k, (label, style) in enumerate(entries):
        cy = y + 3 + row * (k + 0.5)
        if style.get("patch"):
            parts.append(f'<rect x="{x + 6:.1f}" y="{cy - 4:.1f}" width="20" height="8" fill="{_color(style)}" '
                         f'fill-opacity="{style["patch"]}"/>')
        dash = DASHES.get(style.get("linestyle", "-"), "")
        parts.append(f'<path d="M{x + 6:.1f} {cy:.1f}h20" stroke="{_color(style)}" stroke-width="1.5"'
                     f'{f" stroke-dasharray={chr(34)}{dash}{chr(34)}" if dash else ""}/>')
        if style.get("marker") == "o":
            parts.append(f'<circle cx="{x + 16:.1f}" cy="{cy:.1f}" r="2" fill="{_color(style)}"/>')
        parts.append(_text(x + 30, cy + 3, label, size, "start"))
    return parts


def _svg(parts: list[str]) -> str:
    return (f'<svg xmlns="http://www.w3.org/2000/svg" class="figure" viewBox="0 0 {WIDTH} {HEIGHT}" '
            f'font-family="system-ui, sans-serif">' + "".join(parts) + "</svg>")


def _figure(title, xlabel, ylabel, xlim, ylim, draw, legend, occupied) -> str:
    """The figure's SVG: ``draw(axes)`` adds the data, ``legend`` [(label, style)] (none if empty)."""
    axes = Axes(xlim, ylim)
    draw(axes)
    return _svg(_frame(axes, title, xlabel, ylabel) + axes.parts
                + [f'<rect x="{LEFT}" y="{TOP}" width="{RIGHT - LEFT}" height="{BOTTOM - TOP}" fill="none" '
                   'stroke="#000000" stroke-width="0.8"/>']
                + _legend(axes, legend, occupied))


def _finite(value) -> bool:
    return value is not None and np.isfinite(value)


# --------------------------------------------------------------------------- the figures


def cycle_lines(percent: np.ndarray, lines: list[tuple[str, np.ndarray, dict]], title: str, ylabel: str,
                hline: tuple[float, str] | None = None) -> str:
    """Curves over the gait cycle: ``lines`` (label, values, matplotlib-style keywords), x 0–100 %."""
    marks = [np.array([hline[0]])] if hline is not None and _finite(hline[0]) else []
    ylim = data_range([values for _, values, _ in lines] + marks)
    legend = [(label, style) for label, _, style in lines]
    if hline is not None:
        legend.append((hline[1], {"color": COLORS["grey"], "linestyle": ":"}))

    def draw(axes):
        for _, values, style in lines:
            axes.line(percent, values, style)
        if marks:
            axes.hline(hline[0], COLORS["grey"], ":")

    return _figure(title, "gait cycle [%]", ylabel, (0.0, 100.0), ylim, draw,
                   legend if len(legend) > 1 else [], [(percent, values) for _, values, _ in lines])


def xy_lines(lines: list[tuple[str, np.ndarray, np.ndarray, dict]], title: str, xlabel: str, ylabel: str,
             vline: tuple[float, str] | None = None, hline: tuple[float, str] | None = None) -> str:
    """Curves y(x) with markers: ``lines`` (label, x, y, matplotlib-style keywords)."""
    styles = [{"marker": "o", "markersize": 3, **style} for _, _, _, style in lines]
    vmark = vline is not None and _finite(vline[0])
    hmark = hline is not None and _finite(hline[0])
    xlim = data_range([x for _, x, _, _ in lines] + ([np.array([vline[0]])] if vmark else []))
    ylim = data_range([y for _, _, y, _ in lines] + ([np.array([hline[0]])] if hmark else []))
    legend = [(label, style) for (label, _, _, _), style in zip(lines, styles)]
    legend += [(vline[1], {"color": COLORS["grey"], "linestyle": "--"})] if vmark else []
    legend += [(hline[1], {"color": COLORS["grey"], "linestyle": ":"})] if hmark else []

    def draw(axes):
        for (_, x, y, _), style in zip(lines, styles):
            axes.line(x, y, style)
        if vmark:
            axes.vline(vline[0], COLORS["grey"], "--")
        if hmark:
            axes.hline(hline[0], COLORS["grey"], ":")

    return _figure(title, xlabel, ylabel, xlim, ylim, draw, legend, [(x, y) for _, x, y, _ in lines])


def mean_sd(percent: np.ndarray, groups: list[tuple[str, np.ndarray, str]], title: str, ylabel: str) -> str:
    """Mean ± SD over trials: ``groups`` (label, values (trials, points), colour); the count in the legend."""
    curves = []
    for label, values, color in groups:
        values = np.atleast_2d(np.asarray(values, dtype=float))
        counted = np.sum(np.isfinite(values), axis=0)
        with np.errstate(invalid="ignore"):
            mean = np.nanmean(np.where(counted > 0, values, 0.0), axis=0)
            sd = np.nanstd(np.where(counted > 0, values, 0.0), axis=0)
        mean[counted == 0] = np.nan
        sd[counted == 0] = np.nan
        curves.append((f"{label} (mean ± SD, n = {values.shape[0]})", mean, sd, color))
    ylim = data_range([m - s for _, m, s, _ in curves] + [m + s for _, m, s, _ in curves])

    def draw(axes):
        for _, mean, sd, color in curves:
            axes.band(percent, mean - sd, mean + sd, color)
            axes.line(percent, mean, {"color": color})

    legend = [(label, {"color": color, "patch": 0.2}) for label, _, _, color in curves]
    return _figure(title, "gait cycle [%]", ylabel, (0.0, 100.0), ylim, draw, legend,
                   [(percent, m + s) for _, m, s, _ in curves] + [(percent, m - s) for _, m, s, _ in curves])


def distribution(values: np.ndarray, title: str, xlabel: str, color: str) -> str:
    """Histogram of the finite ``values`` with each trial as a tick under it; the count in the title."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    counts, edges = (np.histogram(values, bins=min(20, max(3, len(values)))) if len(values)
                     else (np.zeros(0), np.array([0.0, 1.0])))
    xlim = data_range([edges])
    ylim = (-0.05 * max(1, counts.max(initial=0)), 1.05 * max(1, counts.max(initial=0)))

    def draw(axes):
        for count, a, b in zip(counts, edges[:-1], edges[1:]):
            if count:
                x0, x1, top, bottom = float(axes.px(a)), float(axes.px(b)), float(axes.py(count)), float(axes.py(0))
                axes.parts.append(f'<rect x="{x0:.2f}" y="{top:.2f}" width="{x1 - x0:.2f}" height="{bottom - top:.2f}" '
                                  f'fill="{color}" fill-opacity="0.7"/>')
        zero = float(axes.py(0))
        marks = "".join(f"M{float(x):.2f} {zero - 6:.2f}v12" for x in axes.px(values))
        if marks:
            axes.parts.append(f'<path d="{marks}" stroke="#000000" stroke-width="1" fill="none"/>')

    return _figure(f"{title} (n = {len(values)})", xlabel, "trials", xlim, ylim, draw, [], [])
