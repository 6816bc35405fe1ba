"""Saturation is respected at every step; the error does not grow with more torque authority."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.control import control_stage, torque_sweep
from pipeline.errors import UnloaderError
from control_inputs import config, cycle


def test_saturation_respected_at_every_step():
    time, theta_des = cycle()
    r = control_stage(time, theta_des, config(n_cycles=1), t_max=10.0)  # below max |d|: saturates
    assert np.max(np.abs(r.torque)) <= 10.0
    assert np.array_equal(r.torque, np.clip(r.torque_command, -10.0, 10.0))
    saturated = np.abs(r.torque_command) > 10.0
    assert saturated.any() and r.saturated_time_s == saturated.sum() / r.sample_rate_hz
    assert not r.accepted  # 10 N·m cannot hold an 11 N·m strap torque


def test_error_non_increasing_with_t_max():
    time, theta_des = cycle()
    levels = np.arange(11.0, 14.01, 0.25)
    s = torque_sweep(time, theta_des, config(n_cycles=1), levels, tol=0.05, method="numpy")
    assert np.all(np.diff(s.max_abs_error_rad) <= 1e-12)
    assert np.all(np.diff(s.rms_error_rad) <= 1e-12)
    assert np.all(np.diff(s.saturated_time_s) <= 1e-12)
    assert not s.accepted[0] and s.accepted[-1]
    # the bisection lands between the last failing and the first passing level
    first_pass = levels[np.argmax(s.accepted)]
    assert first_pass - 0.25 - 0.05 <= s.smallest_t_max_nm <= first_pass + 1e-9
    assert s.verified_above


def test_paper_sweep_and_the_smallest_acceptable_torque():
    time, theta_des = cycle()
    cfg = config(n_cycles=2)
    s = torque_sweep(time, theta_des, cfg, tol=0.05)
    assert s.t_max_nm.tolist() == [20.0, 25.0, 27.4, 27.5, 27.6, 28.0]
    assert s.accepted.all()  # our plant needs far less than the paper's 27.6 N·m
    # the floor is the disturbance: no T_max below max|d| can hold the femur on θ_des
    assert 0.95 * 11.0 < s.smallest_t_max_nm < s.unsaturated_peak_nm < 20.0
    below = control_stage(time, theta_des, cfg, t_max=s.smallest_t_max_nm - 0.1)
    at = control_stage(time, theta_des, cfg, t_max=s.smallest_t_max_nm)
    assert at.accepted and not below.accepted
    assert math.degrees(at.max_abs_error_rad) <= cfg.max_error_deg


def test_hard_stops_hold_the_hinge_at_4_degrees():
    time, theta_des = cycle()
    r = control_stage(time, theta_des, config(n_cycles=1), t_max=5.0)  # far too weak: d pushes to the stop
    stop = r.theta.max()
    assert stop == pytest.approx(math.radians(4.0), abs=1e-12)
    assert r.hard_stop_time_s > 0.1
    free = control_stage(time, theta_des, config(n_cycles=1, hinge_stops=False), t_max=5.0)
    assert free.theta.max() > math.radians(10.0) and free.hard_stop_time_s == 0.0
    assert control_stage(time, theta_des, config(n_cycles=1)).hard_stop_time_s == 0.0


def test_desired_angle_beyond_the_stops_is_refused():
    time, theta_des = cycle()
    with pytest.raises(UnloaderError, match="hard stops"):
        control_stage(time, theta_des + math.radians(2.0), config(n_cycles=1))
