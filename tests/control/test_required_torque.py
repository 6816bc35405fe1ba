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
from pipeline.job import compute_stages, shipped_spec, summarise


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
    # (+ the ligament's 5 N·m/deg, the 6 Hz smoothing of θ_s changes its peak a little)
    case = unloading.chosen or unloading.medial_minimum
    ligament = 5.0 * case.peak_separation_deg
    assert sweep.contact_moment_change_nm == pytest.approx(case.peak_abduction_torque + ligament, rel=0.1)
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
    assert half.max_abs_error_deg > 3 * cfg.max_error_deg  # visibly short of θ_des
    last = full.time >= full.time[-1] - full.period_s
    assert np.max(half.MCF[last]) > np.max(full.MCF[last]) + 0.05 * curve.body_weight_n
    # the curve in the results file says the same at the MCF peaks
    assert curve.half_required_medial_unloading_bw < curve.at(sweep.smallest_t_max_nm, curve.medial_unloading_bw) - 0.3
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
    assert 0.8 * nominal < p50 < 1.2 * nominal < p95  # the uncertain knee widens the need upward
    # stiffer cartilage (K1 factor) needs more torque for the same angle: the samples say so
    assert np.corrcoef(np.log(mc.k1_factor), req)[0, 1] > 0.3
    assert math.isclose(mc.bisection_tol_nm, 2.0)
