"""One trial's row of the cohort summary, made from its stage outputs (plain data to plain data).

Peaks in N and body weights over the braced gait cycle, the correction in degrees, the required
brace torque, lift-off fractions over stance, where the compressive force came from.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import h5py
import numpy as np

from pipeline.units import STANDARD_GRAVITY

if TYPE_CHECKING:
    from pipeline.job import TrialOutputs, TrialSpec


@dataclasses.dataclass
class TrialSummary:
    """One row of the cohort summary (forces in N and body weights, angles in degrees)."""

    subject: str
    trial: str
    status: str  # "done", "skipped" or "failed"
    error: str = ""  # why a trial failed (empty for a done one)
    note: str = ""  # what a done trial's reader must know: no correction meets both limits
    result_file: str = ""
    mass_kg: float = float("nan")
    peak_mcf_n: float = float("nan")
    peak_lcf_n: float = float("nan")
    peak_mcf_after_n: float = float("nan")
    peak_lcf_after_n: float = float("nan")
    peak_mcf_bw: float = float("nan")
    peak_lcf_bw: float = float("nan")
    peak_mcf_after_bw: float = float("nan")
    peak_lcf_after_bw: float = float("nan")
    correction_deg: float = float("nan")
    required_torque_nm: float = float("nan")
    elapsed_s: float = float("nan")
    gait_cycle_source: str = ""  # how the gait cycle was found (pipeline.gait_events.CYCLE_SOURCES)
    gait_cycle_stride: str = ""  # "k of n": which of the trial's measured strides is the cycle ("" for an estimated one)
    cycle_start_s: float = float("nan")  # the braced foot's gait cycle: its heel strike, s (trial clock)
    cycle_end_s: float = float("nan")  # ... and the next heel strike (measured or estimated), s
    peak_tissue_moment_nm: float = float("nan")  # frontal moment the collateral soft tissue carries at lift-off, in stance
    lift_off_fraction: float = float("nan")  # stance frames (braced foot loaded) with one condyle lifted off
    lateral_lift_off_fraction: float = float("nan")  # stance frames with the lateral condyle lifted off
    medial_lift_off_fraction: float = float("nan")  # stance frames with the medial condyle lifted off
    axial_source: str = ""  # where F_axial came from: "joint_reaction" (the trial's file) or "estimate" (IK + GRF)
    peak_total_bw: float = float("nan")  # unbraced peak compressive force F_axial
    peak_estimate_bw: float = float("nan")  # the IK + GRF estimate's peak, also when F_axial is a JointReaction's
    # unbraced first and second peak of stance (BW) and where each falls (% of the gait cycle), per
    # compartment and total (pipeline.cycle_peaks; NaN where the cycle's curves have no such half)
    mcf_peak1_bw: float = float("nan")
    mcf_peak1_pct: float = float("nan")
    mcf_peak2_bw: float = float("nan")
    mcf_peak2_pct: float = float("nan")
    lcf_peak1_bw: float = float("nan")
    lcf_peak1_pct: float = float("nan")
    lcf_peak2_bw: float = float("nan")
    lcf_peak2_pct: float = float("nan")
    total_peak1_bw: float = float("nan")
    total_peak1_pct: float = float("nan")
    total_peak2_bw: float = float("nan")
    total_peak2_pct: float = float("nan")

    @classmethod
    def failure(cls, spec: TrialSpec, message: str) -> "TrialSummary":
        return cls(subject=spec.subject, trial=spec.trial, status="failed", error=message,
                   mass_kg=spec.mass if spec.mass is not None else float("nan"))

    @classmethod
    def from_results(cls, spec: TrialSpec, path: Path) -> "TrialSummary":
        """The summary stored in an existing results file (for resumed batches)."""
        with h5py.File(path, "r") as h5:
            stored = dict(h5["summary"].attrs) if "summary" in h5 else {}
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in stored.items() if k in known}
        values.update(subject=spec.subject, trial=spec.trial, status="done", result_file=str(path))
        return cls(**values)


def summarise(spec: TrialSpec, outputs: TrialOutputs, path: Path, elapsed_s: float) -> TrialSummary:
    """The cohort-summary row of one computed trial. Peaks are over the braced gait cycle's frames
    (all frames when fewer than two fall in it): a stance of another stride in the trial is not
    this knee's cycle; lift-off and tissue moment over the cycle's stance frames."""
    from pipeline.gait_events import frames_in

    contact, unloading = outputs.stages["contact"], outputs.stages["unloading"]
    sweep = outputs.stages["control_sweep"]
    case = unloading.chosen or unloading.medial_minimum
    body_weight = spec.mass * STANDARD_GRAVITY
    events = outputs.stages["ingest"].events
    cycle = frames_in(contact.time, (events.cycle_start, events.cycle_end))
    stance = _stance_frames(contact, outputs.stages["ingest"], spec.side) & cycle

    def peak(values) -> float:
        return float(np.max(np.asarray(values)[cycle]))

    return TrialSummary(
        subject=spec.subject,
        trial=spec.trial,
        status="done",
        note=_summary_note(spec, outputs),
        result_file=str(path),
        mass_kg=spec.mass,
        peak_mcf_n=peak(contact.MCF),
        peak_lcf_n=peak(contact.LCF),
        peak_mcf_after_n=peak(case.MCF),
        peak_lcf_after_n=peak(case.LCF),
        peak_mcf_bw=peak(contact.MCF) / body_weight,
        peak_lcf_bw=peak(contact.LCF) / body_weight,
        peak_mcf_after_bw=peak(case.MCF) / body_weight,
        peak_lcf_after_bw=peak(case.LCF) / body_weight,
        correction_deg=case.peak_separation_deg,
        required_torque_nm=float(sweep.smallest_t_max_nm),
        elapsed_s=elapsed_s,
        gait_cycle_source=events.cycle_source,
        gait_cycle_stride="{} of {}".format(*events.stride_number) if events.stride_number else "",
        cycle_start_s=float(events.cycle_start),
        cycle_end_s=float(events.cycle_end),
        peak_tissue_moment_nm=_zero_below(float(np.max(np.abs(contact.tissue_moment[stance]), initial=0.0)), 1e-9),
        lift_off_fraction=float(np.mean((contact.lift_off_lateral | contact.lift_off_medial)[stance])) if stance.any() else 0.0,
        lateral_lift_off_fraction=float(np.mean(contact.lift_off_lateral[stance])) if stance.any() else 0.0,
        medial_lift_off_fraction=float(np.mean(contact.lift_off_medial[stance])) if stance.any() else 0.0,
        axial_source="joint_reaction" if contact.sources.get("F_axial", "").startswith("OpenSim JointReaction") else "estimate",
        peak_total_bw=peak(contact.F_axial) / body_weight,
        peak_estimate_bw=_peak_estimate_bw(contact, body_weight, cycle),
        **_cycle_peaks(contact, events, body_weight),
    )


def _zero_below(value: float, tolerance: float) -> float:
    """``value``, or 0 when its magnitude is rounding noise below ``tolerance`` (e.g. 2e-14 N·m)."""
    return 0.0 if abs(value) < tolerance else value


def _cycle_peaks(contact, events, body_weight: float) -> dict[str, float]:
    """The first and second peaks of stance of the unbraced MCF, LCF and total force, on the
    contact stage's frames in the gait cycle (BW, % of the cycle)."""
    from pipeline.cycle_peaks import COMPARTMENTS, cycle_peaks, frames_on_cycle, stance_percent
    from pipeline.gait_events import stance_window

    start, end = float(events.cycle_start), float(events.cycle_end)
    inside, percent = frames_on_cycle(contact.time, start, end)
    data = {"percent": percent, **{key: np.asarray(getattr(contact, key))[inside] for _, key in COMPARTMENTS}}
    return cycle_peaks(data, stance_percent(start, end, stance_window(events)[1]), body_weight)


