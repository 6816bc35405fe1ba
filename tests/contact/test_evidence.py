"""Evidence for the compartment loads: each axial source × each arm choice on the shipped trials,
against OpenSim 4.6's static-optimisation JointReaction, OpenSim JAM's COMAK contact and the
published in-vivo ranges. Every number the README states is asserted here (tests/contact/contact_evidence.py)."""

from __future__ import annotations

import numpy as np
import pytest
from contact_evidence import AGREEMENT_CASES, REPO, agreement, contact_for, row, stance, trial_inputs

from pipeline.knee_compression import compression_from_dynamics
from pipeline.units import STANDARD_GRAVITY

# README table: (trial, axial, arms, M_add) -> total peak, medial 1st/2nd peak, lateral peak, lateral min in stance (BW)
TABLE = {
    ("subject01_walk1", "joint_reaction", "fixed40", "net"): (4.39, 1.69, 2.78, 1.61, 0.32),
    ("subject01_walk1", "joint_reaction", "mesh", "net"): (4.39, 1.66, 2.92, 1.47, 0.24),
    ("subject01_walk1", "estimate", "fixed40", "net"): (4.07, 1.73, 2.60, 1.49, 0.25),
    ("subject01_walk1", "estimate", "mesh", "net"): (4.07, 1.69, 2.73, 1.41, 0.18),
    ("subject01_walk1", "estimate", "mesh", "kam"): (4.07, 1.88, 2.56, 1.55, 0.18),
    ("subject01_walk1", "joint_reaction", "fixed40", "joint_reaction"): (4.39, 2.83, 4.70, 1.80, 0.00),
    ("lenhart2015_overground17", "estimate", "fixed40", "net"): (4.19, 2.76, 3.16, 1.51, 0.01),
    ("lenhart2015_overground17", "estimate", "mesh", "net"): (4.19, 2.51, 3.28, 1.36, 0.12),
    ("lenhart2015_overground17", "estimate", "mesh", "kam"): (4.19, 2.88, 3.44, 1.53, 0.00),
}


@pytest.mark.parametrize("key", list(TABLE), ids=["-".join(k) for k in TABLE])
def test_evidence_table_row(key):
    r = row(*key)
    total, m1, m2, lat, lat_min = TABLE[key]
    assert r.total_peak_bw == pytest.approx(total, abs=0.01)
    assert r.medial_peaks_bw == pytest.approx((m1, m2), abs=0.01)
    assert r.lateral_peak_bw == pytest.approx(lat, abs=0.01)
    assert r.lateral_min_stance_bw == pytest.approx(lat_min, abs=0.01)


def test_estimate_against_opensim_static_optimisation_jointreaction():
    """subject01 (Gait2354): the estimate follows OpenSim's SO JointReaction (r 0.975, RMSE 0.30 BW)
    and peaks 7 % below it (4.07 vs 4.39 BW), the side the in-vivo data lie on."""
    r = row("subject01_walk1", "estimate", "mesh")
    rmse, corr = r.total_vs_reference["opensim_so_jr"]
    assert corr >= 0.95 and rmse <= 0.40
    assert 0.80 * 4.39 < r.total_peak_bw < 4.39


def test_estimate_against_jam_comak():
    """lenhart2015 overground_17 vs JAM's COMAK (smith2019 knee, same trial): total r 0.97, RMSE
    0.55 BW (COMAK peaks at 4.64 BW, the estimate at 4.19); medial r 0.98, RMSE 0.43 BW; lateral
    r 0.82, RMSE 0.20 BW. The muscles' frontal moment (the iliotibial band's above all) keeps the
    lateral compartment loaded through stance (≥ 0.12 BW), which the net adduction moment alone
    does not (lift-off on 6 % of stance), for a medial RMSE of 0.43 against its 0.40 BW."""
    r = row("lenhart2015_overground17", "estimate", "mesh")
    rmse, corr = r.total_vs_reference["jam_comak"]
    assert corr >= 0.95 and rmse <= 0.60
    assert r.medial_vs_jam[1] >= 0.97 and r.medial_vs_jam[0] <= 0.45
    assert r.lateral_vs_jam[1] >= 0.72 and r.lateral_vs_jam[0] <= 0.25
    kam_only = row("lenhart2015_overground17", "estimate", "mesh", "kam")
    assert r.lateral_min_stance_bw >= 0.10 and kam_only.lateral_min_stance_bw <= 0.0
    assert r.lateral_vs_jam[0] <= kam_only.lateral_vs_jam[0]


