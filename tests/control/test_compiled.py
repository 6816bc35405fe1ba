"""The compiled closed loop and settling (pipeline/control/compiled.py) equal the numpy path they replace.

Both paths do the same floating-point operations in the same order per row, so the sweep's
metrics, kept cycles and required torques must agree to rounding (here: to 1e-12 relative),
with and without the knee, saturated, on the hard stops, with gravity and per-row knees.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control import compiled, default_disturbance, prepare, simulate_batch, torque_sweep
from pipeline.control.knee import corners_and_samples, knee_torque, perturbed_cycle, settle_newton

from test_knee import INERTIA, config, synthetic_knee

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def _numpy_path(monkeypatch):
    monkeypatch.setattr(compiled, "available", lambda: False)


@pytest.mark.parametrize("include_gravity, t_max, conserve", [(False, 60.0, "conserved"), (True, 8.0, "conserved"),
                                                                (False, 3.0, "law")])
def test_batch_metrics_equal_the_numpy_loop(monkeypatch, include_gravity, t_max, conserve):
    _, kc, t, theta_des, _ = synthetic_knee(total_load=conserve)
    cfg = config(n_cycles=2, include_gravity=include_gravity, initial_error_rad=0.005)
    setup = prepare(t, theta_des, cfg, inertia=INERTIA, knee=kc, hard_stop=0.045)
    d = default_disturbance(setup.time, setup.period, cfg.disturbance, cfg.rho_nm, seeds=range(5))
    levels = np.linspace(0.0, 2.0, 5) * t_max
    fast = simulate_batch(setup, d, t_max=levels, keep_from=setup.steps_per_cycle)
    _numpy_path(monkeypatch)
    slow = simulate_batch(setup, d, t_max=levels, keep_from=setup.steps_per_cycle)
    assert np.unique(slow["max_abs_error_rad"]).size > 2  # the levels differ: a real comparison
    for key in ("max_abs_error_rad", "rms_error_rad", "saturated_time_s", "peak_command_nm"):
        assert np.allclose(fast[key], slow[key], rtol=1e-12, atol=1e-15), key
    for key in ("theta", "MCF", "LCF"):
        assert np.allclose(fast["kept"][key], slow["kept"][key], rtol=1e-12, atol=1e-12), key


def test_per_row_knees_equal_the_numpy_loop(monkeypatch):
    _, kc, t, theta_des, _ = synthetic_knee()
    cfg = config(n_cycles=1)
    box = perturbed_cycle(kc, corners_and_samples(cfg.uncertainty, 4))
    setup = prepare(t, theta_des, cfg, inertia=INERTIA, knee=kc, plant_knee=box)
    d = default_disturbance(setup.time, setup.period, cfg.disturbance, cfg.rho_nm, seeds=range(box.K1.shape[0]))
    fast = simulate_batch(setup, d, t_max=40.0)
    _numpy_path(monkeypatch)
    slow = simulate_batch(setup, d, t_max=40.0)
    assert np.allclose(fast["max_abs_error_rad"], slow["max_abs_error_rad"], rtol=1e-12, atol=1e-15)
    assert np.allclose(fast["peak_command_nm"], slow["peak_command_nm"], rtol=1e-12)


def test_settling_equals_the_numpy_newton(monkeypatch):
    _, kc, _, _, theta_s = synthetic_knee()
    box = perturbed_cycle(kc, corners_and_samples(config().uncertainty, 8))
    fast = knee_torque(box, theta_s)
    _numpy_path(monkeypatch)
    slow = knee_torque(box, theta_s)
    assert np.allclose(fast["settling"], slow["settling"], rtol=0, atol=1e-15)
    assert np.allclose(fast["torque"], slow["torque"], rtol=1e-12, atol=1e-9)
    assert np.ptp(slow["settling"]) > 1e-6  # the settling is not trivially zero


def test_the_sweep_is_the_same_on_both_paths(monkeypatch):
    _, kc, t, theta_des, theta_s = synthetic_knee()
    cfg = config(n_cycles=1)
    kw = dict(inertia=INERTIA, knee=kc, cases={"double": theta_des - theta_s}, grid=8)
    fast = torque_sweep(t, theta_des, cfg, **kw)
    _numpy_path(monkeypatch)
    slow = torque_sweep(t, theta_des, cfg, **kw)
    assert np.isfinite(slow.smallest_t_max_nm)
    assert fast.smallest_t_max_nm == pytest.approx(slow.smallest_t_max_nm, rel=1e-12)
    assert np.allclose(fast.case_required_t_max_nm, slow.case_required_t_max_nm, rtol=1e-12, equal_nan=True)
    assert np.array_equal(fast.accepted, slow.accepted)
    assert np.allclose(fast.curve_theta, slow.curve_theta, rtol=0, atol=1e-12)


def test_combined_robust_bounds_equal_the_separate_ones():
    from pipeline.control.knee import model_error_bound, robust_bounds, tracking_margin

    _, kc, _, _, theta_s = synthetic_knee()
    unc = config().uncertainty
    box = perturbed_cycle(kc, corners_and_samples(unc, 16))
    e = np.radians(0.5)
    margin, bound, box_margin = robust_bounds(kc, box, theta_s, e)
    assert margin > 0 and bound > 0 and box_margin > 0
    assert margin == pytest.approx(tracking_margin(kc, theta_s, e), rel=1e-12)
    assert bound == pytest.approx(model_error_bound(kc, theta_s, unc, 16), rel=1e-12)
    assert box_margin == pytest.approx(tracking_margin(box, theta_s, e), rel=1e-12)


def test_compiled_bisection_settling_equals_the_numpy_halvings(monkeypatch):
    """load_shift.settle (the unloading stage's settling): both compartments open, one open, both closed,
    no load; the compiled halvings land on the numpy ones to rounding and keep the total load."""
    from pipeline.contact import ContactConfig, elastic_force
    from pipeline.load_shift import settle

    cfg = ContactConfig()
    rng = np.random.default_rng(3)
    d_m, d_l = rng.uniform(-1e-3, 2e-3, 400), rng.uniform(-1e-3, 2e-3, 400)
    F = np.concatenate([rng.uniform(0.0, 5000.0, 390), np.zeros(5), -np.ones(5)])
    fast = settle(d_m, d_l, F, cfg, cfg.h_s1, cfg.h_lateral)
    _numpy_path(monkeypatch)
    slow = settle(d_m, d_l, F, cfg, cfg.h_s1, cfg.h_lateral)
    assert np.ptp(slow) > 1e-4 and np.all(slow[-10:] == 0.0)
    assert np.allclose(fast, slow, rtol=0, atol=1e-15)
    total = elastic_force(d_m + fast, cfg, cfg.h_s1) + elastic_force(d_l + fast, cfg, cfg.h_lateral)
    assert np.allclose(total[:390], F[:390], rtol=1e-9)


def _every_halving(dm, dl, f, K1, K2, law_n, h_m, h_l, iterations):
    """The settling's bisection as first written: all ``iterations`` halvings (stopping only on a
    bracket of one float), in plain Python floats with the compiled path's force law."""
    force = getattr(compiled._force, "py_func", compiled._force)
    lo = -max(dm, dl)
    hi = lo + abs(dm - dl) + 2.0 * (h_m + h_l) + (f / K2) ** (1.0 / law_n) + (f / K1) ** (1.0 / law_n)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if force(dm + mid, K1, K2, law_n, h_m) + force(dl + mid, K1, K2, law_n, h_l) < f:
            lo = mid
        else:
            hi = mid
        if lo == hi:
            break
    return 0.5 * (lo + hi) if f > 0.0 else 0.0


