"""Unloading stage: separation angle, desired knee adduction angle, altered compartment loads.

Physics (paper Eq. 8 and Fig. 4, METHOD.md "Unloading"):

* A frontal rotation θ_s (rad, toward abduction) of the femur about the knee reference
  point opens the medial compartment by ``θ_s r_MA`` and closes the lateral one by
  ``θ_s r_LA`` (rigid rotation; the paper's ``δ_CM r_MA = δ_CL r_LA`` is a typo for
  ``δ_CM / r_MA = δ_CL / r_LA = θ_s``).
* Eq. 8: ``θ_des(t) = θ(t) − P_OA δ_H(t) / r_MA``; its correction ``P_OA δ_H / r_MA`` gives the
  time course of θ_s. The paper's cases scale that course to peaks of 0.4°, 1.7°, 2.2°.
* Total load. The paper takes the altered forces from the altered depths through the law,
  ``F(δ_M − θ_s r_MA)`` and ``F(δ_L + θ_s r_LA)``; then MCF + LCF no longer equals the axial
  force the limb transmits, which a brace that applies a frontal moment cannot remove. The
  default (``total_load = "conserved"``) therefore lets the femur settle axially by ``u``
  (same in both compartments) until ``MCF + LCF = F_axial``: the rotation shifts load from
  medial to lateral at constant total, as the paper's nearly equal medial unloading and
  lateral overloading (Table 1) imply. ``total_load = "law"`` is the paper's literal form.
* The brace's abduction torque is the change of the frontal moment the condyles carry,
  ``T = (MCF r_MA − LCF r_LA) − (MCF' r_MA − LCF' r_LA)`` (N·m), reported per kg body mass.
* A condyle in lift-off (zero force) starts the rotation from touching (δ = 0): the gap is
  unknown from forces alone, and zero is the conservative choice for the lateral overload.

SI inside (rad, m, N, N·m); degrees only in ``*_deg`` names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.contact import G, ContactResult
from pipeline.errors import UnloaderError
from pipeline.gait_events import frames_in
from pipeline.params import param, quantity

# The stage's physics, normative-curve reading and the controller's cycle live in their own
# modules; their public names stay importable from here (other stages and users import them).
from pipeline.load_shift import (  # noqa: F401
    UnloadingCase, altered_loads, contact_moment, desired_adduction, eq8_separation, evaluate_case, mcf_peaks,
    minimal_correction, scale_to_peak, separation_distances, settle,
)
from pipeline.normative_adduction import (  # noqa: F401
    adduction_angle_for_trial, load_normative_adduction, normative_adduction_angle, normative_curve_path,
)
from pipeline.control_cycle import desired_cycle, desired_cycles, on_cycle, periodic_lowpass  # noqa: F401


#: Table 1 of the paper and its text (METHOD.md, "Numbers the paper reports"); None = not reported.
#: Case I's separation is 0.4° in the text and Fig. 8, 0.43° in Table 1.
PAPER_TABLE1 = {
    "case1": {"peak_separation_deg": 0.4, "medial_unloading_bw": 0.8, "lateral_overloading_bw": 0.76, "abduction_torque_nm_per_kg": 0.25},
    "case2": {"peak_separation_deg": 1.7, "medial_unloading_bw": 1.18, "lateral_overloading_bw": 1.14, "abduction_torque_nm_per_kg": 0.36},
    "case3": {"peak_separation_deg": 2.2, "medial_unloading_bw": None, "lateral_overloading_bw": None, "abduction_torque_nm_per_kg": None},
}


@dataclass(frozen=True)
class UnloadingConfig:
    """Parameters of the unloading stage.

    Example
    -------
    >>> UnloadingConfig().case_peaks_deg
    (0.4, 1.7, 2.2)
    """

    case_peaks_deg: tuple = param((0.4, 1.7, 2.2), "deg", "peak separation angles of the paper's cases 1-3", "paper §3, Fig. 8")
    total_load: str = param(
        "conserved",
        "",
        "'conserved': the femur settles axially so MCF' + LCF' = F_axial; 'law': the paper's F(δ ± θ_s r)",
    )
    lateral_max_delta_m: float = param(
        1.0e-3,
        "m",
        "largest acceptable lateral penetration (half the healthy 2-mm lateral layer)",
        "design limit: about twice the in vivo gait strain of tibial cartilage (~10-25 %, Liu et al. 2010)",
    )
    lateral_max_force_bw: float = param(
        3.0,
        "BW",
        "largest acceptable lateral contact force",
        "design limit: the peak total tibiofemoral force of healthy walking, ~2.5-3 BW "
        "(instrumented implants, Kutzner et al. 2010), on one compartment",
    )
    peak_prominence: float = param(0.05, "", "MCF peaks: minimum prominence as a fraction of max MCF")
    search_max_deg: float = param(8.0, "deg", "largest peak separation the correction search tries")
    search_tol_deg: float = param(1e-3, "deg", "bisection tolerance of the correction search")
    desired_cutoff_hz: float = param(
        6.0, "Hz", "zero-phase low-pass of the separation angle over the cycle the controller tracks",
        "the paper asks for a continuous KAA change without shock (sec. 4); 6 Hz keeps gait's first "
        "~7 harmonics, like OpenSim's usual 6 Hz kinematics cutoff",
    )
    min_cycle_coverage_pct: float = param(
        50.0, "%", "least part of the braced foot's gait cycle the trial's loads must cover (a warning below 75 %)",
        "design choice: the controller repeats a whole cycle; its uncovered part gets no correction",
    )
    desired_taper_s: float = param(
        0.05, "s", "raised-cosine taper of the separation angle where the trial stops covering the cycle"
    )

    def __post_init__(self):
        if self.total_load not in ("conserved", "law"):
            raise UnloaderError(f"unloading.total_load must be 'conserved' or 'law', not {self.total_load!r}")
        peaks = self.case_peaks_deg
        if len(peaks) != 3 or not all(isinstance(p, (int, float)) and not isinstance(p, bool) for p in peaks):
            raise UnloaderError(f"unloading.case_peaks_deg must be three numbers (the paper's cases 1-3), not {list(peaks)!r}")
        if any(p < 0 for p in peaks):
            raise UnloaderError("unloading.case_peaks_deg must be >= 0")
        for name in ("lateral_max_delta_m", "lateral_max_force_bw", "search_max_deg", "search_tol_deg"):
            if not getattr(self, name) > 0:
                raise UnloaderError(f"unloading.{name} must be positive, not {getattr(self, name)}")
        if not (1e-6 <= self.search_tol_deg <= self.search_max_deg <= 90.0):  # bounds the bisection to < 30 steps
            raise UnloaderError("unloading.search_tol_deg must be >= 1e-6 deg and <= search_max_deg <= 90 deg")



# --------------------------------------------------------------------------- stage


@dataclass
class UnloadingResult:
    """Unloading-stage output: the unbraced case, the paper's cases, Eq. 8's own, and the chosen one."""

    time: np.ndarray = quantity("s", "time stamps")
    adduction_angle: np.ndarray = quantity("rad", "measured or normative")
    profile: np.ndarray = quantity("rad", "Eq. 8 correction P_OA δ_H / r_MA")
    peaks: tuple[int, int] = quantity("", "frame indices of the first and second MCF peaks")
    cases: dict[str, UnloadingCase] = quantity("", "unbraced, case1..case3, eq8")
    chosen: UnloadingCase | None = quantity("", "smallest correction meeting both limits, None if there is none")
    medial_minimum: UnloadingCase = quantity("", "smallest correction meeting the medial limit (even if lateral fails)")
    message: str = quantity("", "how the correction was chosen, or why none meets both limits")
    body_mass: float = quantity("kg", "subject mass")
    config: UnloadingConfig = field(default_factory=UnloadingConfig)
    adduction_source: str = "given"  # "measured knee_add_r", "normative (...)", ...

    @property
    def theta_des(self) -> np.ndarray:
        """Desired adduction angle, rad: the chosen case, else the medial minimum (see ``message``)."""
        return (self.chosen or self.medial_minimum).theta_des


def unloading_stage(
    contact: ContactResult,
    adduction_angle,
    cfg: UnloadingConfig | None = None,
    *,
    body_mass: float,
    adduction_source: str = "given",
    stance: tuple[float, float] | None = None,
    cycle: tuple[float, float] | None = None,
) -> UnloadingResult:
    """Unloading stage: the paper's cases, Eq. 8's correction and the smallest acceptable one.

    ``adduction_angle`` rad on ``contact.time`` (measured ``knee_add_r`` or the normative
    curve, :func:`adduction_angle_for_trial`, whose source string goes to ``adduction_source``);
    ``body_mass`` kg. ``chosen`` is None when no correction meets both the medial and the
    lateral limits; ``message`` says why, and ``theta_des`` then follows the medial minimum.
    ``stance`` (s, from-to; :func:`pipeline.gait_events.stance_window`): the braced stance the
    first and second MCF peaks are looked for in. ``cycle`` (s, from-to): the braced gait cycle,
    the frames the cases' peak separation and the limits are judged on (the controller tracks
    that cycle; another stride's stance in the trial is not this correction's); all frames
    without it or when fewer than two fall in it.

    Example
    -------
    >>> from pipeline.contact import contact_stage
    >>> t = np.linspace(0, 1, 101); F = 1800 * np.sin(np.pi * t) ** 2 + 50
    >>> res = unloading_stage(contact_stage(t, F, 0.012 * F), np.zeros(101), body_mass=70.0)
    >>> sorted(res.cases), res.chosen is not None
    (['case1', 'case2', 'case3', 'eq8', 'unbraced'], True)
    """
    cfg = cfg or UnloadingConfig()
    if not body_mass > 0:
        raise UnloaderError(f"body mass must be positive, not {body_mass}")
    theta = np.asarray(adduction_angle, dtype=float)
    if theta.shape != contact.time.shape:
        raise UnloaderError(f"adduction angle {theta.shape} must match the contact time {contact.time.shape}")
    bw = body_mass * G
    p_oa = contact.config.oa_fraction
    profile = eq8_separation(contact.delta_H, contact.r_MA, p_oa)
    peaks = mcf_peaks(contact.time, contact.MCF, cfg.peak_prominence, window=stance)
    frames = frames_in(contact.time, cycle)
    cases = {"unbraced": evaluate_case(contact, theta, profile, 0.0, "unbraced", cfg, bw, peaks, frames)}
    for k, peak_deg in enumerate(cfg.case_peaks_deg, start=1):
        cases[f"case{k}"] = evaluate_case(contact, theta, profile, np.deg2rad(peak_deg), f"case{k}", cfg, bw, peaks, frames)
    cases["eq8"] = evaluate_case(contact, theta, profile, float(np.max(profile[frames])), "eq8", cfg, bw, peaks, frames)
    chosen, medial_min, message = minimal_correction(contact, theta, profile, cfg, bw, peaks, frames)
    return UnloadingResult(
        contact.time, theta, profile, peaks, cases, chosen, medial_min, message, body_mass, cfg, adduction_source
    )


def table1_rows(result: UnloadingResult, body_mass: float | None = None) -> list[dict]:
    """Table 1 rows per case: medial unloading and lateral overloading at the second MCF peak (BW;
    both peaks in N and BW too), peak abduction torque (N·m/kg), peak separation (deg), peak
    depths (m), bone contact, next to the paper's numbers (``paper_*``, None = not reported).

    Example
    -------
    >>> from pipeline.contact import contact_stage
    >>> t = np.linspace(0, 1, 101); F = 1800 * np.sin(np.pi * t) ** 2 + 50
    >>> rows = table1_rows(unloading_stage(contact_stage(t, F, 0.012 * F), np.zeros(101), body_mass=70.0))
    >>> [r["case"] for r in rows], rows[2]["paper_medial_unloading_bw"]
    (['unbraced', 'case1', 'case2', 'case3', 'eq8', 'chosen'], 1.18)
    """
    mass = result.body_mass if body_mass is None else body_mass
    bw = mass * G
    rows = []
    named = dict(result.cases)
    # the pipeline's own correction: "chosen" when it meets both limits, else the medial minimum
    named["chosen" if result.chosen is not None else "medial_min"] = result.chosen or result.medial_minimum
    for name, case in named.items():
        paper = PAPER_TABLE1.get(name, {})
        rows.append(
            {
                "case": name,
                "peak_separation_deg": round(case.peak_separation_deg, 4),
                "medial_unloading_bw": float(case.medial_unloading[1] / bw),
                "lateral_overloading_bw": float(case.lateral_overloading[1] / bw),
                "medial_unloading_first_peak_bw": float(case.medial_unloading[0] / bw),
                "lateral_overloading_first_peak_bw": float(case.lateral_overloading[0] / bw),
                "medial_unloading_n": [float(x) for x in case.medial_unloading],  # (first, second) peak
                "lateral_overloading_n": [float(x) for x in case.lateral_overloading],
                "peak_delta_M_m": float(np.max(case.delta_M)),
                "peak_delta_L_m": float(np.max(case.delta_L)),
                "peak_LCF_bw": float(np.max(case.LCF) / bw),
                "abduction_torque_nm_per_kg": case.peak_abduction_torque / mass,
                "medial_bone_contact": bool(case.bone_contact_medial.any()),
                "lateral_bone_contact": bool(case.bone_contact_lateral.any()),
                "meets_limits": case.meets_medial and case.meets_lateral,
                "paper_peak_separation_deg": paper.get("peak_separation_deg"),
                "paper_medial_unloading_bw": paper.get("medial_unloading_bw"),
                "paper_lateral_overloading_bw": paper.get("lateral_overloading_bw"),
                "paper_abduction_torque_nm_per_kg": paper.get("abduction_torque_nm_per_kg"),
            }
        )
    return rows
