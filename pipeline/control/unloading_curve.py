"""Unloading per N·m: the medial unloading and lateral overload the brace achieves at each saturation level.

For each level of the sweep's curve the closed loop's angle over the last simulated cycle
gives the separation actually achieved, s(t) = θ_n(t) − θ(t) (rad); put on the trial's frames
(periodic, linear), the unloading stage's own physics (:func:`pipeline.load_shift.altered_loads`,
same ``total_load``) turns it into MCF', LCF' (N). The medial unloading and lateral overload
are read at the two MCF peaks, as in Table 1. A saturated brace falls short of θ_des and the
loads follow: the curve rises from 0 (no brace) to the tracked correction's unloading once
T_max reaches the required torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.load_shift import altered_loads
from pipeline.params import quantity
from pipeline.units import STANDARD_GRAVITY

PAPER_SATURATION_NM = 27.6  # paper sec. 3: the smallest saturation torque with acceptable tracking


@dataclass
class UnloadingCurve:
    """Closed-loop unloading against the brace's saturation torque, for the tracked correction (SI, BW = body weight)."""

    t_max_nm: np.ndarray = quantity("N·m", "saturation levels")
    max_abs_error_rad: np.ndarray = quantity("rad", "max |e| per level")
    separation_at_peaks_rad: np.ndarray = quantity("rad", "achieved separation at the (first, second) MCF peak, per level")
    medial_unloading_n: np.ndarray = quantity("N", "MCF − MCF' at the (first, second) MCF peak, per level")
    lateral_overloading_n: np.ndarray = quantity("N", "LCF' − LCF at the (first, second) MCF peak, per level")
    medial_unloading_bw: np.ndarray = quantity("BW", "at the second MCF peak (Table 1), per level")
    lateral_overloading_bw: np.ndarray = quantity("BW", "at the second MCF peak, per level")
    peak_mcf_n: np.ndarray = quantity("N", "peak MCF' over the trial, per level")
    target_medial_unloading_n: np.ndarray = quantity("N", "unloading at the (first, second) peak if θ_des (the smoothed correction) were tracked exactly")
    quasi_static_medial_unloading_n: np.ndarray = quantity("N", "the unloading stage's value of the tracked correction (unsmoothed θ_s)")
    required_t_max_nm: float = quantity("N·m", "required brace torque of the tracked correction")
    half_required_medial_unloading_bw: float = quantity("BW", "medial unloading at half the required torque (interpolated)")
    paper_t_max_nm: float = quantity("N·m", "the paper's saturation, 27.6 N·m")
    paper_t_max_medial_unloading_bw: float = quantity("BW", "medial unloading the paper's 27.6 N·m delivers here")
    paper_t_max_lateral_overloading_bw: float = quantity("BW", "lateral overload at 27.6 N·m")
    body_weight_n: float = quantity("N", "body weight")

    def at(self, t_max: float, values) -> float:
        """``values`` (per level) at saturation ``t_max`` N·m, linear between levels, held beyond the last."""
        return float(np.interp(t_max, self.t_max_nm, np.asarray(values, dtype=float)))

    def table(self) -> str:
        """The curve as text: T_max, medial unloading and lateral overload at the second peak (BW)."""
        lines = ["T_max [N·m]  max|e| [deg]  medial unloading [BW]  lateral overload [BW]"]
        for t, e, mu, lo in zip(self.t_max_nm, self.max_abs_error_rad, self.medial_unloading_bw, self.lateral_overloading_bw):
            lines.append(f"{t:11.2f}  {np.degrees(e):12.3f}  {mu:21.3f}  {lo:21.3f}")
        lines.append(
            f"required {self.required_t_max_nm:.2f} N·m → {self.at(self.required_t_max_nm, self.medial_unloading_bw):.3f} BW; "
            f"half of it → {self.half_required_medial_unloading_bw:.3f} BW; the paper's {self.paper_t_max_nm:g} N·m → "
            f"{self.paper_t_max_medial_unloading_bw:.3f} BW medial unloading, {self.paper_t_max_lateral_overloading_bw:.3f} BW lateral overload"
        )
        return "\n".join(lines)


def achieved_separation_on_frames(sweep, frame_time, theta=None) -> np.ndarray:
    """Achieved separation θ_n − θ (rad) of every curve level on the trial's frames: (levels, frames).

    ``theta`` (levels, samples) over the last cycle; default the sweep's closed-loop angles.
    """
    t = sweep.curve_time - sweep.curve_time[0]
    phase = np.mod(np.asarray(frame_time, dtype=float) - sweep.curve_time[0], sweep.period_s)
    s = sweep.curve_theta_natural[None, :] - (sweep.curve_theta if theta is None else np.atleast_2d(theta))
    t_closed = np.append(t, sweep.period_s)  # the cycle wraps: close it with its first sample
    s_closed = np.concatenate([s, s[:, :1]], axis=1)
    return np.stack([np.interp(phase, t_closed, row) for row in s_closed])


def unloading_curve(sweep, contact, unloading) -> UnloadingCurve:
    """The closed-loop unloading curve of ``sweep`` (its tracked correction) on the contact stage's frames."""
    bw = unloading.body_mass * STANDARD_GRAVITY
    i = np.array(unloading.peaks)
    separations = achieved_separation_on_frames(sweep, contact.time)
    medial, lateral, peak_mcf = [], [], []
    for s in separations:
        out = altered_loads(contact, s, unloading.config.total_load)
        medial.append(contact.MCF[i] - out["MCF"][i])
        lateral.append(out["LCF"][i] - contact.LCF[i])
        peak_mcf.append(float(np.max(out["MCF"])))
    medial, lateral = np.array(medial), np.array(lateral)
    case = unloading.chosen or unloading.medial_minimum
    desired = altered_loads(contact, achieved_separation_on_frames(sweep, contact.time, sweep.curve_theta_des)[0],
                            unloading.config.total_load)
    levels = np.asarray(sweep.curve_t_max_nm, dtype=float)
    required = float(sweep.smallest_t_max_nm)
    curve = UnloadingCurve(
        t_max_nm=levels, max_abs_error_rad=np.asarray(sweep.curve_max_abs_error_rad, dtype=float),
        separation_at_peaks_rad=separations[:, i], medial_unloading_n=medial, lateral_overloading_n=lateral,
        medial_unloading_bw=medial[:, 1] / bw, lateral_overloading_bw=lateral[:, 1] / bw, peak_mcf_n=np.array(peak_mcf),
        target_medial_unloading_n=contact.MCF[i] - desired["MCF"][i],
        quasi_static_medial_unloading_n=np.asarray(case.medial_unloading, dtype=float), required_t_max_nm=required,
        half_required_medial_unloading_bw=float("nan"), paper_t_max_nm=PAPER_SATURATION_NM,
        paper_t_max_medial_unloading_bw=float("nan"), paper_t_max_lateral_overloading_bw=float("nan"), body_weight_n=bw,
    )
    if np.isfinite(required):
        curve.half_required_medial_unloading_bw = curve.at(0.5 * required, curve.medial_unloading_bw)
    curve.paper_t_max_medial_unloading_bw = curve.at(PAPER_SATURATION_NM, curve.medial_unloading_bw)
    curve.paper_t_max_lateral_overloading_bw = curve.at(PAPER_SATURATION_NM, curve.lateral_overloading_bw)
    return curve
