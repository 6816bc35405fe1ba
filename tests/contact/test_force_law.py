"""Two-layer contact law (paper Eq. 2): closed forms, continuity, inverse, damping."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.contact import ContactConfig, contact_force, elastic_force, healthy_penetration, penetration_from_force
from pipeline.errors import UnloaderError

CFG = ContactConfig()


def test_default_critical_depth_is_75_percent_oa_of_2mm():
    assert CFG.h_s1 == pytest.approx(0.5e-3)
    assert ContactConfig(oa_fraction=0.5).h_s1 == pytest.approx(1.0e-3)
    assert ContactConfig(h_s1_m=0.3e-3).h_s1 == pytest.approx(0.3e-3)


def test_closed_form_in_each_layer():
    h = CFG.h_s1
    assert elastic_force(0.3e-3, CFG) == pytest.approx(CFG.K1 * 0.3e-3**1.5)
    assert elastic_force(0.7e-3, CFG) == pytest.approx(CFG.K1 * h**1.5 + CFG.K2 * (0.2e-3) ** 1.5)


def test_no_contact_gives_zero_force():
    assert np.all(elastic_force([-1e-3, 0.0], CFG) == 0.0)
    assert np.all(contact_force([-1e-3, 0.0], [-1.0, 1.0], CFG) == 0.0)
    assert np.all(penetration_from_force([-10.0, 0.0], CFG) == 0.0)


def test_continuous_and_monotone_across_the_layer_boundary():
    h = CFG.h_s1
    eps = 1e-12
    below, at, above = elastic_force([h - eps, h, h + eps], CFG)
    assert above - below < 1e-3  # N: no jump at h_s1
    assert below < at < above
    d = np.linspace(0, 3 * h, 3001)
    assert np.all(np.diff(elastic_force(d, CFG)) > 0)
    # the inverse is continuous at the layer's capacity too
    cap = CFG.K1 * h**1.5
    assert penetration_from_force(cap * (1 + 1e-12), CFG) == pytest.approx(h, rel=1e-6)


def test_bone_layer_is_much_stiffer():
    h = CFG.h_s1
    slope_cartilage = (elastic_force(h, CFG) - elastic_force(h - 1e-5, CFG)) / 1e-5
    slope_bone = (elastic_force(h + 1e-4, CFG) - elastic_force(h + 0.9e-4, CFG)) / 1e-5
    assert slope_bone > 3 * slope_cartilage


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=0.0, max_value=2.0e-3), st.floats(min_value=0.1e-3, max_value=2.0e-3))
def test_inverse_round_trip_depth(delta, h):
    back = penetration_from_force(elastic_force(delta, CFG, h), CFG, h)
    assert back == pytest.approx(delta, rel=1e-9, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=0.0, max_value=1.0e4))
def test_inverse_round_trip_force(force):
    assert elastic_force(penetration_from_force(force, CFG), CFG) == pytest.approx(force, rel=1e-9, abs=1e-9)


def test_hunt_crossley_damping():
    d = 0.4e-3
    f0 = elastic_force(d, CFG)
    assert contact_force(d, 0.1, CFG) == pytest.approx(f0 * (1 + 1.5 * CFG.alpha * 0.1))
    assert contact_force(d, -0.1, CFG) < f0  # unloading: less force
    assert contact_force(d, -1e3, CFG) == 0.0  # never pulls
    assert contact_force(0.0, 1.0, CFG) == 0.0  # damping vanishes at first touch


def test_healthy_knee_penetrates_less_than_the_oa_knee_only_in_bone_contact():
    forces = np.array([500.0, 3000.0])
    d_oa = penetration_from_force(forces, CFG)
    d_h = healthy_penetration(forces, CFG)
    assert d_h[0] == pytest.approx(d_oa[0])  # both within cartilage: same law
    assert d_h[1] > CFG.h_s1 and d_oa[1] < d_h[1]  # OA: stiff bone layer beyond h_s1
    assert d_h[1] == pytest.approx((3000.0 / CFG.K1) ** (2 / 3))


def test_default_depths_match_the_papers_order_of_magnitude():
    """2-4 BW (72.6 kg) on one compartment: fractions of a mm, bone contact for the OA knee."""
    bw = 72.6 * 9.80665
    d = penetration_from_force(np.array([2.0, 3.0, 4.0]) * bw, CFG)
    assert np.all((d > 0.5e-3) & (d < 1.0e-3))
    assert np.all(healthy_penetration(np.array([2.0, 4.0]) * bw, CFG) < 1.5e-3)


@pytest.mark.parametrize("kwargs", [{"K1": 0.0}, {"oa_fraction": 1.0}, {"arms": "cad"}, {"alpha": -1.0}, {"h_s1_m": -1e-3}])
def test_bad_parameters_are_user_errors(kwargs):
    with pytest.raises(UnloaderError):
        ContactConfig(**kwargs)
