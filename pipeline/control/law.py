"""The robust computed-torque law (paper Eqs. 13–19, corrected as in METHOD.md).

Plant (paper Eq. 10; g(θ) only when gravity is included, see ``ControlConfig``):

    I θ̈ + (I_bη − I_bζ) ω_η ω_ζ + g(θ) = d(t) + T_brace

Controller, with gains per unit inertia (k_p = I ω_n², k_d = 2 ζ I ω_n):

    T_brace = I (θ̈_des − ω_n² e − 2ζω_n ė) + (I_bη − I_bζ) ω_η ω_ζ + g(θ) − v,   e = θ − θ_des

Substituting gives the error dynamics  I ë + k_d ė + k_p e = d − v,  i.e.

    Ẋ = A X + b (d − v),   X = [e, ė],   A = [[0, 1], [−ω_n², −2ζω_n]],   b = [0, 1/I]

(b carries 1/I so that d and v stay torques in N·m). With AᵀP + PA = −Q and
V = ½ XᵀPX:  V̇ = −½ XᵀQX + s (d − v),  s = bᵀPX.  Choosing v = ρ sign(s) gives
s(d − v) ≤ |s|(|d| − ρ) ≤ 0, so V̇ ≤ −½ XᵀQX < 0 whenever |d| ≤ ρ (Appendix A; the paper's
v = ρ XᵀPb/|XᵀPb| is the same). Since P₂₂ > 0, sign(s) = sign(σ) with the sliding variable
σ = ė + λ e, λ = P₁₂/P₂₂ (1/s); the boundary layer is stated on σ, in rad/s:
v = ρ sat(σ/ε). With Q = diag(ω_n², 1) (the default) λ = ζ ω_n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.control.config import BraceInertia, ControlConfig, omega_n


@dataclass
class ControlGains:
    """Gains and Lyapunov matrices of the error dynamics (SI).

    ``kp`` N·m/rad, ``kd`` N·m·s/rad, ``wn`` rad/s, ``zeta`` 1, ``lam`` = P₁₂/P₂₂ 1/s,
    ``A``, ``b`` (b = [0, 1/I]), ``P``, ``Q`` as in the module docstring.
    """

    inertia: float
    wn: float
    zeta: float
    kp: float
    kd: float
    lam: float
    A: np.ndarray
    b: np.ndarray
    P: np.ndarray
    Q: np.ndarray


def design_gains(cfg: ControlConfig, inertia: BraceInertia) -> ControlGains:
    """PD gains from the bandwidth and damping, and P from the continuous Lyapunov equation.

    Example
    -------
    >>> from pipeline.control.config import brace_inertia
    >>> g = design_gains(ControlConfig(), brace_inertia())
    >>> round(g.wn, 2), round(g.kp, 1), round(g.lam / g.wn, 6)
    (50.27, 337.4, 1.0)
    """
    wn, zeta, I = omega_n(cfg), cfg.damping_ratio, inertia.frontal
    A = np.array([[0.0, 1.0], [-wn**2, -2.0 * zeta * wn]])
    Q = np.diag([cfg.q_angle * wn**2, cfg.q_rate])
    from scipy.linalg import solve_continuous_lyapunov  # lazy: scipy.linalg costs start-up

    P = solve_continuous_lyapunov(A.T, -Q)  # solves Aᵀ P + P A = −Q
    P = 0.5 * (P + P.T)
    return ControlGains(
        inertia=I, wn=wn, zeta=zeta, kp=I * wn**2, kd=2.0 * zeta * I * wn,
        lam=float(P[0, 1] / P[1, 1]), A=A, b=np.array([0.0, 1.0 / I]), P=P, Q=Q,
    )


def robust_term(sigma, rho: float, boundary_layer: float):
    """v = ρ sign(σ) (boundary_layer 0) or ρ sat(σ/ε) (N·m); σ in rad/s. Works on arrays.

    Example
    -------
    >>> robust_term(np.array([-2.0, 0.05, 3.0]), 10.0, 0.1).tolist()
    [-10.0, 5.0, 10.0]
    """
    if boundary_layer > 0.0:
        return rho * np.clip(sigma / boundary_layer, -1.0, 1.0)
    return rho * np.sign(sigma)


def gravity_torque(theta, inertia: BraceInertia, g: float):
    """g(θ) = −m g c sin θ (N·m): the generalized gravity of the femur balanced above the knee.

    θ is the frontal tilt of the femur from vertical (the KAA with the tibia vertical); the
    weight then pushes the femur further from vertical, hence the negative stiffness.
    """
    return -inertia.mass * g * inertia.com_height * np.sin(theta)


def brace_command(theta, omega, ref, nonlinear, gains: ControlGains, rho: float, boundary_layer: float, grav=0.0):
    """Unsaturated T_brace and v (N·m) of Eq. 14; scalars or arrays.

    ``ref`` = (θ_des, θ̇_des, θ̈_des) in rad, rad/s, rad/s²; ``nonlinear`` the known
    (I_bη − I_bζ) ω_η ω_ζ (N·m); ``grav`` the generalized gravity g(θ) (N·m).
    """
    e = theta - ref[0]
    ed = omega - ref[1]
    v = robust_term(ed + gains.lam * e, rho, boundary_layer)
    feedback = gains.inertia * (ref[2] - gains.wn**2 * e - 2.0 * gains.zeta * gains.wn * ed)
    return feedback + nonlinear + grav - v, v


def brace_command_float(theta: float, omega: float, r0: float, r1: float, r2: float, known: float,
                        gains: ControlGains, rho: float, boundary_layer: float) -> tuple[float, float]:
    """:func:`brace_command` on plain floats (no numpy call per step): (T_brace, v) in N·m.

    ``r0, r1, r2`` = θ_des, θ̇_des, θ̈_des; ``known`` = every modelled torque the brace supplies
    (gyroscopic term, gravity, the nominal knee torque).
    """
    e = theta - r0
    ed = omega - r1
    sigma = ed + gains.lam * e
    if boundary_layer > 0.0:
        x = sigma / boundary_layer
        v = rho * (1.0 if x > 1.0 else (-1.0 if x < -1.0 else x))
    else:
        v = rho if sigma > 0.0 else (-rho if sigma < 0.0 else 0.0)
    wn = gains.wn
    return gains.inertia * (r2 - wn * wn * e - 2.0 * gains.zeta * wn * ed) + known - v, v


def saturate(torque, t_max: float):
    """T = sign(T)·T_max where |T| > T_max (N·m)."""
    return np.clip(torque, -t_max, t_max)


def lyapunov(X, gains: ControlGains):
    """V = ½ XᵀPX for X of shape (..., 2) = [e, ė] (rad, rad/s)."""
    X = np.asarray(X, dtype=float)
    return 0.5 * np.einsum("...i,ij,...j->...", X, gains.P, X)


def lyapunov_rate(X, Xdot, gains: ControlGains):
    """V̇ = XᵀPẊ for states and their time derivatives, each (..., 2)."""
    X, Xdot = np.asarray(X, dtype=float), np.asarray(Xdot, dtype=float)
    return np.einsum("...i,ij,...j->...", X, gains.P, Xdot)


def critical_damping_error(t, e0: float, ed0: float, wn: float):
    """Closed form of ë + 2ω_n ė + ω_n² e = 0 (ζ = 1): e(t) = (e0 + (ė0 + ω_n e0) t) e^{−ω_n t}."""
    t = np.asarray(t, dtype=float)
    return (e0 + (ed0 + wn * e0) * t) * np.exp(-wn * t)


def second_order_error(t, e0: float, ed0: float, wn: float, zeta: float):
    """Closed form of ë + 2ζω_n ė + ω_n² e = 0 from e(0) = e0, ė(0) = ed0 (any ζ > 0)."""
    if math.isclose(zeta, 1.0):
        return critical_damping_error(t, e0, ed0, wn)
    t = np.asarray(t, dtype=float)
    roots = np.roots([1.0, 2.0 * zeta * wn, wn**2]).astype(complex)
    r1, r2 = roots
    c2 = (ed0 - r1 * e0) / (r2 - r1)
    c1 = e0 - c2
    return np.real(c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t))