@pytest.mark.parametrize("law_n", [1.5, 2.0])
def test_bisection_side_by_side_equals_every_halving_element_by_element(law_n):
    """The compiled settling halves every element's bracket in one pass per halving (vectorised): the
    same u to the bit as all 80 halvings of each element alone, loads of zero, tiny and huge included."""
    from pipeline.contact import ContactConfig

    cfg = ContactConfig()
    rng = np.random.default_rng(11)
    d_m = np.concatenate([rng.uniform(-1e-3, 2e-3, 150), rng.uniform(-1e-2, 1e-2, 50), [0.0, 0.0, 1e-3]])
    d_l = np.concatenate([rng.uniform(-1e-3, 2e-3, 150), rng.uniform(-1e-2, 1e-2, 50), [0.0, -1e-3, 1e-3]])
    F = np.concatenate([rng.uniform(0.0, 5000.0, 150), 10.0 ** rng.uniform(-6, 5, 50), [0.0, 1e-300, 1e9]])
    args = (cfg.K1, cfg.K2, law_n, cfg.h_s1, cfg.h_lateral, 80)
    fast = compiled.bisect_settle(d_m, d_l, F, *args)
    slow = np.array([_every_halving(a, b, f, *args) for a, b, f in zip(d_m, d_l, F)])
    assert np.ptp(slow) > 1e-4
    assert np.array_equal(fast.view(np.int64), slow.view(np.int64))


