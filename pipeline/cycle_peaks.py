"""First and second peaks of the knee loads over the gait cycle, with where they fall.

What a biomechanist compares with instrumented implants first: the peak in the first half of
stance (loading response, ~15–25 % of the cycle) and in the second half (push-off, ~45–55 %),
in body weights, and at what percent of the gait cycle each falls. A peak is the highest
prominent local maximum of its half of stance (:func:`pipeline.load_shift.stance_peaks`, the
rule the unloading stage and ``unloader compare`` use), so a higher second peak does not hide
the first.

Plain data in, plain data out: the gait-cycle curves (% cycle, N) and the stance's end (% cycle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Curves of the gait cycle reported, as (name in the summary, key in gait_cycle/*).
COMPARTMENTS = (("mcf", "MCF"), ("lcf", "LCF"), ("total", "F_axial"))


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
    from pipeline.load_shift import stance_peaks

    percent, force = np.asarray(percent, dtype=float), np.asarray(force_n, dtype=float)
    finite = np.isfinite(percent) & np.isfinite(force)
    x, y = percent[finite], force[finite]
    if x.size < 3:
        nan = CyclePeak(float("nan"), float("nan"))
        return nan, nan
    peaks = stance_peaks(x, y, (0.0, float(toe_off_percent)))
    return tuple(CyclePeak(float(y[i]) / body_weight_n, float(x[i])) if i >= 0 else CyclePeak(float("nan"), float("nan"))
                 for i in peaks)


def cycle_peaks(curves: dict, toe_off_percent: float, body_weight_n: float) -> dict[str, float]:
    """``{mcf_peak1_bw, mcf_peak1_pct, mcf_peak2_bw, mcf_peak2_pct, lcf_..., total_...}`` of the
    unbraced medial, lateral and total contact forces from the gait-cycle curves
    (``curves["percent"]`` and the N curves named in :data:`COMPARTMENTS`); curves missing → no keys."""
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
