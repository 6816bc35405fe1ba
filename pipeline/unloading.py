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

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks

from pipeline.contact import G, ContactResult, elastic_force
from pipeline.errors import UnloaderError
from pipeline.params import param, quantity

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


# --------------------------------------------------------------------------- geometry, Eq. 8


def separation_distances(theta_s, r_MA, r_LA) -> tuple[np.ndarray, np.ndarray]:
    """Rigid frontal rotation θ_s (rad) about the knee point: medial opening, lateral closing, m.

    Example
    -------
    >>> open_m, close_l = separation_distances(np.deg2rad(1.0), 0.02, 0.02)
    >>> round(float(open_m) * 1e3, 4), round(float(close_l) * 1e3, 4)
    (0.3491, 0.3491)
    """
    theta = np.asarray(theta_s, dtype=float)
    return theta * np.asarray(r_MA, dtype=float), theta * np.asarray(r_LA, dtype=float)


def eq8_separation(delta_H, r_MA, p_oa: float) -> np.ndarray:
    """Eq. 8's correction, rad: ``θ_s = P_OA δ_H / r_MA`` (δ_H m, r_MA m).

    Example
    -------
    >>> round(float(eq8_separation(1e-3, 0.02, 0.75)), 4)
    0.0375
    """
    return p_oa * np.asarray(delta_H, dtype=float) / np.asarray(r_MA, dtype=float)


def desired_adduction(theta, delta_H, r_MA, p_oa: float) -> np.ndarray:
    """Eq. 8: the desired knee adduction angle ``θ_des = θ − P_OA δ_H / r_MA``, rad (toward abduction).

    Example
    -------
    >>> round(float(desired_adduction(0.05, 1e-3, 0.02, 0.75)), 4)
    0.0125
    """
    return np.asarray(theta, dtype=float) - eq8_separation(delta_H, r_MA, p_oa)


def scale_to_peak(profile, peak: float) -> np.ndarray:
    """The non-negative ``profile`` scaled so that its maximum is ``peak`` (an all-zero profile stays zero).

    Example
    -------
    >>> scale_to_peak([0.0, 1.0, 2.0], 0.5).tolist()
    [0.0, 0.25, 0.5]
    """
    p = np.clip(np.asarray(profile, dtype=float), 0.0, None)
    top = p.max() if p.size else 0.0
    return p * (peak / top) if top > 0 else np.zeros_like(p)


# --------------------------------------------------------------------------- altered loads


def _settle(d_m, d_l, F_axial, cfg, h_m, h_l, iterations: int = 80) -> np.ndarray:
    """Axial settling u, m, per frame with F(d_m + u) + F(d_l + u) = F_axial (vectorised bisection)."""
    F = np.clip(np.asarray(F_axial, dtype=float), 0.0, None)
    lo = -np.maximum(d_m, d_l)  # both compartments open: total 0 ≤ F
    hi = lo + np.abs(d_m - d_l) + 2.0 * (h_m + h_l) + (F / cfg.K2) ** (1.0 / cfg.n) + (F / cfg.K1) ** (1.0 / cfg.n)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        total = elastic_force(d_m + mid, cfg, h_m) + elastic_force(d_l + mid, cfg, h_l)
        below = total < F
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return np.where(F > 0, 0.5 * (lo + hi), 0.0)


def altered_loads(contact: ContactResult, theta_s, total_load: str = "conserved") -> dict[str, np.ndarray]:
    """Depths and forces after the separation θ_s(t) (rad): δ_M', δ_L' (m), MCF', LCF' (N), settling u (m).

    ``δ_M' = δ_M − θ_s r_MA + u``, ``δ_L' = δ_L + θ_s r_LA + u``, forces from the quasi-static
    law; ``u = 0`` for ``total_load = "law"``, else the axial settling that keeps
    MCF' + LCF' = F_axial.

    Example
    -------
    >>> from pipeline.contact import contact_stage
    >>> c = contact_stage([0.0], [2000.0], [0.0])
    >>> out = altered_loads(c, np.deg2rad([1.0]))
    >>> bool(out["MCF"][0] < 1000 < out["LCF"][0]), round(float(out["MCF"][0] + out["LCF"][0]), 6)
    (True, 2000.0)
    """
    cfg = contact.config
    theta = np.broadcast_to(np.asarray(theta_s, dtype=float), contact.time.shape)
    opening, closing = separation_distances(theta, contact.r_MA, contact.r_LA)
    d_m = contact.delta_M - opening
    d_l = contact.delta_L + closing
    h_m, h_l = cfg.h_s1, cfg.h_lateral
    if total_load == "conserved":
        u = _settle(d_m, d_l, contact.F_axial, cfg, h_m, h_l)
    elif total_load == "law":
        u = np.zeros_like(d_m)
    else:
        raise UnloaderError(f"total_load must be 'conserved' or 'law', not {total_load!r}")
    d_m, d_l = d_m + u, d_l + u
    return {
        "delta_M": d_m,
        "delta_L": d_l,
        "MCF": elastic_force(d_m, cfg, h_m),
        "LCF": elastic_force(d_l, cfg, h_l),
        "settling": u,
    }


