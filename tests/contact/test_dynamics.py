"""Femur axial forward dynamics vs the quasi-static inverse of the force law."""

from __future__ import annotations

import numpy as np

from pipeline.contact import ContactConfig, penetration_dynamic, penetration_from_force

CFG = ContactConfig()
BW = 72.6 * 9.80665


def gait_like_load(t, stride=1.1):
    """Double-humped stance load (peaks 1.6 and 3.2 BW) over a 60 % stance, 0.15 BW floor, N."""
    phase = np.mod(t / stride, 1.0)
    stance = np.clip(phase / 0.6, 0.0, 1.0)
    humps = 1.6 * np.exp(-((stance - 0.25) / 0.12) ** 2) + 3.2 * np.exp(-((stance - 0.75) / 0.12) ** 2)
    return (0.15 + humps * (phase < 0.6)) * BW


def test_dynamic_agrees_with_quasi_static_at_gait_frequencies():
    """Tolerance: 2 % of the peak depth, over two strides sampled at 100 Hz (peaks cross h_s1)."""
    t = np.arange(0.0, 2.2, 0.01)
    load = gait_like_load(t)
    qs = penetration_from_force(load, CFG)
    dyn = penetration_dynamic(t, load, CFG)
    assert qs.max() > CFG.h_s1  # the test covers both layers
    assert np.max(np.abs(dyn - qs)) < 0.02 * qs.max()


def test_dynamics_is_not_quasi_static_for_a_fast_load():
    """Control: a 300 Hz load, above the contact's natural frequency, makes the two differ."""
    t = np.arange(0.0, 0.05, 1e-4)
    load = 1000.0 + 800.0 * np.sin(2 * np.pi * 300.0 * t)
    qs = penetration_from_force(load, CFG)
    dyn = penetration_dynamic(t, load, CFG)
    assert np.max(np.abs(dyn - qs)) > 0.2 * qs.max()


def test_stage_dynamic_option_matches_quasi_static():
    from pipeline.contact import contact_stage

    t = np.arange(0.0, 1.1, 0.01)
    F = gait_like_load(t) * 1.5
    qs = contact_stage(t, F, 0.005 * F)
    dyn = contact_stage(t, F, 0.005 * F, ContactConfig(penetration="dynamic"))
    assert np.max(np.abs(dyn.delta_M - qs.delta_M)) < 0.02 * qs.delta_M.max()
    assert np.max(np.abs(dyn.delta_L - qs.delta_L)) < 0.02 * qs.delta_L.max()


def test_lift_off_intervals_have_zero_depth_and_restart():
    t = np.arange(0.0, 0.6, 0.01)
    load = np.where((t > 0.2) & (t < 0.35), 0.0, 800.0 + 400.0 * np.sin(2 * np.pi * t))
    dyn = penetration_dynamic(t, load, CFG)
    assert np.all(dyn[load == 0] == 0.0)
    qs = penetration_from_force(load, CFG)
    assert np.max(np.abs(dyn - qs)) < 0.02 * qs.max()


def test_subject01_dynamic_within_3_percent_of_peak(s01_contact):
    """On the real trial (60 Hz, lift-offs on both sides) measured 1.7 % medial, 1.1 % lateral."""
    from pipeline.contact import contact_stage

    c = s01_contact
    dyn = contact_stage(c.time, c.F_axial, c.M_add, ContactConfig(penetration="dynamic"))
    assert np.max(np.abs(dyn.delta_M - c.delta_M)) < 0.03 * c.delta_M.max()
    assert np.max(np.abs(dyn.delta_L - c.delta_L)) < 0.03 * c.delta_L.max()
