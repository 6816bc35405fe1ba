"""MCF peaks, the paper's cases, the smallest correction, Table 1 rows, and the normative curve."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.contact import contact_stage
from pipeline.contact import G
from pipeline.errors import UnloaderError
from pipeline.unloading import (
    PAPER_TABLE1,
    UnloadingConfig,
    evaluate_case,
    load_normative_adduction,
    mcf_peaks,
    normative_adduction_angle,
    table1_rows,
    unloading_stage,
)

T = np.linspace(0.0, 1.0, 101)
F = 300 + 1500 * np.exp(-((T - 0.25) / 0.08) ** 2) + 2200 * np.exp(-((T - 0.7) / 0.08) ** 2)
MASS = 72.6


@pytest.fixture(scope="module")
def result():
    return unloading_stage(contact_stage(T, F, 0.008 * F), np.deg2rad(2.0) * np.ones_like(T), body_mass=MASS)


def test_mcf_peaks_finds_both_humps():
    assert mcf_peaks(T, F) == (25, 70)
    single = np.exp(-((T - 0.5) / 0.1) ** 2)
    assert mcf_peaks(T, single) == (50, 50)
    with pytest.raises(UnloaderError):
        mcf_peaks(T, np.zeros_like(T))


def test_unbraced_case_has_medial_bone_contact_and_nothing_changes(result):
    unbraced = result.cases["unbraced"]
    assert unbraced.bone_contact_medial.any() and not unbraced.meets_medial
    np.testing.assert_allclose(unbraced.medial_unloading, 0.0, atol=1e-9)
    np.testing.assert_allclose(unbraced.abduction_torque, 0.0, atol=1e-9)


def test_cases_are_ordered_and_torque_matches_moment_change(result):
    peaks = [result.cases[f"case{k}"].peak_separation_deg for k in (1, 2, 3)]
    assert peaks == pytest.approx([0.4, 1.7, 2.2])
    unloading = [result.cases[f"case{k}"].medial_unloading[1] for k in (1, 2, 3)]
    assert unloading[0] < unloading[1] <= unloading[2] <= F.max()  # at most the whole medial load
    case = result.cases["case2"]
    # conserved total: the lateral side gains what the medial side loses
    np.testing.assert_allclose(case.lateral_overloading, case.medial_unloading, rtol=1e-6)
    # equal 20-mm arms: T = ΔMCF r + ΔLCF r = 2 r ΔMCF
    i = result.peaks[1]
    assert case.abduction_torque[i] == pytest.approx(0.04 * case.medial_unloading[1], rel=1e-6)


def test_chosen_correction_is_the_smallest_meeting_the_medial_limit(result):
    chosen = result.chosen
    assert chosen is not None and chosen.meets_medial and chosen.meets_lateral
    c = contact_stage(T, F, 0.008 * F)
    cfg = UnloadingConfig()
    just_below = evaluate_case(
        c, result.adduction_angle, result.profile, chosen.peak_separation - np.deg2rad(0.01), "x", cfg, MASS * G, result.peaks
    )
    assert not just_below.meets_medial
    np.testing.assert_allclose(result.theta_des, result.adduction_angle - chosen.theta_s)


def test_no_correction_meets_a_tight_lateral_limit():
    c = contact_stage(T, F, 0.008 * F)
    res = unloading_stage(c, np.zeros_like(T), UnloadingConfig(lateral_max_force_bw=1.0), body_mass=MASS)
    assert res.chosen is None
    assert "no correction meets both" in res.message and "LCF" in res.message
    assert res.medial_minimum.meets_medial


def test_table1_rows_carry_the_papers_numbers(result):
    rows = {r["case"]: r for r in table1_rows(result, MASS)}
    assert rows["case2"]["paper_medial_unloading_bw"] == PAPER_TABLE1["case2"]["medial_unloading_bw"] == 1.18
    assert rows["case1"]["paper_abduction_torque_nm_per_kg"] == 0.25
    bw = MASS * G
    assert rows["case2"]["medial_unloading_bw"] == pytest.approx(result.cases["case2"].medial_unloading[1] / bw)
    assert rows["case2"]["abduction_torque_nm_per_kg"] == pytest.approx(result.cases["case2"].peak_abduction_torque / MASS)
    assert rows["unbraced"]["medial_bone_contact"] and not rows["chosen" if result.chosen else "medial_min"]["medial_bone_contact"]


def test_bad_inputs_are_user_errors():
    c = contact_stage(T, F, 0.0 * F)
    with pytest.raises(UnloaderError):
        unloading_stage(c, np.zeros(3), body_mass=MASS)
    with pytest.raises(UnloaderError):
        unloading_stage(c, np.zeros_like(T), body_mass=0.0)
    with pytest.raises(UnloaderError):
        UnloadingConfig(total_load="none")


def test_normative_curve_is_lenhart_knee_add_r():
    pct, ang = load_normative_adduction()
    assert pct[0] == 0 and pct[-1] == 100 and len(pct) == 101
    assert np.rad2deg(ang[0]) == pytest.approx(-3.2229, abs=1e-3)  # knee_add_r at 1.26 s (interpolated)
    assert -4.0 < np.rad2deg(ang).min() < -3.0 and 3.0 < np.rad2deg(ang).max() < 4.0
    a = normative_adduction_angle([0.5, 1.5, 1.0], heel_strike=0.5, stride_time=1.0)
    assert a[0] == pytest.approx(a[1]) and a[2] == pytest.approx(np.interp(50, pct, ang))


def test_message_explains_an_axial_load_beyond_the_budget(s01_unloading):
    """subject01: 4.39 BW axial peak > 894 N medial capacity + 3 BW lateral limit."""
    assert s01_unloading.chosen is None
    assert "no rotation can" in s01_unloading.message
    assert s01_unloading.medial_minimum.meets_medial
    np.testing.assert_allclose(s01_unloading.theta_des, s01_unloading.adduction_angle - s01_unloading.medial_minimum.theta_s)


def test_only_a_correction_meeting_both_limits_is_named_chosen(s01_unloading, tmp_path):
    """subject01: no correction meets both limits, so nothing is called 'chosen' (not in the HDF5 either)."""
    import h5py

    from pipeline.contact import contact_stage
    from pipeline.results import write_results
    from pipeline.unloading import unloading_stage

    assert s01_unloading.chosen is None
    assert s01_unloading.medial_minimum.name == "medial_minimum"
    path = write_results(tmp_path / "u.h5", {"unloading": s01_unloading}, trial="t", config_toml="", inputs={})
    with h5py.File(path, "r") as h5:
        assert h5["unloading"].attrs["chosen"] == "__none__"
        assert h5["unloading/medial_minimum"].attrs["name"] == "medial_minimum"
    t = np.linspace(0, 1, 101)
    F = 1800 * np.sin(np.pi * t) ** 2 + 50
    met = unloading_stage(contact_stage(t, F, 0.012 * F), np.zeros(101), body_mass=70.0)
    assert met.chosen is not None and met.chosen.name == "chosen" and met.medial_minimum.name == "medial_minimum"
    assert met.chosen.peak_separation == met.medial_minimum.peak_separation
