"""The knee-coupled plant: the unloading stage's contact model, its uncertainty bound, the robust term over it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.contact import contact_stage, elastic_force
from pipeline.control import BraceInertia, ControlConfig, brace_inertia, control_stage, knee_cycle, knee_torque, prepare, simulate_batch
from pipeline.control.config import UncertaintyConfig
from pipeline.control.disturbance import default_disturbance
from pipeline.control.knee import (
    KneeCycle, KneeFloat, corners_and_samples, knee_grid, model_error_bound, perturbed_cycle, sample_box, tracking_margin,
)
from pipeline.control.law import brace_command_float, lyapunov_rate
from pipeline.unloading import altered_loads, contact_moment
from control_inputs import config as _config, zero

PERIOD_S = 1.1
FRAME_S = 0.005  # contact frames every 10th control step at 2 kHz
#: about subject01's femur + upper cuff from the Pinocchio model (0.74 kg·m²): with the segment
#: inertia (0.13 kg·m²) the discrete-time limit ρh/I widens the boundary layer beyond the acceptance
INERTIA = BraceInertia(frontal=0.74, eta=0.02, zeta=0.74, mass=9.0, com_height=0.2)


def config(**changes):
    return _config(inertia_source="segments", **changes)


def _bump(phi, centre, width):
    return sum(np.exp(-0.5 * ((phi - centre + k) / width) ** 2) for k in (-1.0, 0.0, 1.0))


def synthetic_knee(total_load: str = "conserved", ligament: float = 0.0):
    """One SYNTHETIC gait cycle of knee loads (two stance peaks), a natural angle and a correction (rad)."""
    t = np.arange(int(round(PERIOD_S / FRAME_S)) + 1) * FRAME_S
    phi = t / PERIOD_S
    F = 400.0 + 1500.0 * _bump(phi, 0.15, 0.06) + 1800.0 * _bump(phi, 0.45, 0.06)  # N
    M = 5.0 + 25.0 * _bump(phi, 0.15, 0.06) + 30.0 * _bump(phi, 0.45, 0.06)  # N·m, loads medial
    contact = contact_stage(t, F, M)
    theta_natural = np.radians(1.5 + 1.0 * np.sin(2 * np.pi * phi))
    theta_s = np.radians(0.6) * (_bump(phi, 0.15, 0.08) + _bump(phi, 0.45, 0.08)) / 1.0
    kc = knee_cycle(contact, t, theta_natural, taper_s=0.0, total_load=total_load, ligament_stiffness=ligament)
    return contact, kc, t, theta_natural - theta_s, theta_s


@pytest.mark.parametrize("total_load", ["conserved", "law"])
def test_knee_torque_is_the_unloading_stages_contact_moment_change(total_load):
    contact, kc, t, _, theta_s = synthetic_knee(total_load)
    ours = knee_torque(kc, theta_s)
    theirs = altered_loads(contact, theta_s, total_load)
    assert np.allclose(ours["MCF"], theirs["MCF"], atol=1e-5)
    assert np.allclose(ours["LCF"], theirs["LCF"], atol=1e-5)
    change = contact_moment(contact.MCF, contact.LCF, contact.r_MA, contact.r_LA) - contact_moment(
        theirs["MCF"], theirs["LCF"], contact.r_MA, contact.r_LA)
    assert np.allclose(ours["torque"], change, atol=1e-6)
    assert np.allclose(knee_torque(kc, 0.0 * theta_s)["torque"], 0.0, atol=1e-6)  # unbraced posture: no torque
    assert np.max(ours["torque"]) > 10.0  # and a real moment to beat: tens of N·m for 0.6°


def test_law_mode_has_the_closed_form_and_the_ligament_adds_k_s():
    contact, kc, t, _, theta_s = synthetic_knee("law", ligament=math.degrees(5.0))  # 5 N·m/deg
    cfg = contact.config
    F = lambda d, h: elastic_force(d, cfg, h)  # noqa: E731
    closed = ((F(contact.delta_M, cfg.h_s1) - F(contact.delta_M - theta_s * contact.r_MA, cfg.h_s1)) * contact.r_MA
              - (F(contact.delta_L, cfg.h_lateral) - F(contact.delta_L + theta_s * contact.r_LA, cfg.h_lateral)) * contact.r_LA)
    assert np.allclose(knee_torque(kc, theta_s)["torque"], closed + math.degrees(5.0) * theta_s, atol=1e-6)


@pytest.mark.parametrize("method", ["aba", "numpy"])
def test_closed_loop_loads_are_the_unloading_stages_at_the_achieved_angle(method):
    """Brace torque, achieved θ and MCF/LCF are one simulation: the loads the plant felt are the
    unloading stage's altered loads at the separation the loop actually reached."""
    contact, kc, t, theta_des, _ = synthetic_knee()
    r = control_stage(t, theta_des, config(n_cycles=1, t_max_nm=15.0), knee=kc, method=method, inertia=INERTIA)  # saturates
    steps = np.arange(t.size - 1) * 10  # control steps that fall on contact frames
    achieved = kc.theta_natural[:-1] - r.theta[steps]
    frames = dataclasses.replace(contact, **{k: getattr(contact, k)[:-1] for k in (
        "time", "F_axial", "M_add", "r_MA", "r_LA", "MCF", "LCF", "delta_M", "delta_L", "delta_H",
        "bone_contact_medial", "bone_contact_lateral")})
    loads = altered_loads(frames, achieved, "conserved")
    tol = 1e-3 if method == "aba" else 2.0  # the vectorised path: one warm-started Newton step per step
    assert np.allclose(r.MCF[steps], loads["MCF"], atol=tol)
    assert np.allclose(r.LCF[steps], loads["LCF"], atol=tol)
    assert np.max(np.abs(r.torque)) == pytest.approx(15.0) and not r.accepted  # it did saturate
    assert np.max(achieved) < np.max(kc.theta_natural - np.interp(t, t, theta_des)) - 0.001  # fell short


