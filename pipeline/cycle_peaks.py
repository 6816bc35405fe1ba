"""First and second peaks of the knee loads over the gait cycle, with where they fall.

What a biomechanist compares with instrumented implants first: the peak in the first half of
stance (loading response, ~15–25 % of the cycle) and in the second half (push-off, ~45–55 %),
in body weights, and at what percent of the gait cycle each falls. A peak is the highest
prominent local maximum of its half of stance (:func:`pipeline.load_shift.stance_peaks`, the
rule the unloading stage and ``unloader compare`` use), so a higher second peak does not hide
the first.

A peak is read on the run's own frames (the same frames as the summary's ``peak_*``), and only
where the data show it: in a half of stance the data cover only in part (a record starting
after heel strike, or ending before toe off) only a prominent local maximum is a peak; else
NaN, not the edge value of a falling curve or the flank of the other peak.

Plain data in, plain data out: the curves (% of the cycle, N) and the stance's end (% cycle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Curves of the gait cycle reported, as (name in the summary, key in gait_cycle/*).
COMPARTMENTS = (("mcf", "MCF"), ("lcf", "LCF"), ("total", "F_axial"))
EDGE_PCT = 0.5  # data starting within this % of heel strike (ending within it of toe off) cover that half of stance


@dataclass(frozen=True)
class CyclePeak:
    """One peak: its value (BW) and where it falls (% of the gait cycle, heel strike = 0)."""

    value_bw: float
    percent: float


def stance_percent(cycle_start: float, cycle_end: float, toe_off: float) -> float:
    """Toe-off as % of the gait cycle (times in s).

    >>> round(stance_percent(1.0, 2.0, 1.62), 6)
    62.0
    """
    return 100.0 * (toe_off - cycle_start) / (cycle_end - cycle_start)


def first_and_second_peak(percent: np.ndarray, force_n: np.ndarray, toe_off_percent: float,
                          body_weight_n: float) -> tuple[CyclePeak, CyclePeak]:
    """The peaks of ``force_n`` (N, over ``percent`` of the cycle) in the first and second half of
    stance (0 to ``toe_off_percent``), in BW; NaN where a half has no finite sample.

    Example
    -------
    >>> pct = np.linspace(0, 100, 101)
    >>> f = 700 * (1.2 * np.exp(-((pct - 15) / 6) ** 2) + 1.0 * np.exp(-((pct - 48) / 7) ** 2))
    >>> [(round(p.value_bw, 2), p.percent) for p in first_and_second_peak(pct, f, 62.0, 700.0)]
    [(1.2, 15.0), (1.0, 48.0)]
    """
    from pipeline.load_shift import STANCE_PEAK_PROMINENCE, find_prominent_peaks, stance_peaks

    percent, force = np.asarray(percent, dtype=float), np.asarray(force_n, dtype=float)
    finite = np.isfinite(percent) & np.isfinite(force)
    x, y = percent[finite], force[finite]
    if x.size < 3:
        nan = CyclePeak(float("nan"), float("nan"))
        return nan, nan
    peaks = stance_peaks(x, y, (0.0, float(toe_off_percent)))
    maxima = set(find_prominent_peaks(y, STANCE_PEAK_PROMINENCE * (np.max(y) - np.min(y)))[0].tolist())
    covered = (x[0] <= EDGE_PCT, x[-1] >= toe_off_percent - EDGE_PCT)  # each half of stance, whole
    nan = CyclePeak(float("nan"), float("nan"))
    # in a half the data cover only in part, only a prominent maximum is a peak: the half's highest
    # sample may be the edge of a curve still falling (rising), or the flank of the other peak
    return tuple(CyclePeak(float(y[i]) / body_weight_n, float(x[i])) if i >= 0 and (whole or i in maxima) else nan
                 for i, whole in zip(peaks, covered))


def frames_on_cycle(time: np.ndarray, cycle_start: float, cycle_end: float) -> tuple[np.ndarray, np.ndarray]:
    """(mask of the frames inside the gait cycle, their % of the cycle) for frame times (s).

    >>> mask, pct = frames_on_cycle(np.array([0.5, 1.0, 1.5, 2.5]), 1.0, 2.0)
    >>> mask.tolist(), pct.tolist()
    ([False, True, True, False], [0.0, 50.0])
    """
    t = np.asarray(time, dtype=float)
    inside = (t >= cycle_start - 1e-9) & (t <= cycle_end + 1e-9)
    return inside, 100.0 * (t[inside] - cycle_start) / (cycle_end - cycle_start)


def cycle_peaks(curves: dict, toe_off_percent: float, body_weight_n: float) -> dict[str, float]:
    """``{mcf_peak1_bw, mcf_peak1_pct, mcf_peak2_bw, mcf_peak2_pct, lcf_..., total_...}`` of the
    unbraced medial, lateral and total contact forces from curves over the gait cycle
    (``curves["percent"]`` and the N curves named in :data:`COMPARTMENTS`, e.g. the frames of
    :func:`frames_on_cycle`); curves missing → no keys."""
    out: dict[str, float] = {}
    percent = curves.get("percent")
    if percent is None:
        return out
    for name, key in COMPARTMENTS:
        if curves.get(key) is None:
            continue
        first, second = first_and_second_peak(percent, curves[key], toe_off_percent, body_weight_n)
        for k, peak in (("peak1", first), ("peak2", second)):
            out[f"{name}_{k}_bw"] = peak.value_bw
            out[f"{name}_{k}_pct"] = peak.percent
    return out
