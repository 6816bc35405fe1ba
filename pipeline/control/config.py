"""Parameters of the control stage, and the femur + upper-cuff inertia they imply.

Every physical number of the controller, the plant and the default interaction torque is a
field of :class:`ControlConfig` (section ``[control]`` of the run configuration), made with
:func:`pipeline.params.param` so it carries its unit, meaning and source.

The inertia of the rotating part (femur with the brace's upper cuff, rotating in the frontal
plane about the knee reference point) comes from the model stage when a brace model exists
(``frontal_inertia(kmodel)``); until then :func:`brace_inertia` computes it from the simple
segment description in :class:`InertiaConfig` so the stage runs on its own.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from pipeline.errors import UnloaderError
from pipeline.params import param
from pipeline.units import STANDARD_GRAVITY

PAPER = "unloader-brace paper"


@dataclass(frozen=True)
class InertiaConfig:
    """Femur + upper cuff as two axisymmetric segments above the knee reference point."""

    femur_mass_kg: float = param(3.0, "kg", "mass of the femur (rotating with the upper cuff)", PAPER + ", sec. 3")
    femur_length_m: float = param(
        0.40, "m", "femur length, modelled as a uniform rod along the long axis",
        "~0.245 x height (Winter, Biomechanics and Motor Control of Human Movement) gives 0.44 m for 1.8 m; 0.40 m rounded down",
    )
    femur_com_height_m: float = param(
        0.17, "m", "height of the femur's centre of mass above the knee reference point",
        "design choice of the project brief (~0.43 L from the knee); Dempster's 0.433 L from the hip would give 0.23 m",
    )
    femur_radius_m: float = param(0.045, "m", "radius of the femur+soft-tissue cylinder (long-axis inertia only)", "assumed")
    cuff_mass_kg: float = param(0.4, "kg", "mass of the brace's upper cuff and upright", "assumed (typical unloader brace ~0.8 kg total)")
    cuff_com_height_m: float = param(0.10, "m", "height of the upper cuff's centre of mass above the knee", "assumed")
    cuff_radius_m: float = param(0.07, "m", "radius of the upper cuff, a thin cylindrical shell", "assumed")


@dataclass(frozen=True)
class DisturbanceConfig:
    """Default interaction (strap) torque d(t) between brace and thigh, positive in adduction.

    Shape over the gait cycle (phase φ ∈ [0, 1) from heel strike):
    d(φ) = baseline + (stance_peak − baseline) · sin²(π φ / stance_fraction) in stance,
    d = baseline in swing, plus uniform noise in ±noise held for noise_hold_s, clipped to ±ρ.
    """

    baseline_nm: float = param(
        5.9, "N·m", "interaction torque in swing (strap pre-tension)",
        "lower end of the 5.9–11 N·m orthosis moment measured by Pollo et al. (2002)",
    )
    stance_peak_nm: float = param(
        11.0, "N·m", "peak interaction torque at mid-stance",
        "upper end of the 5.9–11 N·m orthosis moment measured by Pollo et al. (2002)",
    )
    stance_fraction: float = param(0.60, "1", "stance phase as a fraction of the gait cycle", "Perry, Gait Analysis (60 % stance)")
    noise_nm: float = param(1.5, "N·m", "half-width of the uniform noise added to the shape", "assumed; keeps |d| < ρ = 12.68 N·m")
    noise_hold_s: float = param(0.01, "s", "the noise is piecewise constant over this interval (bandwidth ~50 Hz)", "assumed")
    seed: int = param(0, "", "seed of the noise generator (numpy default_rng)", "")


@dataclass(frozen=True)
class UncertaintyConfig:
    """What the controller's nominal knee model may get wrong: the box the robust term and the Monte Carlo cover."""

    k1_factor_low: float = param(
        0.5, "1", "lowest cartilage stiffness K1 as a factor of [contact] K1",
        "the 10-25 % in vivo cartilage strain band K1 is calibrated on (Liu et al. 2010) spans about a factor 4 "
        "in K1 at a given load (δ ∝ K1^(-1/n)); docs/contact_parameters.md",
    )
    k1_factor_high: float = param(2.0, "1", "highest K1 as a factor of [contact] K1", "as k1_factor_low")
    k2_factor_low: float = param(
        1.0, "1", "lowest bone-layer stiffness K2 as a factor of [contact] K2",
        "K2 = 20 K1 is the low end of bone/cartilage stiffness ratios (docs/contact_parameters.md)",
    )
    k2_factor_high: float = param(5.0, "1", "highest K2 as a factor of [contact] K2", "ratio K2/K1 up to 100 (one to two orders)")
    arm_m: float = param(0.005, "m", "each contact arm r_MA, r_LA within ± arm_m of its value", "issue #12 (±5 mm)")
    axial_load_fraction: float = param(0.15, "1", "the axial load F_axial within ± this fraction", "issue #12 (±15 %)")
    bound_samples: int = param(96, "", "random points of the box (beside its 32 corners) on which the model-error bound is evaluated", "")

    def __post_init__(self):
        if not (0 < self.k1_factor_low <= 1 <= self.k1_factor_high and 0 < self.k2_factor_low <= 1 <= self.k2_factor_high):
            raise UnloaderError("[control.uncertainty] stiffness factors must bracket 1: 0 < low <= 1 <= high")
        if not (self.arm_m >= 0 and 0 <= self.axial_load_fraction < 1 and self.bound_samples >= 0):
            raise UnloaderError("[control.uncertainty] arm_m >= 0, 0 <= axial_load_fraction < 1, bound_samples >= 0")