def test_vectorised_knee_path_matches_the_pinocchio_path():
    contact, kc, t, theta_des, _ = synthetic_knee()
    cfg = config(n_cycles=1, t_max_nm=1000.0)
    aba = control_stage(t, theta_des, cfg, knee=kc, inertia=INERTIA)
    batch = control_stage(t, theta_des, cfg, knee=kc, method="numpy", inertia=INERTIA)
    # one warm-started Newton step per step against Newton to convergence: 1e-4 rad = 0.006°
    assert np.allclose(batch.theta, aba.theta, atol=1e-4)
    assert np.allclose(batch.MCF, aba.MCF, atol=10.0)
    assert aba.accepted and batch.accepted


def test_without_brace_torque_the_knee_holds_the_natural_angle():
    """The plant feels the knee: with no brace authority and no d(t), the contact keeps θ on θ_n;
    the free 1-DOF plant of the paper would drift under the same (zero) torques only by inertia."""
    contact, kc, t, theta_des, _ = synthetic_knee()
    cfg = config(n_cycles=1, t_max_nm=1e-9, hinge_stops=False)
    coupled = control_stage(t, kc.theta_natural, cfg, knee=kc, disturbance=zero, inertia=INERTIA)
    theta_nat = coupled.theta_des
    stance = np.arange(coupled.time.size) < 0.6 * coupled.time.size
    assert np.max(np.abs(coupled.theta - theta_nat)[stance]) < math.radians(0.05)
    # 3 N·m of strap torque, less than the 400 N swing load times the 20 mm arm a condyle can hold
    pushed = control_stage(t, kc.theta_natural, cfg, knee=kc, disturbance=lambda tt: 3.0 + 0 * tt, inertia=INERTIA)
    free = control_stage(t, kc.theta_natural, dataclasses.replace(cfg, knee_coupling=False), knee=kc,
                         disturbance=lambda tt: 3.0 + 0 * tt, inertia=INERTIA)
    # the knee's stiffness yields a fraction of a degree, the free plant runs away
    assert np.max(np.abs(pushed.theta - theta_nat)[stance]) < math.radians(0.5)
    assert np.max(np.abs(free.theta - theta_nat)) > math.radians(10.0)


def test_the_model_error_bound_covers_the_uncertainty_box():
    contact, kc, t, theta_des, theta_s = synthetic_knee()
    unc = UncertaintyConfig()
    bound = model_error_bound(kc, theta_s, unc, 32)
    samples = perturbed_cycle(kc, sample_box(unc, 2000, seed=11))
    error = np.abs(knee_torque(samples, theta_s)["torque"] - knee_torque(kc, theta_s)["torque"][None, :])
    assert np.max(error) <= bound * (1 + 1e-9)
    assert bound > 0.2 * np.max(np.abs(knee_torque(kc, theta_s)["torque"]))  # the box is not small
    narrow = dataclasses.replace(unc, k1_factor_low=1.0, k1_factor_high=1.0, k2_factor_low=1.0, k2_factor_high=1.0,
                                 arm_m=0.0, axial_load_fraction=0.0)
    assert model_error_bound(kc, theta_s, narrow, 8) < 1e-6  # no uncertainty, no error


