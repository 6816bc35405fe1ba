"""Altered depths and loads after the separation: the two total-load treatments."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.contact import ContactConfig, contact_stage, elastic_force
from pipeline.unloading import altered_loads, contact_moment

T = np.linspace(0.0, 1.0, 11)
F = 1500.0 + 1000.0 * np.sin(np.pi * T)
M = 0.012 * F


@pytest.fixture(scope="module")
def contact():
    return contact_stage(T, F, M)


def test_zero_separation_reproduces_the_unbraced_state(contact):
    for mode in ("conserved", "law"):
        out = altered_loads(contact, np.zeros_like(T), mode)
        np.testing.assert_allclose(out["MCF"], contact.MCF, rtol=1e-9)
        np.testing.assert_allclose(out["LCF"], contact.LCF, rtol=1e-9)


def test_law_mode_is_the_papers_literal_form(contact):
    theta = np.full_like(T, np.deg2rad(0.5))
    out = altered_loads(contact, theta, "law")
    cfg = contact.config
    np.testing.assert_allclose(out["MCF"], elastic_force(contact.delta_M - theta * 0.02, cfg, cfg.h_s1))
    np.testing.assert_allclose(out["LCF"], elastic_force(contact.delta_L + theta * 0.02, cfg, cfg.h_lateral))
    assert np.all(out["MCF"] + out["LCF"] < F)  # the literal form loses axial load here


def test_conserved_mode_keeps_the_total_and_shifts_load_laterally(contact):
    theta = np.full_like(T, np.deg2rad(1.0))
    out = altered_loads(contact, theta, "conserved")
    np.testing.assert_allclose(out["MCF"] + out["LCF"], F, rtol=1e-9)
    assert np.all(out["MCF"] < contact.MCF) and np.all(out["LCF"] > contact.LCF)
    # the femur rotates rigidly: the depth difference changes by θ (r_MA + r_LA)
    np.testing.assert_allclose(
        (out["delta_L"] - out["delta_M"]) - (contact.delta_L - contact.delta_M), theta * 0.04, rtol=1e-9
    )


def test_more_separation_unloads_more(contact):
    mcf = [altered_loads(contact, np.full_like(T, np.deg2rad(a)))["MCF"][5] for a in (0.0, 0.5, 1.0, 2.0)]
    assert np.all(np.diff(mcf) < 0)


def test_lift_off_on_one_side():
    c = contact_stage([0.0], [1000.0], [30.0])  # |M| > F r: lateral lift-off
    assert c.LCF[0] == 0 and c.delta_L[0] == 0
    out = altered_loads(c, np.deg2rad([1.0]))
    assert out["LCF"][0] > 0 and out["MCF"][0] + out["LCF"][0] == pytest.approx(1000.0 + c.tissue_force[0])  # tissue 250 N


def test_contact_moment_sign():
    assert contact_moment(1000.0, 500.0, 0.02, 0.02) == pytest.approx(10.0)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(
    st.floats(min_value=50.0, max_value=4000.0),
    st.floats(min_value=-60.0, max_value=80.0),
    st.floats(min_value=0.0, max_value=4.0),
)
def test_conserved_total_for_any_load_and_angle(F_axial, M_add, theta_deg):
    c = contact_stage([0.0], [F_axial], [M_add])
    out = altered_loads(c, np.deg2rad([theta_deg]))
    # the condyles' total: F_axial, plus the soft-tissue tension where one has lifted off
    assert out["MCF"][0] + out["LCF"][0] == pytest.approx(F_axial + abs(c.tissue_force[0]), rel=1e-9)
    assert out["MCF"][0] <= c.MCF[0] + 1e-6 and out["LCF"][0] >= c.LCF[0] - 1e-6