@pytest.mark.parametrize("name", ["subject01_walk1", "lenhart2015_overground17"])
def test_estimate_has_two_peaks_a_valley_and_a_gastrocnemius_second_peak(name):
    """In-vivo curve shape (Kutzner et al. 2010): two peaks and a mid-stance valley; the second
    peak carries the gastrocnemius (≥ 20 % of the total there, ≥ 2.5× its force at the first: measured 2.8× on lenhart2015)."""
    from pipeline.compare import peak_pair

    spec, km, trial, dyn = trial_inputs(name)
    forces, _ = compression_from_dynamics(dyn, spec.side)
    st = stance(dyn.time, trial.events)
    F, gas = forces.F_axial[st], forces.gastrocnemius[st]
    i1, i2 = peak_pair(dyn.time[st], F)
    assert i2 > i1
    valley = np.min(F[i1 : i2 + 1])
    assert valley < 0.6 * min(F[i1], F[i2])
    assert gas[i2] >= 0.20 * F[i2] and gas[i2] >= 2.5 * gas[i1]


def test_lateral_loaded_through_stance_with_the_net_moment_not_with_jointreaction_mx():
    """subject01: with the net adduction moment the lateral compartment stays loaded through
    stance (≥ 0.18 BW) as measured in vivo; the 1-DOF knee's JointReaction mx (71 N·m, against a
    15 N·m net KAM) lifts it off for 43 % of stance and puts 74 % of the load medially."""
    for axial in ("joint_reaction", "estimate"):
        for arms in ("fixed40", "mesh"):
            r = row("subject01_walk1", axial, arms)
            assert r.lateral_lift_off_stance == 0 and r.lateral_min_stance_bw >= 0.18
    mx = row("subject01_walk1", "joint_reaction", "fixed40", "joint_reaction")
    assert mx.lateral_lift_off_stance == pytest.approx(0.43, abs=0.01)
    c = contact_for("subject01_walk1", "joint_reaction", "fixed40", "joint_reaction")
    assert np.max(c.M_add) == pytest.approx(71.4, abs=0.1)
    assert np.max(trial_inputs("subject01_walk1")[3].kam) == pytest.approx(15.0, abs=0.1)


def test_subject01_cannot_reach_the_in_vivo_range():
    """Why the default run's total exceeds 3.2 BW: at subject01's late-stance peak the internal
    knee flexor moment is 50.8 N·m (0.70 N·m/kg). Even with the largest knee-flexor arm in the
    literature (4 cm) and no co-contraction, the intersegmental force plus the flexor force needed
    exceeds 2.6 BW, the top of the in-vivo range; OpenSim's own SO JointReaction gives 4.39 BW."""
    spec, km, trial, dyn = trial_inputs("subject01_walk1")
    bw = spec.mass * STANDARD_GRAVITY
    late = dyn.time > 1.0
    i = np.flatnonzero(late)[np.argmin(dyn.kfm[late])]
    assert dyn.kfm[i] == pytest.approx(-50.8, abs=0.3)
    lower_bound = (-dyn.f_knee_tibia[i, 1] + abs(dyn.kfm[i]) / 0.04) / bw
    assert lower_bound > 2.6


def test_gait2392_static_optimisation_jointreaction_runs_high_too():
    """Gait2392's SO JointReaction on the same subject01 walk peaks at 4.26 BW (file level)."""
    from pipeline.opensim.storage import read_storage

    jr = read_storage(REPO / "datasets" / "gait2392" / "subject01_walk1_jr_knee_in_tibia.sto")
    assert float(np.max(-jr.column("knee_r_on_tibia_r_in_tibia_r_fy"))) / (72.6 * STANDARD_GRAVITY) == pytest.approx(4.26, abs=0.01)


def test_default_axial_source_is_the_one_nearer_the_in_vivo_range():
    """The shipped trials run from the estimate: on subject01 (default mesh arms) OpenSim's SO
    JointReaction of the generic model puts the medial peak at 2.92 BW and the total at 4.39 BW,
    the estimate at 2.73 and 4.07 BW: both above the in-vivo ranges (medial 1.2-2.6 BW: 60-80 % of
    2.2-2.6 BW total, Kutzner et al. 2010, Erhart et al. 2010), the estimate the nearer on both.
    Gait2392's SO JointReaction runs as high (4.26 BW, test above). A user's own JointReaction
    file is used when given (axial_source 'auto', tests/contact/test_knee_loads.py)."""
    from pipeline.contact import ContactConfig
    from pipeline.job import shipped_spec

    assert ContactConfig().axial_source == "auto" and ContactConfig().moment_source == "net"
    assert shipped_spec("subject01_walk1").joint_reaction is None
    jr, est = row("subject01_walk1", "joint_reaction", "mesh"), row("subject01_walk1", "estimate", "mesh")
    assert max(jr.medial_peaks_bw) > max(est.medial_peaks_bw) > 2.6
    assert 2.6 < est.total_peak_bw < jr.total_peak_bw


