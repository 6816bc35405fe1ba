"""Load shift by a frontal rotation: separation geometry (Eq. 8), altered compartment loads, the cases.

The physics of the unloading stage (METHOD.md "Unloading"); :mod:`pipeline.unloading`
composes it into the stage. A frontal rotation θ_s (rad, toward abduction) of the femur about
the knee reference point opens the medial compartment by ``θ_s r_MA`` and closes the lateral
one by ``θ_s r_LA``; the compartment forces follow from the two-layer law (Eq. 2) at the
altered depths, with the total load conserved by an axial settling ``u`` (``"conserved"``) or
not (``"law"``, the paper's literal form). The control stage's knee plant
(:mod:`pipeline.control.knee`) evaluates the same equations at every step.

SI inside (rad, m, N, N·m); degrees only in ``*_deg`` names.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.contact import ContactResult, elastic_force
from pipeline.errors import UnloaderError
from pipeline.params import quantity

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


def scale_to_peak(profile, peak: float, frames=None) -> np.ndarray:
    """The non-negative ``profile`` scaled so that its maximum (over ``frames``, a boolean mask; all
    by default) is ``peak`` (an all-zero profile stays zero).

    Example
    -------
    >>> scale_to_peak([0.0, 1.0, 2.0], 0.5).tolist()
    [0.0, 0.25, 0.5]
    """
    p = np.clip(np.asarray(profile, dtype=float), 0.0, None)
    inside = p if frames is None else p[np.asarray(frames, bool)]
    top = inside.max() if inside.size else 0.0
    return p * (peak / top) if top > 0 else np.zeros_like(p)


# --------------------------------------------------------------------------- altered loads


def settle(d_m, d_l, F_axial, cfg, h_m, h_l, iterations: int = 80) -> np.ndarray:
    """Axial settling u, m, per frame with F(d_m + u) + F(d_l + u) = F_axial (vectorised bisection)."""
    F = np.clip(np.asarray(F_axial, dtype=float), 0.0, None)
    from pipeline.control import compiled

    if compiled.available() and all(np.ndim(v) == 0 for v in (cfg.K1, cfg.K2, h_m, h_l)):  # the same halvings, compiled
        return compiled.bisect_settle(d_m, d_l, F, cfg.K1, cfg.K2, cfg.n, h_m, h_l, iterations)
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
    MCF' + LCF' = MCF + LCF (= F_axial, plus the collateral soft-tissue tension where a condyle
    has lifted off: the contact stage's frontal balance, so that θ_s = 0 changes nothing).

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
        u = settle(d_m, d_l, contact.MCF + contact.LCF, cfg, h_m, h_l)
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


def mcf_peaks(time, MCF, prominence: float = 0.05, window: tuple[float, float] | None = None) -> tuple[int, int]:
    """Indices of the first and second MCF peaks (the two most prominent maxima, in time order).

    Peaks need a prominence of ``prominence · max(MCF)``; with a single peak both indices are it.
    ``window`` (s, from-to), the braced foot's stance of its gait cycle: the peaks of
    :func:`stance_peaks` (the highest local maximum of each half of stance, as in-vivo studies
    report them; a heel-strike transient or another stride's stance is not taken), all frames
    when a half has none of the trial's frames.

    Example
    -------
    >>> t = np.linspace(0, 1, 101)
    >>> f = np.exp(-((t - 0.25) / 0.08) ** 2) + 1.3 * np.exp(-((t - 0.7) / 0.08) ** 2)
    >>> mcf_peaks(t, f)
    (25, 70)
    >>> g = f + 0.8 * np.exp(-((t - 0.47) / 0.12) ** 2) + 0.6 * np.exp(-((t - 0.03) / 0.01) ** 2)  # heel-strike spike
    >>> mcf_peaks(t, g), mcf_peaks(t, g, window=(0.0, 1.0))  # the most prominent / each half's highest
    ((3, 70), (25, 70))
    """
    f = np.asarray(MCF, dtype=float)
    if f.max() <= 0:
        raise UnloaderError("the medial compartment is never loaded: no MCF peaks")
    if window is not None:
        first, second = stance_peaks(time, f, window)
        if first >= 0 and second >= 0:
            return first, second
    padded = np.concatenate([[0.0], f, [0.0]])  # a maximum at either end still counts
    idx, prominences = find_prominent_peaks(padded, prominence * f.max())
    idx = idx - 1
    if len(idx) == 0:
        i = int(np.argmax(f))
        return i, i
    best = idx[np.argsort(prominences)[::-1][:2]]
    best = np.sort(best)
    return int(best[0]), int(best[-1])


STANCE_PEAK_PROMINENCE = 0.1  # a local maximum is a peak when it stands out by this share of the curve's range


def stance_peaks(x, y, stance: tuple[float, float]) -> tuple[int, int]:
    """Indices of the first and second peak of ``y`` over ``x``: the highest local maxima of the
    first and second half of ``stance = (heel strike, toe off)`` (units of ``x``: s, % cycle, ...).

    A local maximum counts when its prominence is at least :data:`STANCE_PEAK_PROMINENCE` of
    ``y``'s range (noise, and the rising flank of the other peak at mid-stance, are not peaks);
    a half without one gives its maximum; a half with no sample of ``x`` gives -1. The unloading
    stage's MCF peaks and ``unloader compare``'s peaks, for run and measured curves alike.

    Example
    -------
    >>> x = np.linspace(0, 1, 101)
    >>> y = 0.6 * np.exp(-((x - 0.12) / 0.05) ** 2) + 1.0 * np.exp(-((x - 0.40) / 0.08) ** 2)
    >>> stance_peaks(x, y, (0.0, 0.6))  # the first peak is lower than the second's flank at 0.3
    (12, 40)
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    heel_strike, toe_off = stance
    middle = 0.5 * (heel_strike + toe_off)
    halves = (np.flatnonzero((x >= heel_strike - 1e-9) & (x <= middle)), np.flatnonzero((x > middle) & (x <= toe_off + 1e-9)))
    maxima, _ = find_prominent_peaks(y, STANCE_PEAK_PROMINENCE * (np.max(y) - np.min(y))) if y.size else (np.array([], int), None)

    def peak_in(half):
        if len(half) == 0:
            return -1
        local = maxima[(maxima >= half[0]) & (maxima <= half[-1])]
        candidates = local if len(local) else half
        return int(candidates[np.argmax(y[candidates])])

    return peak_in(halves[0]), peak_in(halves[1])


def _local_maxima(x: np.ndarray) -> np.ndarray:
    """Indices of local maxima, a flat top at its middle sample (left + right) // 2; the ends never count."""
    peaks, i, last = [], 1, x.size - 1
    while i < last:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < last and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                peaks.append((i + ahead - 1) // 2)
                i = ahead
        i += 1
    return np.array(peaks, dtype=int)


def find_prominent_peaks(x, min_prominence: float) -> tuple[np.ndarray, np.ndarray]:
    """The local maxima of ``x`` with prominence ≥ ``min_prominence`` and their prominences.

    ``scipy.signal.find_peaks(x, prominence=min_prominence)`` (peaks and ``prominences``), the
    same definitions: a peak's prominence is its height above the higher of the lowest points
    on either side before the signal rises above the peak (no window). Here so that the run
    path does not import scipy.signal (which imports scipy.stats); tests compare with scipy.
    """
    x = np.asarray(x, dtype=float)
    peaks = _local_maxima(x)
    prominences = np.empty(peaks.size)
    for n, p in enumerate(peaks):
        higher_left = np.flatnonzero(x[:p] > x[p])
        higher_right = np.flatnonzero(x[p + 1:] > x[p])
        start = higher_left[-1] + 1 if higher_left.size else 0
        stop = p + 1 + higher_right[0] if higher_right.size else x.size
        prominences[n] = x[p] - max(np.min(x[start:p + 1]), np.min(x[p:stop]))
    keep = min_prominence <= prominences
    return peaks[keep], prominences[keep]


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
    frames=None,
) -> UnloadingCase:
    """The case whose θ_s(t) is ``profile`` scaled to ``peak`` rad over ``frames`` (a boolean mask:
    the braced gait cycle's; all by default); body weight in N. The limits are judged on ``frames``.

    Example
    -------
    >>> from pipeline.contact import contact_stage
    >>> t = np.linspace(0, 1, 51); F = 2000 * np.sin(np.pi * t) ** 2 + 100
    >>> c = contact_stage(t, F, 0.01 * F)
    >>> from pipeline.unloading import UnloadingConfig
    >>> case = evaluate_case(c, np.zeros(51), c.delta_H, np.deg2rad(1.0), "demo", UnloadingConfig(), 700.0, (25, 25))
    >>> bool(case.medial_unloading[1] > 0 and case.lateral_overloading[1] > 0)
    True
    """
    frames = np.ones(np.shape(contact.time), bool) if frames is None else np.asarray(frames, bool)
    theta_s = scale_to_peak(profile, peak, frames)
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
        meets_medial=bool(np.all(out["delta_M"][frames] <= cc.h_s1 + tol)),
        meets_lateral=bool(
            np.all(out["delta_L"][frames] <= cfg.lateral_max_delta_m + tol)
            and np.all(out["LCF"][frames] <= cfg.lateral_max_force_bw * body_weight * (1 + 1e-12))
        ),
    )


