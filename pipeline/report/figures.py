"""Inline SVG figures for the report pages (matplotlib, no pyplot, text kept as text).

Every figure has a title, axis labels with units and a legend where it has more than one
line; :func:`svg` returns the ``<svg>`` element to put straight into a page.
"""

from __future__ import annotations

import io
import re

import numpy as np

FIGSIZE = (6.4, 3.4)  # inches: two per row on a wide screen, one on a narrow one
COLORS = {"medial": "#e8590c", "lateral": "#1c7ed6", "brace": "#ae3ec9", "other": "#2f9e44", "grey": "#868e96"}


def new_figure(title: str, xlabel: str, ylabel: str, figsize=FIGSIZE):
    """(figure, axes) with the title and both axis labels set."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    fig.subplots_adjust(left=0.12, right=0.98, bottom=0.15, top=0.9)  # fixed: a layout engine costs 2x
    ax = fig.add_subplot()
    ax.set_title(title, fontsize=11)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return fig, ax


def svg(fig) -> str:
    """The figure as an inline ``<svg>`` element (no XML prolog, text as ``<text>``)."""
    import matplotlib

    buffer = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "unloader"}):
        fig.savefig(buffer, format="svg")
    text = buffer.getvalue()
    text = text[text.index("<svg"):]
    return re.sub(r'<svg ([^>]*?)width="[^"]*" height="[^"]*"', r'<svg \1class="figure"', text, count=1)


def cycle_lines(percent: np.ndarray, lines: list[tuple[str, np.ndarray, dict]], title: str, ylabel: str,
                hline: tuple[float, str] | None = None) -> str:
    """Curves over the gait cycle: ``lines`` (label, values, matplotlib style), x in percent."""
    fig, ax = new_figure(title, "gait cycle [%]", ylabel)
    for label, values, style in lines:
        ax.plot(percent, values, label=label, **style)
    if hline is not None:
        ax.axhline(hline[0], color=COLORS["grey"], linestyle=":", label=hline[1])
    ax.set_xlim(0, 100)
    if len(lines) > 1 or hline is not None:
        ax.legend(fontsize=8)
    return svg(fig)


def xy_lines(lines: list[tuple[str, np.ndarray, np.ndarray, dict]], title: str, xlabel: str, ylabel: str,
             vline: tuple[float, str] | None = None, hline: tuple[float, str] | None = None) -> str:
    """Curves y(x): ``lines`` (label, x, y, style)."""
    fig, ax = new_figure(title, xlabel, ylabel)
    for label, x, y, style in lines:
        ax.plot(x, y, label=label, **{"marker": "o", "markersize": 3, **style})
    if vline is not None and np.isfinite(vline[0]):
        ax.axvline(vline[0], color=COLORS["grey"], linestyle="--", label=vline[1])
    if hline is not None:
        ax.axhline(hline[0], color=COLORS["grey"], linestyle=":", label=hline[1])
    ax.legend(fontsize=8)
    return svg(fig)


def mean_sd(percent: np.ndarray, groups: list[tuple[str, np.ndarray, str]], title: str, ylabel: str) -> str:
    """Mean ± SD over trials: ``groups`` (label, values (trials, points), colour); the count in the legend."""
    fig, ax = new_figure(title, "gait cycle [%]", ylabel)
    for label, values, color in groups:
        values = np.atleast_2d(values)
        counted = np.sum(np.isfinite(values), axis=0)
        with np.errstate(invalid="ignore"):
            mean = np.nanmean(np.where(counted > 0, values, 0.0), axis=0)
            sd = np.nanstd(np.where(counted > 0, values, 0.0), axis=0)
        mean[counted == 0] = np.nan
        sd[counted == 0] = np.nan
        ax.plot(percent, mean, color=color, label=f"{label} (mean ± SD, n = {values.shape[0]})")
        ax.fill_between(percent, mean - sd, mean + sd, color=color, alpha=0.2, linewidth=0)
    ax.set_xlim(0, 100)
    ax.legend(fontsize=8)
    return svg(fig)


def distribution(values: np.ndarray, title: str, xlabel: str, color: str) -> str:
    """Histogram of the finite ``values`` with each trial as a tick under it; the count in the title."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    fig, ax = new_figure(f"{title} (n = {len(values)})", xlabel, "trials")
    if len(values):
        ax.hist(values, bins=min(20, max(3, len(values))), color=color, alpha=0.7)
        ax.plot(values, np.zeros_like(values), "|", color="black", markersize=12)
    return svg(fig)
