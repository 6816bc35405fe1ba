"""The required brace torque on the shipped trials: it beats the knee's contact moment, and half of it does not.

Issue #12's acceptance: on every shipped trial the reported required torque is at least the
contact-moment change of the tracked correction minus the controller's stated margin, and a run
at half that saturation visibly fails to reach θ_des and leaves more medial load.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.config import default_config
from pipeline.datasets import shipped_trials
from pipeline.job import compute_stages, shipped_spec
from pipeline.trial_summary import summarise


@pytest.fixture(scope="module", params=shipped_trials())
def shipped(request):
    spec = shipped_spec(request.param)
    return spec, compute_stages(spec, default_config())


def test_required_torque_covers_the_contact_moment_change(shipped):
    spec, outputs = shipped
    sweep, unloading = outputs.stages["control_sweep"], outputs.stages["unloading"]
    assert sweep.knee_coupled and np.isfinite(sweep.smallest_t_max_nm)
    assert sweep.smallest_t_max_nm >= sweep.contact_moment_change_nm - sweep.tracking_margin_nm
    # the contact-moment change is the unloading stage's own abduction torque of the correction
    # (+ the ligament's 5 N·m/deg), on the frames the controller's cycle carries as they are: the
    # cycle tapers θ_s to 0 over desired_taper_s where the trial stops covering it and smooths it at
    # desired_cutoff_hz, which spreads that taper over about one cutoff period. rajagopal_walk starts
    # mid-stance (0.45 s), at its largest torque: there the cycle holds less, never more.
    case = unloading.chosen or unloading.medial_minimum
    cfg = default_config().unloading
    contact, cycle_time = outputs.stages["contact"], outputs.control_inputs["time"]
    t = contact.time
    edge = cfg.desired_taper_s + 1.0 / cfg.desired_cutoff_hz
    carried = (t >= max(cycle_time[0], t[0] + edge)) & (t <= min(cycle_time[-1], t[-1] - edge))
    torque = np.abs(case.abduction_torque) + 5.0 * np.degrees(case.theta_s)
    assert sweep.contact_moment_change_nm == pytest.approx(torque[carried].max(), rel=0.1)
    assert sweep.contact_moment_change_nm <= 1.1 * torque.max()
    # the summary's "required brace torque" is this number
    assert summarise(spec, outputs, "x.h5", 0.0).required_torque_nm == sweep.smallest_t_max_nm


def test_half_the_required_torque_falls_short_and_leaves_more_medial_load(shipped):
    from pipeline.control import control_stage

    spec, outputs = shipped
    sweep, curve = outputs.stages["control_sweep"], outputs.stages["brace_unloading"]
    inputs = dict(outputs.control_inputs)
    time, theta_des = inputs.pop("time"), inputs.pop("theta_des")
    cfg = default_config().control
    full = control_stage(time, theta_des, cfg, t_max=sweep.smallest_t_max_nm + sweep.bisection_tol_nm, **inputs)
    half = control_stage(time, theta_des, cfg, t_max=0.5 * sweep.smallest_t_max_nm, **inputs)
    assert full.accepted and not half.accepted
    assert half.max_abs_error_deg > 2 * cfg.max_error_deg  # visibly short of θ_des: at least twice the accepted error
    last = full.time >= full.time[-1] - full.period_s
    assert np.max(half.MCF[last]) > np.max(full.MCF[last]) + 0.05 * curve.body_weight_n
    # the curve in the results file says the same at an MCF peak: the peak whose correction sets the required
    # torque (on a trial that starts mid-stance the largest correction can sit in the faded first stance,
    # so the check is on the peak that is short, not always the second one)
    per_peak = np.asarray(curve.medial_unloading_n, dtype=float) / curve.body_weight_n  # (level, first|second peak)
    short = [curve.at(sweep.smallest_t_max_nm, per_peak[:, k]) - curve.at(0.5 * sweep.smallest_t_max_nm, per_peak[:, k])
             for k in (0, 1)]
    contact = outputs.stages["contact"]
    allowed = sweep.tracking_margin_nm / float(np.mean(contact.r_MA + contact.r_LA)) / curve.body_weight_n
    targets = np.asarray(curve.target_medial_unloading_n, dtype=float) / curve.body_weight_n
    met_at_half = all(curve.at(0.5 * sweep.smallest_t_max_nm, per_peak[:, k]) >= targets[k] - allowed - 0.02 for k in (0, 1))
    # either the curve shows the shortfall at a peak, or both peaks' targets are met at half the torque and the
    # correction that needs the torque lies elsewhere in the cycle (the closed-loop MCF above shows its loss)
    assert max(short) > 0.1 or met_at_half, (short, targets)
    # at the required torque the loop delivers θ_des's unloading, short of it by at most what the accepted
    # tracking error (the margin, as a load shift over the intercondylar distance) allows
    contact = outputs.stages["contact"]
    allowed = sweep.tracking_margin_nm / float(np.mean(contact.r_MA + contact.r_LA)) / curve.body_weight_n
    passing = curve.t_max_nm >= sweep.smallest_t_max_nm
    target = curve.target_medial_unloading_n[1] / curve.body_weight_n
    assert np.all(curve.medial_unloading_bw[passing] >= target - allowed - 0.02)
    assert np.all(curve.medial_unloading_bw[passing] <= target + allowed + 0.02)


def test_required_torque_monte_carlo_thousand_samples_under_ten_seconds(shipped):
    from pipeline.control import monte_carlo

    spec, outputs = shipped
    if spec.trial != "subject01_walk1":
        pytest.skip("timed once, on the default trial")
    inputs = dict(outputs.control_inputs)
    time, theta_des = inputs.pop("time"), inputs.pop("theta_des")
    mc = monte_carlo(time, theta_des, default_config().control, 1000, n_cycles=1, **inputs)
    # CPU time of this process: the 2-core machine is shared, wall time there says more about the neighbours
    assert mc.knee_coupled and mc.cpu_s < 10.0, mc.summary()
    req = mc.required_t_max_nm
    assert np.all(np.isfinite(req))
    nominal = outputs.stages["control_sweep"].smallest_t_max_nm
    p50, p95 = np.percentile(req, [50, 95])
    # the median stays near the nominal need; the uncertainty box raises the 95th percentile by over 10 %
    assert 0.8 * nominal < p50 < 1.2 * nominal and p95 > 1.1 * nominal, (p50, p95, nominal)
    # stiffer cartilage (K1 factor) needs more torque for the same angle: the samples say so
    # (r > 0.15 over 1,000 samples is far beyond chance: |r| > 0.10 has p < 0.001)
    assert np.corrcoef(np.log(mc.k1_factor), req)[0, 1] > 0.15
    assert math.isclose(mc.bisection_tol_nm, 2.0)