def contact_moment(MCF, LCF, r_MA, r_LA) -> np.ndarray:
    """Frontal moment the condyles carry about the knee point, N·m (+ = adduction side): ``MCF r_MA − LCF r_LA``.

    Example
    -------
    >>> float(contact_moment(1250.0, 750.0, 0.02, 0.02))
    10.0
    """
    return np.asarray(MCF) * np.asarray(r_MA) - np.asarray(LCF) * np.asarray(r_LA)


# --------------------------------------------------------------------------- peaks, cases


def mcf_peaks(time, MCF, prominence: float = 0.05) -> tuple[int, int]:
    """Indices of the first and second MCF peaks (the two most prominent maxima, in time order).

    Peaks need a prominence of ``prominence · max(MCF)``; with a single peak both indices are it.

    Example
    -------
    >>> t = np.linspace(0, 1, 101)
    >>> f = np.exp(-((t - 0.25) / 0.08) ** 2) + 1.3 * np.exp(-((t - 0.7) / 0.08) ** 2)
    >>> mcf_peaks(t, f)
    (25, 70)
    """
    f = np.asarray(MCF, dtype=float)
    if f.max() <= 0:
        raise UnloaderError("the medial compartment is never loaded: no MCF peaks")
    padded = np.concatenate([[0.0], f, [0.0]])  # a maximum at either end still counts
    idx, props = find_peaks(padded, prominence=prominence * f.max())
    idx = idx - 1
    if len(idx) == 0:
        i = int(np.argmax(f))
        return i, i
    best = idx[np.argsort(props["prominences"])[::-1][:2]]
    best = np.sort(best)
    return int(best[0]), int(best[-1])


@dataclass
class UnloadingCase:
    """One correction: θ_s(t), the altered depths and loads, and their summary (SI; BW = body weight, N)."""

    name: str
    peak_separation: float = quantity("rad", "peak separation angle of the case")
    theta_s: np.ndarray = quantity("rad", "separation angle θ_s")
    theta_des: np.ndarray = quantity("rad", "desired adduction angle (Eq. 8 form)")
    delta_M: np.ndarray = quantity("m", "medial penetration depth")
    delta_L: np.ndarray = quantity("m", "lateral penetration depth")
    MCF: np.ndarray = quantity("N", "medial contact force")
    LCF: np.ndarray = quantity("N", "lateral contact force")
    settling: np.ndarray = quantity("m", "axial settling of the femur that conserves the total load")
    abduction_torque: np.ndarray = quantity("N·m", "brace abduction moment")
    medial_unloading: np.ndarray = quantity("N", "at (first, second) MCF peak")
    lateral_overloading: np.ndarray = quantity("N", "at (first, second) MCF peak")
    bone_contact_medial: np.ndarray = quantity("", "per frame")
    bone_contact_lateral: np.ndarray = quantity("", "per frame")
    meets_medial: bool = quantity("", "δ_M' ≤ h_s1 over the whole trial")
    meets_lateral: bool = quantity("", "δ_L' and LCF' within the limits over the whole trial")

    @property
    def peak_separation_deg(self) -> float:
        return float(np.rad2deg(self.peak_separation))

    @property
    def peak_abduction_torque(self) -> float:
        """Largest brace abduction torque over the trial, N·m."""
        return float(np.max(self.abduction_torque))