def minimal_correction(contact, adduction_angle, profile, cfg, body_weight, peaks,
                       frames=None) -> tuple[UnloadingCase | None, UnloadingCase, str]:
    """Smallest peak θ_s keeping δ_M ≤ h_s1 on ``frames`` (bisection; the braced cycle's, all by
    default), and whether the lateral limits hold there.

    Returns (chosen case or None, the medial-minimum case, message). Medial depth falls
    monotonically with θ_s and the lateral loads rise, so the medial minimum is the only
    candidate: if it breaks a lateral limit, no correction meets both. The medial minimum is
    named ``"medial_minimum"``; only a correction meeting both limits is named ``"chosen"``.
    """
    def case(peak):
        return evaluate_case(contact, adduction_angle, profile, peak, "medial_minimum", cfg, body_weight, peaks, frames)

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
    frames = np.ones(np.shape(contact.time), bool) if frames is None else np.asarray(frames, bool)
    lat_delta = float(np.max(best.delta_L[frames]))
    lat_force = float(np.max(best.LCF[frames])) / body_weight
    if best.meets_lateral:
        return dataclasses.replace(best, name="chosen"), best, (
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
    peak_axial = float(np.max(np.asarray(contact.F_axial)[frames]))
    if cfg.total_load == "conserved" and peak_axial - medial_capacity > cfg.lateral_max_force_bw * body_weight:
        message += (
            f"; with the total load conserved no rotation can: the peak axial force "
            f"{peak_axial / body_weight:.2f} BW exceeds the medial cartilage's capacity "
            f"K1 h_s1^n = {medial_capacity:.0f} N plus the lateral force limit"
        )
    return None, best, message