def test_rho_is_sized_from_the_bound_and_tracks_every_corner():
    contact, kc, t, theta_des, theta_s = synthetic_knee()
    cfg = config(n_cycles=1, t_max_nm=math.inf)
    corners = corners_and_samples(cfg.uncertainty, 0)
    setup = prepare(t, theta_des, cfg, knee=kc, plant_knee=perturbed_cycle(kc, corners), inertia=INERTIA)
    assert setup.rho == pytest.approx(cfg.rho_nm + setup.model_bound + setup.stiffness_bound)
    assert setup.rho_disturbance == 12.68  # the paper's bound of d(t) stays the default
    d = default_disturbance(setup.t0 + setup.time, setup.period, cfg.disturbance, cfg.rho_nm, seeds=range(32), t0=setup.t0)
    sized = simulate_batch(setup, d)
    paper = simulate_batch(setup, d, rho=cfg.rho_nm)
    ok = lambda r: (np.degrees(r["max_abs_error_rad"]) <= cfg.max_error_deg) & (np.degrees(r["rms_error_rad"]) <= cfg.rms_error_deg)  # noqa: E731
    assert ok(sized).all()  # every corner of the box tracked with ρ from the bound
    assert not ok(paper).all()  # ρ = 12.68 N·m alone does not cover the knee's uncertainty
    assert np.max(sized["max_abs_error_rad"]) < 0.5 * np.max(paper["max_abs_error_rad"])


def _one_knee(kc: KneeCycle, p, i: int) -> KneeCycle:
    one = perturbed_cycle(kc, type(p)(*(np.atleast_1d(getattr(p, f.name)[i]) for f in dataclasses.fields(p))))
    return dataclasses.replace(one, **{k: getattr(one, k)[0] for k in ("delta_M", "delta_L", "r_MA", "r_LA", "F_axial", "M_add")},
                               K1=float(np.ravel(one.K1)[0]), K2=float(np.ravel(one.K2)[0]))


_CONTACT, _KC, _T, _THETA_DES, _ = synthetic_knee()
_CFG = config(n_cycles=1)
_SETUP = prepare(_T, _THETA_DES, _CFG, knee=_KC, inertia=INERTIA)
_CORNERS = corners_and_samples(_CFG.uncertainty, 0)
_PLANTS = [KneeFloat(knee_grid(_one_knee(_KC, _CORNERS, i), _SETUP.t0 + _SETUP.time)) for i in range(32)]


@settings(max_examples=300, deadline=None)
@given(st.integers(0, _SETUP.time.size - 1), st.integers(0, 31), st.floats(-1.0, 1.0), st.floats(-0.5, 0.5),
       st.floats(-_CFG.rho_nm, _CFG.rho_nm))
def test_lyapunov_decreases_outside_the_layer_for_every_corner_of_the_box(k, corner, e_frac, ed, d):
    """Appendix A's guarantee on the uncertain knee: V̇ ≤ −½XᵀQX outside the boundary layer for any
    corner plant, |d| ≤ rho_nm and |e| within the accepted error (what ρ was sized for)."""
    s, g = _SETUP, _SETUP.gains
    e = e_frac * math.radians(_CFG.max_error_deg)
    r0, r1, r2 = (float(x) for x in s.ref[:, k])
    sigma = ed + g.lam * e
    if abs(sigma) < s.boundary_layer:
        return
    theta, omega = r0 + e, r1 + ed
    command, _v = brace_command_float(theta, omega, r0, r1, r2, float(s.feedforward[k]), g, float(s.rho), float(s.boundary_layer))
    tau = _PLANTS[corner].step(k, theta, 0.0)[0]
    acc = (command + d + tau) / s.inertia.frontal
    X, Xdot = np.array([e, ed]), np.array([ed, acc - r2])
    assert lyapunov_rate(X, Xdot, g) <= -0.5 * X @ g.Q @ X + 1e-9


def test_tracking_margin_is_the_accepted_errors_torque():
    contact, kc, t, theta_des, theta_s = synthetic_knee()
    e = math.radians(0.1)
    margin = tracking_margin(kc, theta_s, e)
    change = np.abs(knee_torque(kc, theta_s + e)["torque"] - knee_torque(kc, theta_s)["torque"])
    assert margin >= np.max(change) and margin == pytest.approx(max(np.max(change), np.max(np.abs(
        knee_torque(kc, theta_s - e)["torque"] - knee_torque(kc, theta_s)["torque"]))))
    assert 0 < margin < 0.2 * np.max(knee_torque(kc, theta_s)["torque"])


def test_hinge_stop_has_one_source():
    contact, kc, t, theta_des, _ = synthetic_knee()
    r = control_stage(t, theta_des, config(n_cycles=1), hard_stop=0.05, t_max=1.0, disturbance=lambda tt: 12.0 + 0 * tt)
    assert r.hard_stop_rad == 0.05 and np.max(r.theta) == pytest.approx(0.05)
    default = control_stage(t, theta_des, config(n_cycles=1))
    from pipeline.model.brace import BraceConfig

    assert default.hard_stop_rad == BraceConfig().hard_stop
    assert control_stage(t, theta_des, config(n_cycles=1, hinge_stops=False)).hard_stop_rad == 0.0
    assert "hard_stop_rad" not in {f.name for f in dataclasses.fields(ControlConfig)}
    assert brace_inertia() is not None