def test_fixed_split_distance_is_not_widened():
    """The fixed fallback stays 40 mm (TKA condyle centres 40-50 mm apart). A wider split lowers the
    medial share, and at 40 mm it is already below both references a wider one would move away
    from: JAM COMAK's regional forces (bias −4.8 %, test_contact_arms) and the in-vivo 60-80 %
    medial share: subject01 with the net moment and the muscles gives 55.6 % (40 mm) and 54.5 % (50 mm)."""
    from pipeline.contact import ContactConfig, contact_stage, knee_loads_from_trial

    assert ContactConfig().intercondylar_distance_m == pytest.approx(0.040)
    spec, km, trial, dyn = trial_inputs("subject01_walk1")
    st = None
    shares = []
    for d in (0.040, 0.050):
        cfg = ContactConfig(arms="fixed", intercondylar_distance_m=d)
        loads = knee_loads_from_trial(trial, side=spec.side, cfg=cfg, dynamics=dyn, tibia_body=km.knee.tibia_body)
        c = contact_stage(loads.time, loads.F_axial, loads.M_add, cfg)
        st = stance(c.time, trial.events) if st is None else st
        loaded = st & (c.MCF + c.LCF > 0)
        shares.append(float(np.mean(c.MCF[loaded] / (c.MCF[loaded] + c.LCF[loaded]))))
    assert shares[1] < shares[0] < 0.60, shares  # measured 0.556, 0.545 (the SO JointReaction force: the trial has its file, axial_source auto)


# (trial, knee) -> (RMSE, first peak) of the estimate with the hamstrings by minimal squared stress, then with the
# fixed share of the hip extensor moment (the rule before), against the reference; the reference's first peak (BW).
# The reference peaks are the references' own (OpenSim 4.6 SO JointReaction files, JAM COMAK); the estimate's RMSE and
# peaks are this code's output when the minimal-stress rule was introduced (`python tests/contact/contact_evidence.py`
# prints them): regression values, with the comparison to the reference asserted below.
HAMSTRINGS = {
    ("subject01_walk1", "r"): ((0.30, 3.09), (0.35, 3.50), 3.06),  # OpenSim 4.6 SO JointReaction, Gait2354
    ("gait2392_walk1", "r"): ((0.37, 3.10), (0.47, 3.51), 2.55),  # OpenSim 4.6 SO JointReaction, Gait2392
    ("gait2392_walk1", "l"): ((0.30, 3.13), (0.37, 3.52), 2.48),
    ("lenhart2015_overground17", "r"): ((0.55, 3.28), (0.55, 3.58), 3.38),  # JAM COMAK total contact force
}


@pytest.mark.parametrize("case", AGREEMENT_CASES, ids=["-".join(c) for c in AGREEMENT_CASES])
def test_hamstrings_by_minimal_stress_follow_the_model_references(case):
    """The hamstrings' part of the hip extensor moment by minimal squared stress (static optimisation's
    criterion on the hip extensors and the uniarticular knee muscles) against a fixed share of it: at the
    first peak (loading response, where the knee needs its extensors and the hamstrings would oppose
    them) the estimate moves onto OpenSim's static optimisation and JAM's COMAK — within 0.03 BW of
    subject01's Gait2354 SO, 0.4 BW nearer on Gait2392's knees (still 0.55-0.66 BW above), JAM's first
    peak crossed by 0.10 BW instead of 0.20 — with an RMSE over the record no larger and a higher r;
    the second peak (the gastrocnemius', hip flexor moment: no hamstrings) does not move."""
    (rmse, first), (rmse_share, first_share), first_ref = HAMSTRINGS[case]
    after, before = agreement(*case), agreement(*case, "share")
    assert after.first_peak_bw == pytest.approx((first, first_ref), abs=0.01)
    assert before.first_peak_bw == pytest.approx((first_share, first_ref), abs=0.01)
    assert (after.rmse_bw, before.rmse_bw) == pytest.approx((rmse, rmse_share), abs=0.01)
    assert abs(after.first_peak_bw[0] - first_ref) < abs(before.first_peak_bw[0] - first_ref)
    assert after.rmse_bw <= before.rmse_bw + 0.005 and after.r > before.r
    assert after.second_peak_bw == pytest.approx(before.second_peak_bw, abs=0.005)


def test_hamstrings_by_minimal_stress_against_jam_regional_forces():
    """lenhart2015, mesh arms, against JAM COMAK's medial and lateral forces: lateral RMSE 0.23 → 0.20 BW
    (r 0.76 → 0.82), medial 0.42 → 0.43 BW (r 0.98 both); the lateral compartment stays loaded through stance."""
    after, before = row("lenhart2015_overground17", "estimate", "mesh"), row("lenhart2015_overground17", "estimate", "mesh", "net", "share")
    assert after.lateral_vs_jam == pytest.approx((0.20, 0.82), abs=0.01) and before.lateral_vs_jam == pytest.approx((0.23, 0.76), abs=0.01)
    assert after.medial_vs_jam == pytest.approx((0.43, 0.98), abs=0.01) and before.medial_vs_jam == pytest.approx((0.42, 0.98), abs=0.01)
    assert after.lateral_lift_off_stance == 0
