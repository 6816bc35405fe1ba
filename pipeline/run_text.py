"""The text ``unloader run`` prints for one trial: the before/after table, peaks, torque, sources."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pipeline.units import STANDARD_GRAVITY

if TYPE_CHECKING:
    from pipeline.job import TrialSpec
    from pipeline.trial_summary import TrialSummary


def _unloading_text(bw: float) -> str:
    """Medial unloading (BW) in words: a negative value is more medial load, not unloading."""
    if round(bw, 2) < 0:
        return f"no medial unloading ({-bw:.2f} BW more medial load than unbraced)"
    return f"{_no_negative_zero(bw, 2):.2f} BW of medial unloading"


def paper_torque_line(curve) -> str:
    """What the paper's saturation and half the required torque deliver. Below ~25 N·m the closed
    loop can leave more medial load than the unbraced knee (a saturated brace rings on the contact
    stiffness), which is said as such rather than as a negative unloading."""
    paper, half = curve.paper_t_max_medial_unloading_bw, curve.half_required_medial_unloading_bw
    line = (f"the paper's {curve.paper_t_max_nm:g} N·m delivers {_unloading_text(paper)} here "
            f"(half the required torque: {_unloading_text(half)})")
    if min(round(paper, 2), round(half, 2)) < 0:
        line += "; below ~25 N·m a saturated brace rings on the knee's contact stiffness"
    return line


def _stance_peaks_line(row: TrialSummary) -> str:
    """The unbraced 1st and 2nd peaks of stance with their place in the gait cycle."""
    def one(name, k):
        value, pct = getattr(row, f"{name}_{k}_bw"), getattr(row, f"{name}_{k}_pct")
        return f"{value:.2f} BW at {pct:.0f} %" if np.isfinite(value) else "– (not in the data)"

    def pair(name):
        return " · ".join(one(name, k) for k in ("peak1", "peak2"))
    return f"1st · 2nd peak of stance, before (% of the gait cycle)   MCF {pair('mcf')};  LCF {pair('lcf')};  total {pair('total')}"


def summary_text(spec: TrialSpec, row: TrialSummary, table1: list[dict], sweep=None, curve=None) -> str:
    lines = [
        f"trial {spec.subject}/{spec.trial}  ({row.mass_kg:g} kg, BW = {row.mass_kg * STANDARD_GRAVITY:.1f} N)",
        "",
        "                      before        after",
        f"peak MCF        {row.peak_mcf_n:8.0f} N ({row.peak_mcf_bw:4.2f} BW)  {row.peak_mcf_after_n:8.0f} N ({row.peak_mcf_after_bw:4.2f} BW)",
        f"peak LCF        {row.peak_lcf_n:8.0f} N ({row.peak_lcf_bw:4.2f} BW)  {row.peak_lcf_after_n:8.0f} N ({row.peak_lcf_after_bw:4.2f} BW)",
        _stance_peaks_line(row),
        f"gait cycle   {row.cycle_start_s:.3f}-{row.cycle_end_s:.3f} s (stride {row.cycle_end_s - row.cycle_start_s:.3f} s, "
        f"from {f'the measured stride {row.gait_cycle_stride}' if row.gait_cycle_stride else row.gait_cycle_source})",
        f"correction (peak separation angle)   {row.correction_deg:.2f} deg",
        f"required brace torque (smallest T_max tracking the correction against the knee's contact moment)   "
        f"{row.required_torque_nm:.1f} N·m",
        f"condylar lift-off   lateral {100 * row.lateral_lift_off_fraction:.0f} %, medial {100 * row.medial_lift_off_fraction:.0f} % "
        f"of the loaded stance frames (braced foot's GRF > 20 N); soft tissue carries up to "
        f"{row.peak_tissue_moment_nm:.1f} N·m of the frontal moment at lift-off",
        _axial_source_line(row),
    ]
    if sweep is not None and curve is not None:
        lines += [
            "  (closed loop, knee-coupled plant; per correction: "
            + ", ".join(f"{n} {t:.1f} N·m" if np.isfinite(t) else f"{n} not reached (past the hinge stops or beyond the sweep)"
                       for n, t in zip(sweep.case_names, sweep.case_required_t_max_nm)) + ")",
            paper_torque_line(curve),
        ]
    if row.note or row.error:
        lines += ["", f"note: {row.note or row.error}"]
    lines += ["", "case        sep [deg]  medial unloading [BW]  lateral overloading [BW]  contact-moment change [N·m/kg]  meets limits"]
    for r in table1:
        cells = [_no_negative_zero(r[k], 2) for k in ("peak_separation_deg", "medial_unloading_bw", "lateral_overloading_bw",
                                                        "abduction_torque_nm_per_kg")]
        lines.append(f"{r['case']:<10}  {cells[0]:9.2f}  {cells[1]:21.2f}  {cells[2]:24.2f}  {cells[3]:30.2f}  {r['meets_limits']}")
    return "\n".join(lines)


def _axial_source_line(row: TrialSummary) -> str:
    """Where the compressive force came from, and the other source's peak when there is one."""
    if row.axial_source == "joint_reaction":
        beside = (f" (the IK + GRF muscle-group estimate: {row.peak_estimate_bw:.2f} BW; [contact] axial_source = "
                  f"\"estimate\" uses it)" if np.isfinite(row.peak_estimate_bw) else "")
        return f"compressive force   from the JointReaction file: peak {row.peak_total_bw:.2f} BW{beside}"
    return f"compressive force   muscle-group estimate from IK + GRF: peak {row.peak_total_bw:.2f} BW"


def _no_negative_zero(value: float, decimals: int) -> float:
    """``value`` rounded, with −0.0 (a tiny negative number printed as "-0.00") as 0.0."""
    return round(float(value), decimals) + 0.0