@dataclass(frozen=True)
class ControlConfig:
    """Robust computed-torque controller of the frontal (adduction) angle, and its simulation."""

    bandwidth_hz: float = param(
        8.0, "Hz", "closed-loop natural frequency f_n of the error dynamics (ω_n = 2π f_n)",
        "design choice: ~8x the stride frequency (~1 Hz) and below actuator bandwidths of ~20–50 Hz",
    )
    damping_ratio: float = param(1.0, "1", "damping ratio ζ of the error dynamics (1 = critically damped, no overshoot)", "design choice")
    q_angle: float = param(1.0, "1", "Q = diag(q_angle·ω_n², q_rate): weight of ω_n·e against ė in V = ½XᵀPX", "design choice")
    q_rate: float = param(1.0, "1", "weight of ė in Q (see q_angle)", "design choice")
    disturbance_file: str = param(
        "", "", "a .sto with the interaction torque d(t) (N·m) to use instead of the default shape: "
        "column 'disturbance' or the first data column, time from the cycle's heel strike, repeated "
        "periodically; '' = the default shape + noise of [control.disturbance]",
        "issue #6: the user can supply their own d(t)",
    )
    rho_nm: float = param(12.68, "N·m", "bound ρ on the interaction torque, |d(t)| ≤ ρ; amplitude of the robust term v", PAPER + ", sec. 3")
    boundary_layer_rad_s: float = param(
        0.05, "rad/s",
        "boundary layer ε on the sliding variable σ = ė + λe: v = ρ·sat(σ/ε); 0 = the paper's sign function. "
        "Must exceed the discrete-time limit ρh/(2I) ≈ 0.024 rad/s (h = 1/sample_rate) or it chatters like sign",
        "Slotine & Li, Applied Nonlinear Control, sec. 7.2; 0.05 rad/s: near-deadbeat in-layer step at 2 kHz, "
        "no 1 kHz bang-bang, error monotone in T_max (the sign function's is not)",
    )
    t_max_nm: float = param(27.6, "N·m", "actuator saturation |T_brace| ≤ T_max", PAPER + ", sec. 3 (MaxValue 27.6 N·m)")
    sample_rate_hz: float = param(2000.0, "Hz", "fixed step of the simulation and of the controller (zero-order hold)", "METHOD.md: 1 kHz or faster")
    n_cycles: int = param(3, "", "number of gait cycles simulated (the desired cycle repeated)", PAPER + ", Fig. 13 (three gait cycles)")
    initial_error_rad: float = param(0.0, "rad", "initial angle error θ(0) − θ_des(0)", "")
    hinge_stops: bool = param(
        True, "", "simulate the brace's frontal hinge hard stops at ±[brace] hard_stop on θ (inelastic: θ clamped, "
        "outward θ̇ = 0); false = no stops. The stop angle itself has one source, [brace] hard_stop",
        "unloader-brace paper sec. 2.3 (±4°)",
    )
    knee_coupling: bool = param(
        True, "", "the plant carries the knee's compartment contact moment (Eq. 2 at the arms under the axial load, "
        "the unloading stage's model) and the controller uses it as its nominal plant; false = the paper's free "
        "1-DOF rotation (inertia and d(t) only)", "issue #12",
    )
    ligament_stiffness_nm_per_deg: float = param(
        5.0, "N·m/deg", "frontal (varus-valgus) restoring stiffness of the collateral ligaments and capsule about the "
        "natural angle, added to the contact moment; 0 = off",
        "order of the in vivo varus-valgus stiffness of the knee near full extension, ~5-10 N·m/deg (Markolf, "
        "Graff-Radford & Amstutz, J Bone Joint Surg Am 1978;60:664-674; in vitro Markolf et al. 1976;58:583-594); "
        "lower end taken, as the measured value includes some contact stiffness; the figure is quoted from "
        "those papers' abstracts as recalled, not re-checked against the full texts here",
    )
    size_rho_from_model: bool = param(
        True, "", "robust term amplitude ρ = rho_nm (bound of d) + the nominal knee model's error bound over "
        "[control.uncertainty] + the contact-stiffness term of the accepted tracking error; false = rho_nm alone",
        "issue #12",
    )
    include_gravity: bool = param(
        False, "", "include the femur's weight as an inverted pendulum in the frontal DOF (plant and controller)",
        "off: Eq. 10 has no gravity term; the body weight above the femur is carried by the joint loads of the unloading stage",
    )
    gravity_m_s2: float = param(STANDARD_GRAVITY, "m/s²", "gravitational acceleration, used when include_gravity", "")
    max_error_deg: float = param(
        0.10, "deg", "acceptance: max |e| over the simulation",
        "0.43° of KAA changes the medial force by ~600 N (paper sec. 4): 0.1° ≈ 140 N ≈ 0.2 BW",
    )
    rms_error_deg: float = param(0.05, "deg", "acceptance: RMS of e over the simulation", "half the max-error limit")
    settle_time_s: float = param(0.0, "s", "error metrics ignore t < settle_time_s (use with an initial error)", "")
    inertia_source: str = param(
        "model", "", "'model': femur + upper cuff inertia from the Pinocchio knee-brace model "
        "(frontal_inertia); 'segments': the simple segment description of [control.inertia]",
        "issue #6: inertias from the Pinocchio brace model",
    )
    inertia: InertiaConfig = param(InertiaConfig(), "", "femur + upper-cuff segments (used when inertia_source = 'segments')")
    disturbance: DisturbanceConfig = param(DisturbanceConfig(), "", "default interaction torque d(t)")
    uncertainty: UncertaintyConfig = param(UncertaintyConfig(), "", "uncertainty of the nominal knee model (robust term, Monte Carlo)")

    def __post_init__(self):
        checks = [
            (self.bandwidth_hz > 0, "bandwidth_hz must be positive"),
            (self.damping_ratio > 0, "damping_ratio must be positive"),
            (self.q_angle > 0 and self.q_rate > 0, "Q must be positive definite: q_angle, q_rate > 0"),
            (self.rho_nm >= 0, "rho_nm must be >= 0"),
            (self.boundary_layer_rad_s >= 0, "boundary_layer_rad_s must be >= 0"),
            (self.t_max_nm > 0, "t_max_nm must be positive"),
            (self.sample_rate_hz >= 1000.0, "sample_rate_hz must be at least 1000 Hz (METHOD.md)"),
            (self.n_cycles >= 1, "n_cycles must be >= 1"),
            (self.n_cycles <= 100, "n_cycles must be <= 100 (the simulation's arrays grow with it)"),
            (self.sample_rate_hz <= 100_000.0, "sample_rate_hz must be <= 100 kHz (the simulation's arrays grow with it)"),
            (self.inertia_source in ("model", "segments"), "inertia_source must be 'model' or 'segments'"),
            (self.ligament_stiffness_nm_per_deg >= 0, "ligament_stiffness_nm_per_deg must be >= 0 (0 = off)"),
            (self.sample_rate_hz > 10 * self.bandwidth_hz, "sample_rate_hz must exceed 10x bandwidth_hz"),
        ]
        for ok, message in checks:
            if not ok:
                raise UnloaderError(f"[control] {message}")