def evaluate_case(
    contact: ContactResult,
    adduction_angle,
    profile,
    peak: float,
    name: str,
    cfg: UnloadingConfig,
    body_weight: float,
    peaks: tuple[int, int],
) -> UnloadingCase:
    """The case whose θ_s(t) is ``profile`` scaled to ``peak`` rad; body weight in N.

    Example
    -------
    >>> from pipeline.contact import contact_stage
    >>> t = np.linspace(0, 1, 51); F = 2000 * np.sin(np.pi * t) ** 2 + 100
    >>> c = contact_stage(t, F, 0.01 * F)
    >>> case = evaluate_case(c, np.zeros(51), c.delta_H, np.deg2rad(1.0), "demo", UnloadingConfig(), 700.0, (25, 25))
    >>> bool(case.medial_unloading[1] > 0 and case.lateral_overloading[1] > 0)
    True
    """
    theta_s = scale_to_peak(profile, peak)
    out = altered_loads(contact, theta_s, cfg.total_load)
    cc = contact.config
    torque = contact_moment(contact.MCF, contact.LCF, contact.r_MA, contact.r_LA) - contact_moment(
        out["MCF"], out["LCF"], contact.r_MA, contact.r_LA
    )
    i = np.array(peaks)
    tol = 1e-12
    return UnloadingCase(
        name=name,
        peak_separation=float(peak),
        theta_s=theta_s,
        theta_des=np.asarray(adduction_angle, dtype=float) - theta_s,
        delta_M=out["delta_M"],
        delta_L=out["delta_L"],
        MCF=out["MCF"],
        LCF=out["LCF"],
        settling=out["settling"],
        abduction_torque=torque,
        medial_unloading=contact.MCF[i] - out["MCF"][i],
        lateral_overloading=out["LCF"][i] - contact.LCF[i],
        bone_contact_medial=out["delta_M"] > cc.h_s1 + tol,
        bone_contact_lateral=out["delta_L"] > cc.h_lateral + tol,
        meets_medial=bool(np.all(out["delta_M"] <= cc.h_s1 + tol)),
        meets_lateral=bool(
            np.all(out["delta_L"] <= cfg.lateral_max_delta_m + tol)
            and np.all(out["LCF"] <= cfg.lateral_max_force_bw * body_weight * (1 + 1e-12))
        ),
    )


def minimal_correction(contact, adduction_angle, profile, cfg, body_weight, peaks) -> tuple[UnloadingCase | None, UnloadingCase, str]:
    """Smallest peak θ_s keeping δ_M ≤ h_s1 over the trial (bisection), and whether the lateral limits hold.

    Returns (chosen case or None, the medial-minimum case, message). Medial depth falls
    monotonically with θ_s and the lateral loads rise, so the medial minimum is the only
    candidate: if it breaks a lateral limit, no correction meets both.
    """
    def case(peak):
        return evaluate_case(contact, adduction_angle, profile, peak, "chosen", cfg, body_weight, peaks)

    lo, hi = 0.0, np.deg2rad(cfg.search_max_deg)
    if case(lo).meets_medial:
        best = case(lo)
    elif not case(hi).meets_medial:
        best = case(hi)
        return None, best, (
            f"no correction up to {cfg.search_max_deg}° keeps the medial depth below h_s1 = "
            f"{contact.config.h_s1 * 1e3:.3g} mm"
        )
    else:
        tol = np.deg2rad(cfg.search_tol_deg)
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if case(mid).meets_medial else (mid, hi)
        best = case(hi)
    lat_delta = float(np.max(best.delta_L))
    lat_force = float(np.max(best.LCF)) / body_weight
    if best.meets_lateral:
        return best, best, (
            f"peak separation {best.peak_separation_deg:.3f}° keeps δ_M ≤ h_s1; lateral "
            f"δ_L ≤ {lat_delta * 1e3:.3f} mm, LCF ≤ {lat_force:.2f} BW within limits"
        )
    message = (
        f"no correction meets both limits: the smallest that keeps δ_M ≤ h_s1 "
        f"({best.peak_separation_deg:.3f}°) gives lateral δ_L {lat_delta * 1e3:.3f} mm "
        f"(limit {cfg.lateral_max_delta_m * 1e3:.3g} mm) and LCF {lat_force:.2f} BW "
        f"(limit {cfg.lateral_max_force_bw:.3g} BW)"
    )
    cc = contact.config
    medial_capacity = float(elastic_force(cc.h_s1, cc, cc.h_s1))
    if cfg.total_load == "conserved" and np.max(contact.F_axial) - medial_capacity > cfg.lateral_max_force_bw * body_weight:
        message += (
            f"; with the total load conserved no rotation can: the peak axial force "
            f"{np.max(contact.F_axial) / body_weight:.2f} BW exceeds the medial cartilage's capacity "
            f"K1 h_s1^n = {medial_capacity:.0f} N plus the lateral force limit"
        )
    return None, best, message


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
) -> UnloadingResult:
    """Unloading stage: the paper's cases, Eq. 8's correction and the smallest acceptable one.

    ``adduction_angle`` rad on ``contact.time`` (measured ``knee_add_r`` or the normative
    curve, :func:`adduction_angle_for_trial`, whose source string goes to ``adduction_source``);
    ``body_mass`` kg. ``chosen`` is None when no correction meets both the medial and the
    lateral limits; ``message`` says why, and ``theta_des`` then follows the medial minimum.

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
    peaks = mcf_peaks(contact.time, contact.MCF, cfg.peak_prominence)
    cases = {"unbraced": evaluate_case(contact, theta, profile, 0.0, "unbraced", cfg, bw, peaks)}
    for k, peak_deg in enumerate(cfg.case_peaks_deg, start=1):
        cases[f"case{k}"] = evaluate_case(contact, theta, profile, np.deg2rad(peak_deg), f"case{k}", cfg, bw, peaks)
    cases["eq8"] = evaluate_case(contact, theta, profile, float(np.max(profile)), "eq8", cfg, bw, peaks)
    chosen, medial_min, message = minimal_correction(contact, theta, profile, cfg, bw, peaks)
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


# --------------------------------------------------------------------------- adduction angle input


def normative_curve_path() -> Path:
    """The shipped normative knee adduction curve (``datasets/normative/knee_adduction.csv``)."""
    from pipeline.paths import shipped_file

    return shipped_file("datasets", "normative/knee_adduction.csv")


def load_normative_adduction(path: str | Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(percent gait cycle 0–100, knee adduction angle rad) from the normative csv.

    Example
    -------
    >>> pct, ang = load_normative_adduction()
    >>> float(pct[0]), float(pct[-1]), bool(np.all(np.abs(ang) < np.deg2rad(10)))
    (0.0, 100.0, True)
    """
    path = Path(path) if path is not None else normative_curve_path()
    with open(path, newline="") as fh:
        rows = [r for r in csv.DictReader(line for line in fh if not line.startswith("#"))]
    try:
        pct = np.array([float(r["percent_gait"]) for r in rows])
        deg = np.array([float(r["knee_adduction_deg"]) for r in rows])
    except (KeyError, ValueError) as exc:
        raise UnloaderError(f"normative curve needs numeric percent_gait, knee_adduction_deg ({exc})", file=path) from exc
    return pct, np.deg2rad(deg)


