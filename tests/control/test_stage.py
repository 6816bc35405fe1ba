"""The control stage as a whole: golden regression, inputs, outputs and their checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from regression import Quantity, check_golden

from pipeline.control import (
    BraceInertia, ControlConfig, ControlResult, PeriodicSignal, brace_inertia, build_frontal_model,
    control_stage, default_disturbance, disturbance_shape,
)
from pipeline.errors import UnloaderError
from control_inputs import config, cycle, zero


def test_stage_regression_synthetic_cycle(update_golden):
    # The controller alone on a SYNTHETIC θ_des (synthetic_desired_kaa, 1.1 s cycle), segment
    # inertia, default config, disturbance seed 0; subject01's pipeline run is regressed in
    # test_stage_regression_subject01_walk1 below.
    time, theta_des = cycle()
    r = control_stage(time, theta_des, ControlConfig(inertia_source="segments"))
    t = r.time
    check_golden(
        "synthetic_cycle",
        "control",
        {
            "theta_des": Quantity(t, r.theta_des, atol=1e-9, unit="rad"),
            "theta": Quantity(t, r.theta, atol=1e-7, unit="rad"),
            "error": Quantity(t, r.error, atol=1e-7, unit="rad", time_atol=0.01),
            "torque": Quantity(t, r.torque, atol=1e-3, unit="N·m", time_atol=0.01),
            "disturbance": Quantity(t, r.disturbance, atol=1e-9, unit="N·m", time_atol=0.01),
            "max_abs_error": Quantity(None, np.array([r.max_abs_error_rad]), atol=1e-7, unit="rad"),
            "rms_error": Quantity(None, np.array([r.rms_error_rad]), atol=1e-7, unit="rad"),
        },
        obtained_by=(
            "pipeline.control.control_stage, Pinocchio 4.1 ABA, semi-implicit Euler at 2 kHz, 3 cycles, default "
            "ControlConfig (8 Hz, zeta 1, rho 12.68 N·m, boundary layer 0.05 rad/s, T_max 27.6 N·m), default "
            "disturbance seed 0, on the SYNTHETIC theta_des of synthetic_desired_kaa (1.1 s cycle), not yet "
            "the unloading stage's theta_des; values reviewed: max|e| 0.050 deg, RMS 0.034 deg, peak |T| 12.9 N·m"
        ),
        update=update_golden,
    )


def test_stage_regression_subject01_walk1(update_golden):
    from pipeline.config import default_config
    from pipeline.job import compute_stages, shipped_spec

    stages = compute_stages(shipped_spec("subject01_walk1"), default_config()).stages
    r, sweep = stages["control"], stages["control_sweep"]
    t = r.time
    check_golden(
        "subject01_walk1",
        "control",
        {
            "theta_des": Quantity(t, r.theta_des, atol=1e-6, unit="rad", time_atol=0.01),
            "theta": Quantity(t, r.theta, atol=1e-6, unit="rad", time_atol=0.01),
            "error": Quantity(t, r.error, atol=1e-6, unit="rad", time_atol=0.05),
            "torque": Quantity(t, r.torque, atol=0.05, unit="N·m", time_atol=0.05),
            "nonlinear": Quantity(t, r.nonlinear, atol=0.01, unit="N·m", time_atol=0.05),
            "max_abs_error": Quantity(None, np.array([r.max_abs_error_rad]), atol=1e-6, unit="rad"),
            "smallest_t_max": Quantity(None, np.array([sweep.smallest_t_max_nm]), atol=0.2, unit="N·m"),
            "MCF": Quantity(t, r.MCF, atol=1.0, unit="N", time_atol=0.05),
        },
        obtained_by=(
            "pipeline.job.compute_stages on the shipped subject01_walk1 with the default config (F_axial: the "
            "muscle-group estimate, peak 3.84 BW total, 2.43 BW medial): theta_des from "
            "the unloading stage (chosen correction 0.38 deg, meeting both limits, on the normative adduction curve, 6 Hz "
            "periodic low-pass), femur + upper-cuff inertia from the Pinocchio model (I_frontal 0.74 kg m^2), "
            "omega_eta/zeta from the femur kinematics, disturbance seed 0, KNEE-COUPLED plant (issue #12: the "
            "compartment contact moment of Eq. 2 under the axial load, conserved total, ligament 5 N·m/deg); "
            "reviewed: at the paper's T_max 27.6 N·m the brace saturates (max|e| 0.29 deg, not accepted); "
            "required T_max 46.3 N·m against a 43.5 N·m contact-moment change of the correction"
        ),
        update=update_golden,
    )


def test_result_fields_and_units():
    time, theta_des = cycle()
    r = control_stage(time, theta_des, config(n_cycles=3))
    n = int(round(3 * 1.1 * 2000))
    for name in ("time", "theta_des", "theta", "error", "torque_command", "torque", "robust", "disturbance"):
        assert getattr(r, name).shape == (n,), name
    assert np.allclose(np.diff(r.time), 1 / 2000)
    assert np.allclose(r.error, r.theta - r.theta_des)
    assert r.max_abs_error_deg == pytest.approx(math.degrees(np.max(np.abs(r.error))))
    assert r.rms_error_rad == pytest.approx(np.sqrt(np.mean(r.error**2)))
    assert r.inertia == brace_inertia()
    assert "semi-implicit Euler" in r.integrator


def test_result_roundtrips_through_hdf5(tmp_path):
    from pipeline.results import read_stage, write_results

    time, theta_des = cycle()
    r = control_stage(time, theta_des, config(n_cycles=1))
    path = write_results(tmp_path / "t.h5", {"control": r}, trial="t", config_toml="", inputs={})
    back = read_stage(path, "control", ControlResult)
    assert np.array_equal(back.torque, r.torque) and back.accepted == r.accepted
    assert np.array_equal(back.gains.P, r.gains.P) and back.inertia == r.inertia


def test_desired_cycle_repeats_with_continuous_derivatives():
    time, theta_des = cycle()
    s = PeriodicSignal.fit(time, theta_des)
    joint = time[-1]
    for k in range(3):  # θ, θ̇, θ̈ continuous across the cycle joint
        left, right = s(joint - 1e-7, k), s(joint + 1e-7, k)
        assert abs(left - right) < 1e-4 * (1 + abs(left)), k
    assert np.allclose(s(time), theta_des)


def test_open_cycle_is_closed_by_a_ramp():
    time = np.linspace(0.0, 1.0, 50)
    values = np.sin(2 * np.pi * time) + 0.1 * time  # ends 0.1 above its start
    s = PeriodicSignal.fit(time, values)
    assert s.closure == pytest.approx(0.1)
    assert abs(s(0.0) - s(1.0)) < 1e-12


def test_gyroscopic_term_is_cancelled_by_the_controller():
    time, theta_des = cycle()
    cfg = config(n_cycles=1)
    w_eta, w_zeta = 2.0 * np.sin(2 * np.pi * time / 1.1), 6.0 * np.cos(2 * np.pi * time / 1.1)
    plain = control_stage(time, theta_des, cfg)
    gyro = control_stage(time, theta_des, cfg, omega_eta=w_eta, omega_zeta=w_zeta)
    assert np.max(np.abs(gyro.nonlinear)) > 0.7  # (I_bη − I_bζ) ω_η ω_ζ = −0.1285 · 2 · 6 · ½ ≈ 0.77 N·m
    assert np.allclose(gyro.theta, plain.theta, atol=1e-12)
    assert not np.allclose(gyro.torque, plain.torque, atol=0.5)  # the brace supplies it


def test_default_disturbance_shape_and_bound():
    cfg = ControlConfig()
    t = np.arange(0.0, 3.3, 0.0005)
    d = default_disturbance(t, 1.1, cfg.disturbance, cfg.rho_nm, seeds=range(50))
    assert np.max(np.abs(d)) <= cfg.rho_nm
    assert disturbance_shape(0.3 * 1.1, 1.1, cfg.disturbance) == pytest.approx(11.0)  # mid-stance
    assert disturbance_shape(0.8 * 1.1, 1.1, cfg.disturbance) == pytest.approx(5.9)  # swing
    assert np.abs(d - disturbance_shape(t, 1.1, cfg.disturbance)).max() <= cfg.disturbance.noise_nm + 1e-12
    alone = default_disturbance(t, 1.1, cfg.disturbance, cfg.rho_nm, seeds=[17])
    assert np.array_equal(alone[0], d[17])  # a seed's realisation does not depend on the batch


def test_user_disturbance_as_samples_and_bound_check():
    time, theta_des = cycle()
    cfg = config(n_cycles=1)
    samples = (np.array([0.0, 0.5, 1.1]), np.array([2.0, 8.0, 2.0]))
    r = control_stage(time, theta_des, cfg, disturbance=samples)
    assert r.disturbance[0] == pytest.approx(2.0) and np.max(r.disturbance) <= 8.0
    with pytest.raises(UnloaderError, match="beyond the bound"):
        control_stage(time, theta_des, cfg, disturbance=lambda t: 20.0 + 0 * t)


def test_bad_inputs_raise_unloader_error():
    time, theta_des = cycle()
    with pytest.raises(UnloaderError, match="strictly increasing"):
        control_stage(time[::-1], theta_des)
    with pytest.raises(UnloaderError, match="both omega"):
        control_stage(time, theta_des, omega_eta=np.zeros_like(time))
    with pytest.raises(UnloaderError, match="sample_rate_hz"):
        ControlConfig(sample_rate_hz=500.0)
    with pytest.raises(UnloaderError):
        BraceInertia(frontal=0.01, eta=0.01, zeta=0.01, mass=3.0, com_height=0.2)  # < m d²
    with pytest.raises(UnloaderError, match="method"):
        control_stage(time, theta_des, config(n_cycles=1), method="rk4")


def test_frontal_model_inertia_and_gravity():
    import pinocchio as pin

    inertia = brace_inertia()
    model = build_frontal_model(inertia, gravity=9.81)
    data = model.createData()
    q = np.array([0.05])
    assert pin.crba(model, data, q)[0, 0] == pytest.approx(inertia.frontal)
    g = pin.computeGeneralizedGravity(model, data, q)[0]
    assert g == pytest.approx(-inertia.mass * 9.81 * inertia.com_height * math.sin(0.05))  # inverted pendulum
    assert np.allclose(build_frontal_model(inertia).gravity.linear, 0.0)
    # with gravity included, the controller compensates it: tracking is as good as without
    time, theta_des = cycle()
    with_g = control_stage(time, theta_des, config(n_cycles=1, include_gravity=True), disturbance=zero)
    without = control_stage(time, theta_des, config(n_cycles=1), disturbance=zero)
    assert with_g.max_abs_error_rad == pytest.approx(without.max_abs_error_rad, rel=0.05)


def test_config_section_roundtrips_through_toml():
    import tomllib

    from pipeline.config import RunConfig, _apply, config_to_toml

    cfg = config(boundary_layer_rad_s=0.08)
    text = config_to_toml(RunConfig({"control": cfg}))
    assert "rho_nm = 12.68" in text and "[control.inertia]" in text
    assert _apply(ControlConfig(), tomllib.loads(text)["control"], where="[control]", file=None) == cfg