def test_rows_stopped_once_failed_keep_their_acceptance():
    """stop_failed: a row may end at the step it already fails; every row's acceptance is that of the full run,
    the rows that pass (and the rows not allowed to stop) keep every metric, and failing rows did stop early."""
    from pipeline.control.simulate import accepted, stack_setups

    _, kc, t, theta_des, theta_s = synthetic_knee()
    cfg = config(n_cycles=2)
    targets = [prepare(t, target, cfg, inertia=INERTIA, knee=kc) for target in (theta_des, theta_des - theta_s)]
    d = default_disturbance(targets[0].time, targets[0].period, cfg.disturbance, cfg.rho_nm)
    levels = np.tile(np.linspace(0.0, 1.5, 8) * np.max(np.abs(targets[1].feedforward)), 2)
    may_stop = np.repeat([False, True], 8)
    full = simulate_batch(stack_setups(targets, [8, 8]), d, t_max=levels, keep_from=targets[0].steps_per_cycle)
    short = simulate_batch(stack_setups(targets, [8, 8]), d, t_max=levels, keep_from=targets[0].steps_per_cycle,
                           stop_failed=may_stop)
    ok_full = accepted(cfg, full["max_abs_error_rad"], full["rms_error_rad"])
    ok_short = accepted(cfg, short["max_abs_error_rad"], short["rms_error_rad"])
    assert np.array_equal(ok_full, ok_short) and ok_full.any() and not ok_full.all()
    same = ~may_stop | ok_full
    for key in ("max_abs_error_rad", "rms_error_rad", "peak_command_nm"):
        assert np.array_equal(full[key][same], short[key][same]), key
    assert np.array_equal(full["kept"]["theta"][same], short["kept"]["theta"][same])
    stopped = may_stop & ~ok_full
    assert stopped.any() and np.all(np.isnan(short["kept"]["theta"][stopped]))
    assert np.all(short["peak_command_nm"][stopped] <= full["peak_command_nm"][stopped])


def test_prepare_remembers_only_the_same_inputs():
    """The last setup is reused for the same inputs (a copy: reassigning a field does not leak back)
    and recomputed as soon as θ_des changes, even in place."""
    from pipeline.control import simulate

    _, kc, t, theta_des, theta_s = synthetic_knee()
    cfg = config(n_cycles=1)
    theta_des = np.array(theta_des, dtype=float)
    first = prepare(t, theta_des, cfg, inertia=INERTIA, knee=kc)
    first.rho = -1.0
    again = prepare(t, theta_des, cfg, inertia=INERTIA, knee=kc)
    assert again.rho > 0 and np.array_equal(again.feedforward, simulate._PREPARED[0][3].feedforward)
    theta_des -= theta_s  # in place: the same array object, other values
    other = prepare(t, theta_des, cfg, inertia=INERTIA, knee=kc)
    fresh = simulate._prepare(t, theta_des, cfg, omega_eta=None, omega_zeta=None, inertia=INERTIA, knee=kc,
                              plant_knee=None, hard_stop=None, n_cycles=None)
    assert not np.allclose(other.feedforward, again.feedforward)
    assert np.array_equal(other.feedforward, fresh.feedforward) and other.rho == fresh.rho