@dataclass(frozen=True)
class BraceInertia:
    """Principal moments of inertia of femur + upper cuff about the knee reference point (kg·m²).

    ``frontal`` is I_bζ̄ about the anterior–posterior axis (the adduction axis, the hinge
    axis), ``eta`` I_bη about the long axis, ``zeta`` the paper's unbarred I_bζ, taken as the
    medio-lateral axis (the model stage's frame calls the AP axis ζ and the ML axis ξ: the
    fields follow the paper's Eq. 10). The gyroscopic term is used exactly as Eq. 10 writes it,
    (I_bη − I_bζ) ω_η ω_ζ; Euler's equations in OpenSim axes (x forward, y up, z right) give the
    opposite sign, so whoever supplies ω_η, ω_ζ fixes their signs to match. ``mass`` (kg) and
    ``com_height`` (m, above the knee along the long axis) are used for gravity and for the
    Pinocchio body.

    Example
    -------
    >>> BraceInertia(frontal=0.13, eta=0.004, zeta=0.13, mass=3.4, com_height=0.16).gyro_coefficient
    -0.126
    """

    frontal: float
    eta: float
    zeta: float
    mass: float
    com_height: float

    def __post_init__(self):
        if not (self.frontal > 0 and self.eta > 0 and self.zeta > 0 and self.mass > 0):
            raise UnloaderError(f"inertia must be positive: {self}")
        if self.frontal < self.mass * self.com_height**2 * (1 - 1e-12):
            raise UnloaderError("frontal inertia smaller than m·d² about the knee: not a physical body")

    @property
    def gyro_coefficient(self) -> float:
        """I_bη − I_bζ (kg·m²), the coefficient of ω_η ω_ζ in Eq. 10."""
        return round(self.eta - self.zeta, 12)