def _summary_note(spec: TrialSpec, outputs: TrialOutputs) -> str:
    """What a reader of the cohort summary must know: why no correction meets both limits, a body
    weight taken from the model's mass, and a JointReaction file given but set aside (the warning
    that said why)."""
    notes = [] if outputs.stages["unloading"].chosen is not None else [outputs.stages["unloading"].message]
    lines = outputs.provenance.get("warnings", "").splitlines()
    notes += [line for line in lines if line.startswith("no subject mass given")]
    if spec.joint_reaction is not None and not outputs.stages["contact"].sources.get("F_axial", "").startswith("OpenSim"):
        said = [line for line in lines if "set aside" in line] or [line for line in lines if "JointReaction" in line]
        notes.append(said[0] if said else "the JointReaction file was not used (axial_source = 'estimate')")
    elif spec.joint_reaction is not None:
        notes += _spliced_note(outputs)
        notes += [line for line in lines if "follows the IK + GRF estimate's course loosely" in line][:1]
    return "; ".join(notes)


def _spliced_note(outputs: TrialOutputs) -> list[str]:
    """The note of a JointReaction file that leaves part of the gait cycle (its swing) to the estimate."""
    table, events = getattr(outputs.stages["ingest"], "joint_reaction", None), outputs.stages["ingest"].events
    if table is None or len(table.time) < 2 or events is None:
        return []
    first, last = float(table.time[0]), float(table.time[-1])
    step = float(np.median(np.diff(table.time)))
    if first <= events.cycle_start + step and last >= events.cycle_end - step:
        return []
    return [f"F_axial from the JointReaction file over {max(first, events.cycle_start):.3f}-{min(last, events.cycle_end):.3f} s "
            f"of the gait cycle {events.cycle_start:.3f}-{events.cycle_end:.3f} s, the IK + GRF estimate outside it"]


def _stance_frames(contact, trial, side: str, threshold_n: float = 20.0) -> np.ndarray:
    """The loaded stance frames: the braced foot's vertical GRF above ``threshold_n`` (N) and the
    knee compressed; the loaded frames when the trial has no GRF on that foot. Swing is left out:
    a few hundred newtons of hamstring pull against an inertial moment lift a condyle there
    without meaning anything for the brace."""
    from pipeline.gait_events import vertical_grf

    mask = contact.F_axial > 0
    grf = vertical_grf(getattr(trial, "external_loads", None) or [], side)
    if grf is not None:
        mask &= np.interp(contact.time, grf[0], grf[1]) > threshold_n
    return mask


def _peak_estimate_bw(contact, body_weight: float, frames=slice(None)) -> float:
    """The IK + GRF muscle-group estimate's peak over ``frames``, BW: F_axial itself when it is the
    estimate, the stored F_estimate beside a JointReaction force, NaN without one (the single-muscle estimate)."""
    if contact.sources.get("F_axial", "").startswith("muscle-group estimate"):
        return float(np.max(contact.F_axial[frames]) / body_weight)
    return float(np.max(contact.F_estimate[frames]) / body_weight) if contact.F_estimate is not None else float("nan")