def normative_adduction_angle(time, heel_strike: float, stride_time: float, path=None) -> np.ndarray:
    """The normative adduction angle, rad, on ``time`` s, with the cycle starting at ``heel_strike`` s.

    The cycle is periodic: times before the heel strike or after the stride wrap around.

    Example
    -------
    >>> a = normative_adduction_angle([1.0, 2.0], heel_strike=1.0, stride_time=1.0)
    >>> bool(np.isclose(a[0], a[1]))
    True
    """
    if not stride_time > 0:
        raise UnloaderError(f"stride time must be positive, not {stride_time}")
    pct, ang = load_normative_adduction(path)
    phase = np.mod((np.asarray(time, dtype=float) - heel_strike) / stride_time * 100.0, 100.0)
    return np.interp(phase, pct, ang)


def adduction_angle_for_trial(trial, time, *, side: str = "r", heel_strike=None, stride_time=None) -> tuple[np.ndarray, str]:
    """Knee adduction angle, rad, on ``time``: the trial's ``knee_add_<side>`` when the model has one,
    else the normative curve (needs ``heel_strike`` and ``stride_time``, s). Returns (angle, source).
    """
    name = f"knee_add_{side}"
    if trial is not None and name in trial.coordinate_names:
        return np.interp(time, trial.time, trial.coordinate(name)), f"measured {name}"
    if heel_strike is None or stride_time is None:
        events = getattr(trial, "events", None)
        if events is not None and len(events.heel_strikes) >= 2:
            heel_strike = float(events.heel_strikes[0])
            stride_time = float(events.heel_strikes[1] - events.heel_strikes[0])
        else:
            raise UnloaderError("no knee_add coordinate: the normative curve needs heel_strike and stride_time")
    return normative_adduction_angle(time, heel_strike, stride_time), "normative (datasets/normative/SOURCE.md)"


# --------------------------------------------------------------------------- one gait cycle for the controller