def brace_inertia(cfg: InertiaConfig | ControlConfig | None = None) -> BraceInertia:
    """Femur (uniform rod) + upper cuff (thin cylindrical shell) inertia about the knee point.

    Transverse axes (frontal ζ̄ and medio-lateral ζ) by the parallel-axis theorem,
    I = I_com + m d²: rod I_com = m(L²/12 + r²/4) (solid cylinder), shell I_com = m(r²/2 + h²/12)
    with a shell height h = 0.1 m. Long axis η: cylinder m r²/2, shell m r².
    With the defaults: I_bζ̄ = I_bζ ≈ 0.134 kg·m² (the femur's m d² = 0.087 dominates),
    I_bη ≈ 0.005 kg·m².

    Example
    -------
    >>> I = brace_inertia()
    >>> round(I.frontal, 4), round(I.eta, 4)
    (0.1335, 0.005)
    """
    if cfg is None:
        cfg = InertiaConfig()
    if isinstance(cfg, ControlConfig):
        cfg = cfg.inertia
    m_f, L, d_f, r_f = cfg.femur_mass_kg, cfg.femur_length_m, cfg.femur_com_height_m, cfg.femur_radius_m
    m_c, d_c, r_c = cfg.cuff_mass_kg, cfg.cuff_com_height_m, cfg.cuff_radius_m
    shell_height = 0.1
    femur_t = m_f * (L**2 / 12 + r_f**2 / 4) + m_f * d_f**2
    cuff_t = m_c * (r_c**2 / 2 + shell_height**2 / 12) + m_c * d_c**2
    mass = m_f + m_c
    com = (m_f * d_f + m_c * d_c) / mass
    return BraceInertia(
        frontal=femur_t + cuff_t,
        eta=m_f * r_f**2 / 2 + m_c * r_c**2,
        zeta=femur_t + cuff_t,
        mass=mass,
        com_height=com,
    )


def as_brace_inertia(inertia) -> BraceInertia:
    """Accept a :class:`BraceInertia`, a mapping with its fields, or None (the config default)."""
    if inertia is None or isinstance(inertia, BraceInertia):
        return inertia
    if isinstance(inertia, dict):
        return BraceInertia(**inertia)
    if dataclasses.is_dataclass(inertia):
        return BraceInertia(**{f.name: getattr(inertia, f.name) for f in dataclasses.fields(BraceInertia)})
    raise UnloaderError(f"inertia must be a BraceInertia, got {type(inertia).__name__}")


def hinge_stop(cfg: ControlConfig, hard_stop: float | None = None) -> float:
    """The hinge stop the simulation applies, rad: ``hard_stop`` ([brace] hard_stop; its default if None), 0 without stops."""
    if not cfg.hinge_stops:
        return 0.0
    if hard_stop is None:
        from pipeline.model.brace import BraceConfig

        hard_stop = BraceConfig().hard_stop
    return float(hard_stop)


def omega_n(cfg: ControlConfig) -> float:
    """Closed-loop natural frequency ω_n = 2π f_n (rad/s)."""
    return 2.0 * math.pi * cfg.bandwidth_hz
