"""Control stage: robust computed-torque control of the knee adduction angle by the brace.

Paper Eqs. 10–19 and Appendix A, as corrected in METHOD.md (feedforward I θ̈_des, gains
scaled with the inertia). The modules, in the order the physics flows:

- :mod:`~pipeline.control.config` — ``ControlConfig`` (section ``[control]``) and the
  femur + upper-cuff inertia ``BraceInertia`` / :func:`brace_inertia`;
- :mod:`~pipeline.control.trajectory` — periodic C² interpolant of θ_des, a synthetic θ_des;
- :mod:`~pipeline.control.disturbance` — the interaction torque d(t);
- :mod:`~pipeline.control.law` — gains, Lyapunov matrix P, robust term v, saturation;
- :mod:`~pipeline.control.plant` — the 1-DOF Pinocchio model and its ABA step;
- :mod:`~pipeline.control.knee` — the knee's compartment contact moment on the frontal DOF
  (the unloading stage's model), its uncertainty, the ligament term;
- :mod:`~pipeline.control.simulate` — :func:`control_stage` and the vectorised batch;
- :mod:`~pipeline.control.sweep` — :func:`torque_sweep` (required torque per correction),
  :func:`monte_carlo` (over contact stiffness, arms, axial load and d(t));
- :mod:`~pipeline.control.unloading_curve` — medial unloading per N·m of saturation.

Decisions (where the paper is silent or inconsistent)
-----------------------------------------------------
- Gains per unit inertia: T = I(θ̈_des − ω_n² e − 2ζω_n ė) + (I_bη − I_bζ)ω_ηω_ζ − v, i.e.
  k_p = I ω_n², k_d = 2ζ I ω_n; A = [[0, 1], [−ω_n², −2ζω_n]], b = [0, 1/I] so that d and v
  are torques. ω_n = 2π·8 Hz (8× the ~1 Hz stride frequency), ζ = 1 (no overshoot).
- Sign: e = θ − θ_des gives I ë + k_d ė + k_p e = d − v; v = +ρ sign(bᵀPX) then makes
  V̇ = −½XᵀQX + bᵀPX (d − v) < 0 for |d| ≤ ρ. Q = diag(ω_n², 1) puts the sliding variable
  σ = ė + ζω_n e on equal footing for e and ė.
- Boundary layer on by default (ε = 0.05 rad/s on σ): the paper's sign function (ε = 0) tracks
  as well but switches ±ρ at ~1 kHz and makes the error non-monotone in T_max.
- Hinge hard stops at ±[brace] hard_stop (4°, paper sec. 2.3; one parameter, ``hinge_stops``
  switches them): inelastic, applied after each step; a θ_des reaching them is refused.
- Gravity off by default (Eq. 10 has none; the body weight above the femur is in the joint
  loads, not in this 1-DOF model); ``include_gravity`` adds the femur as an inverted pendulum
  to plant and controller alike.
- The plant feels the knee (``knee_coupling``, default on): rotating the femur by the separation
  s = θ_n − θ opens the medial compartment and closes the lateral one, and the compartment
  forces of the two-layer law (Eq. 2) at their arms under the axial load push back with
  τ_knee = M_c(0) − M_c(s) + k_lig s (:mod:`~pipeline.control.knee`). The controller feeds
  forward its nominal −τ̂_knee(θ_des) and ρ covers d(t) (rho_nm, the paper's 12.68 N·m), the
  nominal model's error over [control.uncertainty] and the stiffness term of the accepted error.
  The required torque is then the contact-moment change of the correction plus d(t) and
  inertia: it grows with the correction, as the paper's Table 1 does. Without the coupling it is
  set by max|d| alone (~12–16 N·m), the paper's free 1-DOF model.
"""

from pipeline.control.config import (
    BraceInertia, ControlConfig, DisturbanceConfig, InertiaConfig, UncertaintyConfig, brace_inertia, hinge_stop,
)
from pipeline.control.knee import KneeCycle, knee_cycle, knee_torque
from pipeline.control.disturbance import default_disturbance, disturbance_from_samples, disturbance_shape
from pipeline.control.law import ControlGains, design_gains, lyapunov, robust_term
from pipeline.control.plant import FrontalPlant, build_frontal_model
from pipeline.control.simulate import ControlResult, control_stage, prepare, simulate_batch
from pipeline.control.sweep import MonteCarloResult, SweepResult, monte_carlo, torque_sweep
from pipeline.control.trajectory import PeriodicSignal, synthetic_desired_kaa
from pipeline.control.unloading_curve import UnloadingCurve, unloading_curve

__all__ = [
    "BraceInertia", "ControlConfig", "ControlGains", "ControlResult", "DisturbanceConfig", "FrontalPlant",
    "InertiaConfig", "PeriodicSignal", "brace_inertia", "build_frontal_model", "control_stage", "default_disturbance",
    "design_gains", "disturbance_from_samples", "disturbance_shape", "lyapunov", "prepare", "robust_term",
    "simulate_batch", "synthetic_desired_kaa", "MonteCarloResult", "SweepResult", "monte_carlo", "torque_sweep",
    "KneeCycle", "UncertaintyConfig", "UnloadingCurve", "hinge_stop", "knee_cycle", "knee_torque", "unloading_curve",
]