def _edge_taper(time, start: float, end: float, width: float) -> np.ndarray:
    """1 inside [start, end], raised-cosine down to 0 over ``width`` s inside each edge."""
    time = np.asarray(time, dtype=float)
    weight = np.ones_like(time)
    if width <= 0:
        return ((time >= start) & (time <= end)).astype(float)
    rise = np.clip((time - start) / width, 0.0, 1.0)
    fall = np.clip((end - time) / width, 0.0, 1.0)
    weight *= 0.5 - 0.5 * np.cos(np.pi * rise)
    weight *= 0.5 - 0.5 * np.cos(np.pi * fall)
    return weight


def periodic_lowpass(values, dt: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase low-pass of one period of a periodic signal (sampled every ``dt`` s).

    Applies the magnitude response of a Butterworth filter run forward and backward,
    |H(f)|² = 1 / (1 + (f/f_c)^(2·order)), in the frequency domain: exact for a periodic
    signal, with no edge transients. ``values`` holds one period without its repeated end point.

    Example
    -------
    >>> t = np.arange(100) / 100.0
    >>> y = periodic_lowpass(np.sin(2 * np.pi * t) + np.sin(2 * np.pi * 30 * t), 0.01, 6.0)
    >>> bool(np.allclose(y, np.sin(2 * np.pi * t), atol=0.01))
    True
    """
    values = np.asarray(values, dtype=float)
    spectrum = np.fft.rfft(values)
    f = np.fft.rfftfreq(values.size, dt)
    return np.fft.irfft(spectrum / (1.0 + (f / cutoff_hz) ** (2 * order)), n=values.size)


def on_cycle(cycle_time, time, values, taper_s: float) -> np.ndarray:
    """``values`` (sampled at ``time``) on the gait cycle ``cycle_time``, 0 where not covered.

    Where the trial's window ends inside the cycle, a raised-cosine taper over ``taper_s`` s
    brings the signal to 0 so the repeated cycle stays smooth (used for swing-phase signals,
    whose values there are small).

    Example
    -------
    >>> on_cycle(np.linspace(0, 1, 5), np.array([0.0, 0.5]), np.array([1.0, 1.0]), 0.0).tolist()
    [1.0, 1.0, 1.0, 0.0, 0.0]
    """
    cycle_time = np.asarray(cycle_time, dtype=float)
    time = np.asarray(time, dtype=float)
    start, end = float(cycle_time[0]), float(cycle_time[-1])
    covered = np.interp(cycle_time, time, np.asarray(values, dtype=float), left=0.0, right=0.0)
    taper = _edge_taper(
        cycle_time,
        float(time[0]) if time[0] > start else -np.inf,
        float(time[-1]) if time[-1] < end else np.inf,
        taper_s,
    )
    return covered * taper


def _periodic_smooth(values, dt: float, cutoff_hz: float) -> np.ndarray:
    """:func:`periodic_lowpass` of a cycle sampled with its end point repeated."""
    out = np.array(values, dtype=float)
    out[:-1] = periodic_lowpass(out[:-1], dt, cutoff_hz)
    out[-1] = out[0]
    return out


def desired_cycle(result: UnloadingResult, trial, events, *, n: int = 400, side: str = "r"):
    """The desired adduction angle over one whole gait cycle, for the controller.

    The unloading stage covers only the trial's window; a controller repeats a full cycle.
    Over the cycle ``events.cycle_start``–``cycle_end`` (s): θ is the measured or normative
    adduction angle (:func:`adduction_angle_for_trial`), θ_s the chosen correction (else the
    medial minimum) where the trial covers the cycle (:func:`on_cycle`: 0 elsewhere, tapered
    over ``desired_taper_s``), both low-passed over the periodic cycle at
    ``desired_cutoff_hz`` (:func:`periodic_lowpass`) so that the brace is not asked for the
    kinks of the load-derived correction (lift-off, 60-Hz sampling) as accelerations.
    θ_des = θ − θ_s.

    Returns ``(time, theta_des, theta_s)``: (n,) s, rad, rad.
    """
    case = result.chosen or result.medial_minimum
    cfg = result.config
    start, end = float(events.cycle_start), float(events.cycle_end)
    t = np.linspace(start, end, n)
    theta, _ = adduction_angle_for_trial(trial, t, side=side, heel_strike=start, stride_time=end - start)
    theta_s = on_cycle(t, result.time, case.theta_s, cfg.desired_taper_s)
    dt = t[1] - t[0]
    theta = _periodic_smooth(theta, dt, cfg.desired_cutoff_hz)
    theta_s = _periodic_smooth(theta_s, dt, cfg.desired_cutoff_hz)
    return t, theta - theta_s, theta_s
