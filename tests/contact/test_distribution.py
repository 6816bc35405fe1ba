"""Medial/lateral distribution by frontal force and moment balance; arms from contact points."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.contact import arms_from_contact_points, contact_stage, distribute, frontal_balance
from pipeline.errors import UnloaderError


def test_symmetric_load_splits_equally():
    med, lat = distribute([1000.0, 2500.0], [0.0, 0.0], 0.02, 0.02)
    np.testing.assert_allclose(med, [500.0, 1250.0])
    np.testing.assert_allclose(lat, [500.0, 1250.0])


def test_pure_moment_shifts_load_by_m_over_arm_sum():
    med0, lat0 = distribute(2000.0, 0.0, 0.018, 0.022)
    med, lat = distribute(2000.0, 8.0, 0.018, 0.022)
    assert med - med0 == pytest.approx(8.0 / 0.040)
    assert lat0 - lat == pytest.approx(8.0 / 0.040)
    assert med0 == pytest.approx(2000.0 * 0.022 / 0.040)  # unequal arms: the nearer condyle carries more


@settings(max_examples=100, deadline=None)
@given(
    st.floats(min_value=1.0, max_value=5000.0),
    st.floats(min_value=-60.0, max_value=60.0),
    st.floats(min_value=0.01, max_value=0.03),
    st.floats(min_value=0.01, max_value=0.03),
)
def test_balance_holds_with_or_without_lift_off(F, M, r_m, r_l):
    """Force and moment balance on every load: contact forces minus tissue tension = F, and
    MCF r_MA − LCF r_LA + tissue moment = M_add (nothing dropped at lift-off)."""
    b = frontal_balance(F, M, r_m, r_l)
    med, lat = distribute(F, M, r_m, r_l)
    assert med == b.medial and lat == b.lateral
    assert med >= 0 and lat >= 0
    assert med + lat - abs(b.tissue_force) == pytest.approx(F)
    assert med * r_m - lat * r_l + b.tissue_moment == pytest.approx(M, abs=1e-9)
    if med > 0 and lat > 0:
        assert b.tissue_force == 0 and abs(b.tissue_moment) < 1e-9
    else:  # lift-off: the tissue opposite the loaded condyle pulls, at its arm
        assert b.tissue_moment == pytest.approx(b.tissue_force * (r_l if lat == 0 else r_m), rel=1e-9)
        assert abs(b.tissue_force) < 1e-6 or np.sign(b.tissue_force) == np.sign(M)


def test_lift_off_moves_the_load_and_the_tissue_tension_to_the_other_side():
    """Schipplein & Andriacchi 1991: |M| > F r lifts one condyle; the opposite collateral tissue
    carries T = (|M| − F r)/(r_MA + r_LA) = (30 − 20)/0.04 = 250 N, the loaded side F + T."""
    b = frontal_balance([1000.0, 1000.0], [30.0, -30.0], 0.02, 0.02)
    np.testing.assert_allclose(b.medial, [1250.0, 0.0])
    np.testing.assert_allclose(b.lateral, [0.0, 1250.0])
    np.testing.assert_allclose(b.tissue_force, [250.0, -250.0])
    np.testing.assert_allclose(b.tissue_moment, [5.0, -5.0])


def test_distracted_knee_leaves_the_moment_to_the_tissue():
    b = frontal_balance([-50.0, 0.0], [3.0, -2.0], 0.02, 0.02)
    np.testing.assert_allclose(b.medial, 0.0)
    np.testing.assert_allclose(b.lateral, 0.0)
    np.testing.assert_allclose(b.tissue_moment, [3.0, -2.0])


def test_tissue_arm_other_than_the_condyle_arm():
    b = frontal_balance(1000.0, 30.0, 0.02, 0.02, r_tissue_lateral=0.03)  # T = 10/(0.02 + 0.03) = 200 N
    assert float(b.tissue_force) == pytest.approx(200.0) and float(b.medial) == pytest.approx(1200.0)
    assert float(b.medial) * 0.02 + float(b.tissue_force) * 0.03 == pytest.approx(30.0)


def test_per_frame_arms():
    med, lat = distribute([1000.0, 1000.0], [0.0, 0.0], [0.02, 0.01], [0.02, 0.03])
    np.testing.assert_allclose(med, [500.0, 750.0])


def test_non_positive_arm_is_a_user_error():
    with pytest.raises(UnloaderError):
        distribute(1000.0, 0.0, 0.0, 0.02)


def test_arms_from_contact_points_closed_form():
    rot = np.deg2rad(30.0)  # medio-lateral axis rotated in the transverse plane
    axis = np.array([np.sin(rot), 0.0, np.cos(rot)])
    knee = np.array([0.01, -0.40, 0.005])
    medial = knee - 0.017 * axis + np.array([0.0, -0.02, 0.0])  # vertical offsets do not count
    lateral = knee + 0.023 * axis + 0.004 * np.array([np.cos(rot), 0.0, -np.sin(rot)])  # nor A-P ones
    r_m, r_l = arms_from_contact_points(medial, lateral, knee, 5.0 * axis)
    assert r_m == pytest.approx(0.017)
    assert r_l == pytest.approx(0.023)


def test_arms_per_frame_and_wrong_side():
    knee = np.zeros((2, 3))
    r_m, r_l = arms_from_contact_points([[0, 0, -0.02], [0, 0, -0.015]], [[0, 0, 0.02], [0, 0, 0.025]], knee, [0, 0, 1])
    np.testing.assert_allclose(r_m, [0.02, 0.015])
    np.testing.assert_allclose(r_l, [0.02, 0.025])
    with pytest.raises(UnloaderError):
        arms_from_contact_points([0, 0, 0.01], [0, 0, 0.02], [0, 0, 0], [0, 0, 1])


def test_stage_with_mesh_arms_needs_them():
    from pipeline.contact import ContactConfig

    with pytest.raises(UnloaderError):
        contact_stage([0.0], [1000.0], [0.0], ContactConfig(arms="mesh"))
    res = contact_stage([0.0], [1000.0], [0.0], ContactConfig(arms="mesh"), r_MA=[0.01], r_LA=[0.03])
    assert res.MCF[0] == pytest.approx(750.0)
    assert res.sources["arms"] == "per-frame arms"


def test_no_frontal_moment_is_dropped_on_subject01(s01_contact):
    """OpenSim JointReaction fy and mx (71 N·m) with 40-mm arms: the lateral condyle lifts off
    in late stance; every frame, MCF r_MA − LCF r_LA + tissue moment = M_add, and the tissue
    moment is reported. The old clamp (MCF = F) dropped M − F r_MA, up to 10.8 N·m (the issue's
    figure); the tissue tension T = that/(r_MA + r_LA) carries T r_LA = 5.4 N·m of it and loads the
    medial side with T, whose moment T r_MA is the rest."""
    c = s01_contact
    np.testing.assert_allclose(c.MCF * c.r_MA - c.LCF * c.r_LA + c.tissue_moment, c.M_add, atol=1e-9)
    lifted = (c.LCF == 0) & (c.F_axial > 0)
    assert lifted.sum() > 5
    assert np.all(c.tissue_force[lifted] > 0) and np.all(c.tissue_force[~lifted & (c.MCF > 0)] == 0)
    dropped_before = np.where(lifted, c.M_add - c.F_axial * c.r_MA, 0.0)
    assert float(np.max(dropped_before)) == pytest.approx(10.8, abs=0.1)
    np.testing.assert_allclose(c.tissue_moment[lifted], (dropped_before * c.r_LA / (c.r_MA + c.r_LA))[lifted])
    assert float(np.max(c.tissue_moment)) == pytest.approx(5.42, abs=0.01)
