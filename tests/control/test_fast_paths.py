"""The fast paths of the control stage and the torque sweep give the reference paths' numbers to the bit.

- the compiled scalar closed loop (:func:`pipeline.control.compiled.run_scalar`) against the
  Python loop with one ``pin.aba`` call per step (:func:`simulate_aba_python`);
- the compiled robust bounds against :func:`knee_torque` on the whole (3, B, n) uncertainty box;
- the sweep's rows above a case's first passing level, left out, against the full grid;
- the setups remembered and shared within a trial against fresh ones;
- on the shipped trials: the control stage and the whole sweep (table, required torque per
  case, unloading curve) against the reference paths with every memory cleared.

Equality is asserted exactly (``np.array_equal``, ``==``): the fast paths do the same
floating-point operations in the same order.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pipeline.control import compiled, default_disturbance, prepare, simulate_batch, torque_sweep
from pipeline.control import knee as knee_module
from pipeline.control import simulate
from pipeline.control.knee import corners_and_samples, perturbed_cycle, robust_bounds, robust_bounds_arrays
from pipeline.control.simulate import _HISTORIES, accepted, simulate_aba, simulate_aba_python, stack_setups

from test_knee import INERTIA, config, synthetic_knee

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def _forget():
    """Clear every memory of the control stage (setups, shared parts, box, its unbraced loads)."""
    simulate._PREPARED.clear()
    simulate._SHARED.clear()
    simulate._BOX.clear()
    knee_module._UNBRACED.clear()


@pytest.mark.parametrize("total_load, ligament, t_max, stop, layer, knee", [
    ("conserved", 0.0, 200.0, None, 0.05, True),  # the default: knee, settling, unsaturated
    ("conserved", 90.0, 6.0, 0.045, 0.05, True),  # saturated, on the hinge stops, ligament
    ("law", 0.0, 20.0, None, 0.0, True),  # the paper's literal law, sign instead of the boundary layer
    ("conserved", 0.0, 8.0, 0.045, 0.05, False),  # the free plant
])
def test_compiled_scalar_loop_equals_the_pinocchio_loop(total_load, ligament, t_max, stop, layer, knee):
    _, kc, t, theta_des, _ = synthetic_knee(total_load=total_load, ligament=ligament)
    cfg = config(n_cycles=2, initial_error_rad=0.004, boundary_layer_rad_s=layer, knee_coupling=knee)
    setup = prepare(t, theta_des, cfg, inertia=INERTIA, knee=kc, hard_stop=stop)
    d = default_disturbance(setup.time, setup.period, cfg.disturbance, cfg.rho_nm)[0]
    fast = simulate_aba(setup, d, t_max=t_max)
    slow = simulate_aba_python(setup, d, t_max=t_max)
    for name in _HISTORIES:
        assert np.array_equal(fast[name], slow[name]), name
    if t_max < 10.0:
        assert np.max(np.abs(slow["command"])) > t_max  # the low levels saturate
    if stop is not None:
        assert np.any(np.abs(slow["theta"]) == setup.hard_stop)  # and reach the stops
    if knee:
        assert np.ptp(slow["knee_torque"]) > 1.0 and np.ptp(slow["MCF"]) > 10.0


@pytest.mark.parametrize("total_load, ligament", [("conserved", 0.0), ("law", 90.0)])
def test_compiled_robust_bounds_equal_the_whole_box(total_load, ligament):
    _, kc, _, _, theta_s = synthetic_knee(total_load=total_load, ligament=ligament)
    unc = config().uncertainty
    box = perturbed_cycle(kc, corners_and_samples(unc, 24))
    e = math.radians(0.5)
    for s in (theta_s, 4.0 * theta_s, -theta_s):  # up to separations where the settling bisects
        fast = robust_bounds(kc, box, s, e)
        assert fast == robust_bounds_arrays(kc, box, s, e)
        assert min(fast) > 0


def test_compiled_bounds_take_the_brackets_powers_exactly_when_the_settling_needs_them():
    """Depths both negative under a load (the settling starts where the slope is 0 and bisects) and soft
    rows under large loads (Newton steps beyond the bracket's cheap part): the lazily taken bracket end
    gives the per-element settling of knee_torque to the bit."""
    from types import SimpleNamespace

    rng = np.random.default_rng(11)
    B, n = 6, 40
    box = SimpleNamespace(
        delta_M=rng.uniform(-2e-3, 1e-3, (B, n)), delta_L=rng.uniform(-2e-3, 1e-3, (B, n)),
        r_MA=rng.uniform(0.015, 0.03, (B, n)), r_LA=rng.uniform(0.015, 0.03, (B, n)),
        K1=np.array([8e7, 1e6, 8e7, 3e6, 8e7, 1e7])[:, None], K2=np.array([1.6e9, 2e7, 1.6e9, 5e7, 1.6e9, 1e8])[:, None],
        n=1.5, h_medial=5e-4, h_lateral=2e-3, conserve=True, ligament_stiffness=50.0)
    f_total = rng.uniform(100.0, 3000.0, (B, n))  # a load on depths that need not carry it: the settling must
    moment0 = rng.uniform(-20.0, 20.0, (B, n))
    s = rng.uniform(-0.05, 0.05, n)
    s3 = np.stack([s, s + 0.01, s - 0.01])
    base = rng.uniform(-5.0, 5.0, n)
    tau = [compiled.knee_torque(box, s3[k][None, :], f_total, moment0) for k in range(3)]
    assert np.any((box.delta_M - s * box.r_MA < 0) & (box.delta_L + s * box.r_LA < 0))  # both open under a load
    assert np.ptp(tau[0]["settling"]) > 1e-3  # soft rows settle by millimetres
    model_bound = np.max(np.abs(tau[0]["torque"] - base[None, :]))
    margin = max(np.max(np.abs(tau[1]["torque"] - tau[0]["torque"])), np.max(np.abs(tau[2]["torque"] - tau[0]["torque"])))
    assert compiled.box_bounds(box, s3, base, f_total, moment0) == (model_bound, margin)


def test_rows_above_the_first_pass_are_left_out_and_the_first_pass_is_unchanged():
    _, kc, t, theta_des, theta_s = synthetic_knee()
    cfg = config(n_cycles=1)
    targets = [prepare(t, target, cfg, inertia=INERTIA, knee=kc) for target in (theta_des, theta_des - theta_s)]
    d = default_disturbance(targets[0].time, targets[0].period, cfg.disturbance, cfg.rho_nm)[0]
    grid = 10
    peak = np.max(np.abs(targets[1].feedforward))
    levels = np.tile(np.linspace(0.2, 1.6, grid) * peak, 2)
    groups = np.repeat([-1, 1], grid)  # the first target all, the second up to its first pass
    batch = stack_setups(targets, [grid, grid])
    full = simulate_batch(batch, d, t_max=levels, stop_failed=True)
    short = simulate_batch(batch, d, t_max=levels, stop_failed=True, first_pass=groups)
    ok_full = accepted(cfg, full["max_abs_error_rad"], full["rms_error_rad"]).reshape(2, grid)
    ok_short = accepted(cfg, short["max_abs_error_rad"], short["rms_error_rad"]).reshape(2, grid)
    assert ok_full[1].any() and not ok_full[1, 0]  # a real first pass inside the grid
    assert np.array_equal(np.argmax(ok_full, axis=1), np.argmax(ok_short, axis=1))
    assert np.array_equal(ok_full[0], ok_short[0])  # a row outside a group is never left out
    first = int(np.argmax(ok_full[1]))
    assert np.all(np.isnan(short["max_abs_error_rad"][grid + first + 1:]))  # left out above the first pass
    for key in ("max_abs_error_rad", "rms_error_rad", "peak_command_nm"):
        assert np.array_equal(full[key][:grid + first + 1], short[key][:grid + first + 1]), key


def test_a_remembered_or_shared_setup_equals_a_fresh_one():
    _, kc, t, theta_des, theta_s = synthetic_knee()
    cfg = config(n_cycles=1)
    w_eta, w_zeta = np.sin(2 * np.pi * t / t[-1]), np.cos(2 * np.pi * t / t[-1])
    kw = dict(inertia=INERTIA, knee=kc, omega_eta=w_eta, omega_zeta=w_zeta)
    _forget()
    tracked = prepare(t, theta_des, cfg, **kw)
    case = prepare(t, theta_des - theta_s, cfg, **kw)  # shares grid, gains, gyroscopic term, knee grid
    again = prepare(t, np.array(theta_des), cfg, **kw)  # another array, the same values: remembered
    assert again.feedforward is tracked.feedforward and case.knee is tracked.knee
    w_eta *= 2.0  # in place: the same object, other values
    changed = prepare(t, theta_des, cfg, **kw)
    assert np.allclose(changed.nonlinear, 2.0 * tracked.nonlinear, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(tracked.nonlinear)) > 0
    for setup, target, w in ((case, theta_des - theta_s, 0.5 * w_eta), (changed, theta_des, w_eta)):
        _forget()
        fresh = simulate._prepare(t, target, cfg, omega_eta=w, omega_zeta=w_zeta, inertia=INERTIA, knee=kc,
                                  plant_knee=None, hard_stop=None, n_cycles=None)
        for f in ("ref", "nonlinear", "feedforward", "rho", "model_bound", "margin", "stiffness_bound", "boundary_layer"):
            assert np.array_equal(getattr(setup, f), getattr(fresh, f)), f


# --------------------------------------------------------------------------- the shipped trials


@pytest.fixture(scope="module", params=["subject01_walk1", "lenhart2015_overground17"])
def shipped(request):
    """(control config, control inputs, the arguments job._control_inputs was called with) of a shipped trial."""
    from pipeline import job
    from pipeline.config import default_config

    config, called = default_config(), {}
    inputs_of = job._control_inputs

    def remember(*args, **kwargs):
        called.update(zip(("spec", "config", "kmodel", "trial", "dynamics", "unloading", "contact"), args))
        return inputs_of(*args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(job, "_control_inputs", remember)
        outputs = job.compute_stages(job.shipped_spec(request.param), config)
    return config.control, dict(outputs.control_inputs), called


@pytest.fixture()
def shipped_inputs(shipped):
    cfg, inputs, _ = shipped
    return cfg, dict(inputs)


def test_the_cases_desired_cycles_at_once_are_each_cases_own(shipped):
    from pipeline.job import neutral_adduction
    from pipeline.unloading import desired_cycle

    _, inputs, c = shipped
    unloading, trial, side = c["unloading"], c["trial"], c["spec"].side
    neutral = neutral_adduction(c["kmodel"], side)
    time, theta_des, _ = desired_cycle(unloading, trial, trial.events, side=side, neutral=neutral)
    assert np.array_equal(inputs["time"], time) and np.array_equal(inputs["theta_des"], theta_des)
    for name in ("case1", "case2", "case3"):
        alone = desired_cycle(unloading, trial, trial.events, side=side, case=unloading.cases[name], neutral=neutral)[1]
        assert np.array_equal(inputs["cases"][name], alone), name
    assert np.ptp(inputs["cases"]["case2"] - inputs["cases"]["case1"]) > 1e-3  # the cases differ


def _fields(result) -> dict:
    return {f.name: getattr(result, f.name) for f in dataclasses.fields(result)}


def _assert_same(fast, slow):
    for name, value in _fields(slow).items():
        other = getattr(fast, name)
        if isinstance(value, np.ndarray):
            assert np.array_equal(other, value, equal_nan=True), name
        elif isinstance(value, float):
            assert other == value or (math.isnan(other) and math.isnan(value)), name
        elif name not in ("gains", "inertia"):
            assert other == value, name


def test_control_and_sweep_equal_the_reference_paths_on_the_shipped_trials(shipped_inputs, monkeypatch):
    from pipeline.control import control_stage
    from pipeline.control import sweep as sweep_module

    cfg, inputs = shipped_inputs
    time, theta_des = inputs.pop("time"), inputs.pop("theta_des")
    _forget()
    fast_control = control_stage(time, theta_des, cfg, **inputs)
    fast_sweep = torque_sweep(time, theta_des, cfg, **inputs)

    # the reference: the Pinocchio loop, the bounds on the whole box, every grid level, nothing remembered
    full_batch = simulate.simulate_batch
    monkeypatch.setattr(simulate, "simulate_aba", simulate_aba_python)
    monkeypatch.setattr(simulate, "robust_bounds", robust_bounds_arrays)
    monkeypatch.setattr(sweep_module, "simulate_batch", lambda *a, first_pass=None, **k: full_batch(*a, **k))
    monkeypatch.setattr(simulate, "_REMEMBERED", 0)
    parts = simulate._trial_parts
    monkeypatch.setattr(simulate, "_trial_parts", lambda *a, **k: (simulate._SHARED.clear(), parts(*a, **k))[1])
    _forget()
    slow_control = control_stage(time, theta_des, cfg, **inputs)
    slow_sweep = torque_sweep(time, theta_des, cfg, **inputs)
    _forget()

    assert fast_control.method == "aba" and fast_sweep.knee_coupled
    assert np.isfinite(slow_sweep.smallest_t_max_nm) and np.sum(np.isfinite(slow_sweep.case_required_t_max_nm)) >= 2
    _assert_same(fast_control, slow_control)
    _assert_same(fast_sweep, slow_sweep)


def test_the_models_inertia_and_scratch_data_reused_give_the_fresh_numbers():
    from pipeline.control import plant
    from pipeline.model import load_model

    kmodel = load_model("subject01", geometry=False)
    plant._INERTIA.clear()
    first = plant.inertia_from_knee_model(kmodel)
    assert plant.inertia_from_knee_model(kmodel) is first  # remembered for the model object
    assert first == plant._inertia_from_knee_model(kmodel)
    q0 = kmodel.default_configuration()
    rng = np.random.default_rng(5)
    q = np.tile(q0, (6, 1))
    v = rng.normal(0.0, 1.0, (6, kmodel.model.nv))
    reused = plant.femur_angular_velocity(kmodel, q, v)  # on the thread's scratch data, used above
    fresh = np.empty_like(reused)
    data = kmodel.data()
    import pinocchio as pin
    frame = kmodel.body_frame(kmodel.knee.femur_body)
    for k in range(len(q)):
        pin.forwardKinematics(kmodel.model, data, q[k], v[k])
        fresh[k] = pin.getFrameVelocity(kmodel.model, data, frame, pin.ReferenceFrame.LOCAL).angular
    assert np.array_equal(reused, fresh) and np.ptp(fresh) > 0.1


def test_a_second_load_of_a_model_reuses_its_inertia_senses_and_scratch_data(monkeypatch):
    """Each trial of a batch worker loads its model anew: an equal copy (same file, same options) finds
    the inertia, the leg senses and the scratch data kept for the first; a copy whose Pinocchio model
    was changed (its gravity) does not."""
    from pipeline import contact_arms, knee_compression
    from pipeline.control import plant
    from pipeline.model import load_model

    first, second = load_model("subject01", geometry=False), load_model("subject01", geometry=False)
    assert first is not second and first.model is not second.model and plant.same_model(first, second)
    plant._INERTIA.clear()
    kept = plant.inertia_from_knee_model(first)
    assert plant.inertia_from_knee_model(second) is kept and kept == plant._inertia_from_knee_model(second)
    assert plant.scratch_data(first) is plant.scratch_data(second)
    assert contact_arms._scratch_data(first) is contact_arms._scratch_data(second)
    columns = {"hip_flex": "hip_flexion_r_moment", "hip_add": "hip_adduction_r_moment", "ankle_dorsi": "ankle_angle_r_moment"}
    senses = knee_compression.leg_coordinate_senses(first, "r", columns)
    with monkeypatch.context() as m:
        m.setattr(knee_compression, "_leg_coordinate_senses", lambda *a: pytest.fail("computed again"))
        assert knee_compression.leg_coordinate_senses(second, "r", columns) == senses

    changed = load_model("subject01", geometry=False)
    changed.model.gravity.linear = np.array([0.0, 0.0, -9.81])
    assert not plant.same_model(first, changed) and not plant.same_model(first, object())
    assert plant.inertia_from_knee_model(changed) is not kept
    assert contact_arms._scratch_data(changed) is not contact_arms._scratch_data(first)
    calls = []
    monkeypatch.setattr(knee_compression, "_leg_coordinate_senses", lambda *a: calls.append(a[1]) or {})
    knee_compression.leg_coordinate_senses(changed, "r", columns)
    assert calls == ["r"]


def test_the_foot_checks_body_origins_are_body_origins():
    """The loads-on-their-feet check places only the loaded bodies, on the scratch data: the same
    numbers as every body's origins of pipeline.model.kinematics."""
    from pipeline.control.plant import scratch_data
    from pipeline.model import load_model
    from pipeline.model.kinematics import body_origins, body_poses

    kmodel = load_model("subject01", geometry=False)
    rng = np.random.default_rng(3)
    coords = kmodel.defaults[None, :] + rng.normal(0.0, 0.2, (7, len(kmodel.coordinate_names)))
    every, names = body_origins(kmodel, coords)
    wanted = ["calcn_l", "calcn_r", "tibia_r"]
    mine = body_poses(kmodel, coords, wanted, data=scratch_data(kmodel))[0]
    assert np.array_equal(mine, every[:, [names.index(n) for n in wanted]]) and np.ptp(mine[:, 0, 0]) > 1e-3
