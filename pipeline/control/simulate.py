"""Closed-loop simulation of the brace controller: the stage function and the vectorised path.

Two paths with the same arithmetic:

- :func:`control_stage` — one disturbance realisation, forward dynamics by Pinocchio's ABA on
  the 1-DOF frontal model (:mod:`pipeline.control.plant`), full time histories, plain floats
  per step (compiled when there is no gravity: θ̈ = D⁻¹τ with D⁻¹ from ``pin.aba``, the same
  operations as the Python loop :func:`simulate_aba_python`).
- :func:`simulate_batch` — many rows (seeds, saturation levels, cases, perturbed knees) at
  once as numpy arrays, θ̈ = (τ − g(θ))/I evaluated for the whole batch per step; keeps only
  the summary metrics unless ``record``. Used by the sweep, the Monte Carlo and the torque search.

With a knee (:mod:`pipeline.control.knee`, ``[control] knee_coupling``) the plant carries the
contact torque τ_knee(θ, t) and the controller supplies its nominal value at θ_des as
feedforward, T_ff = −τ̂_knee(θ_des):

    plant       I θ̈ = T_brace + d − (I_bη − I_bζ) ω_η ω_ζ + τ_knee(θ, t)
    controller  T_brace = I(θ̈_des − ω_n² e − 2ζω_n ė) + (I_bη − I_bζ) ω_η ω_ζ − τ̂_knee(θ_des, t) − v
    error       I ë + k_d ė + k_p e = d − v + [τ_knee(θ) − τ_knee(θ_des)] + [τ_knee(θ_des) − τ̂_knee(θ_des)]

The first bracket is restoring (τ_knee falls as θ rises) and at most the tracking margin
(:func:`pipeline.control.knee.tracking_margin`, over the uncertainty box) while |e| stays
within the acceptance; the
second is the nominal model's error, bounded over [control.uncertainty]
(:func:`pipeline.control.knee.model_error_bound`). ρ = rho_nm + both bounds makes
|d + brackets| ≤ ρ, so V̇ ≤ −½XᵀQX outside the boundary layer (Appendix A's argument).

Both: fixed step h = 1/sample_rate_hz, controller sampled and held over each step
(zero-order hold), semi-implicit Euler; the desired cycle repeated ``n_cycles`` times through
a periodic C² spline; d(t) and τ_knee evaluated at the step's start; inelastic hinge hard
stops at ±[brace] hard_stop after each step.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from pipeline.control.config import BraceInertia, ControlConfig, as_brace_inertia, brace_inertia, hinge_stop
from pipeline.control.disturbance import evaluate_disturbance
from pipeline.control import compiled
from pipeline.control.knee import (
    KneeCycle, KneeFloat, KneeGrid, corners_and_samples, knee_grid, knee_step_batch, knee_torque, model_error_bound,
    perturbed_cycle, robust_bounds, tracking_margin,
)
from pipeline.control.law import ControlGains, brace_command, brace_command_float, design_gains, gravity_torque, saturate
from pipeline.control.plant import FrontalPlant, hard_stop, hard_stop_float, numpy_acceleration
from pipeline.control.trajectory import PeriodicSignal
from pipeline.errors import UnloaderError
from pipeline.params import quantity

INTEGRATOR = "semi-implicit Euler, fixed step, zero-order-hold control"



@dataclass
class ControlResult:
    """Output of the control stage: closed-loop histories (SI) and their summary."""

    time: np.ndarray = quantity("s", "simulation time, from the first heel strike")
    theta_des: np.ndarray = quantity("rad", "desired adduction angle θ_des")
    theta: np.ndarray = quantity("rad", "closed-loop adduction angle θ")
    error: np.ndarray = quantity("rad", "tracking error e = θ − θ_des")
    error_rate: np.ndarray = quantity("rad/s", "ė")
    torque_command: np.ndarray = quantity("N·m", "T_brace before saturation (Eq. 14)")
    torque: np.ndarray = quantity("N·m", "T_brace after saturation, applied to the femur")
    robust: np.ndarray = quantity("N·m", "robust term v")
    disturbance: np.ndarray = quantity("N·m", "interaction torque d(t)")
    nonlinear: np.ndarray = quantity("N·m", "(I_bη − I_bζ) ω_η ω_ζ")
    knee_torque: np.ndarray = quantity("N·m", "τ_knee: contact (+ ligament) torque of the knee on the frontal DOF, + adduction")
    feedforward: np.ndarray = quantity("N·m", "the controller's nominal knee feedforward −τ̂_knee(θ_des)")
    MCF: np.ndarray = quantity("N", "medial contact force in the closed loop (0 without knee coupling)")
    LCF: np.ndarray = quantity("N", "lateral contact force in the closed loop (0 without knee coupling)")
    t_max_nm: float = quantity("N·m", "saturation level")
    rho_nm: float = quantity("N·m", "amplitude ρ of the robust term used (bound of everything it covers)")
    rho_disturbance_nm: float = quantity("N·m", "the bound of d(t) alone ([control] rho_nm, the paper's 12.68)")
    model_error_bound_nm: float = quantity("N·m", "bound of the nominal knee model's error over [control.uncertainty]")
    tracking_margin_nm: float = quantity("N·m", "knee-torque change an accepted tracking error (max_error_deg) allows, nominal knee")
    stiffness_bound_nm: float = quantity("N·m", "the same over the uncertainty box: the state-dependent part ρ covers")
    boundary_layer_rad_s: float = quantity("rad/s", "boundary layer ε used (0 = sign): max(configured, ρh/I)")
    saturated_time_s: float = quantity("s", "time spent with |T_command| > T_max")
    saturated_fraction: float = quantity("1", "saturated_time_s / simulated time")
    max_abs_error_rad: float = quantity("rad", "max |e| (t ≥ settle_time_s)")
    rms_error_rad: float = quantity("rad", "RMS of e (t ≥ settle_time_s)")
    peak_command_nm: float = quantity("N·m", "max |T_command|: the saturation level that would never clip")
    peak_torque_nm: float = quantity("N·m", "max |T_brace| applied")
    hard_stop_rad: float = quantity("rad", "hinge stop applied ([brace] hard_stop; 0 = none)")
    hard_stop_time_s: float = quantity("s", "time spent on a hinge hard stop")
    accepted: bool = quantity("", "max and RMS error within the configured acceptance")
    knee_coupled: bool = quantity("", "the plant carried the knee's contact moment")
    period_s: float = quantity("s", "gait-cycle period of θ_des")
    sample_rate_hz: float = quantity("Hz", "simulation and control rate")
    method: str = quantity("", "'aba' (Pinocchio) or 'numpy'")
    integrator: str = quantity("", "integration scheme")
    gains: ControlGains = quantity("", "gains and Lyapunov matrices")
    inertia: BraceInertia = quantity("kg·m²", "femur + upper-cuff inertia used")

    @property
    def max_abs_error_deg(self) -> float:
        return math.degrees(self.max_abs_error_rad)

    @property
    def rms_error_deg(self) -> float:
        return math.degrees(self.rms_error_rad)


@dataclass
class ClosedLoopSetup:
    """Everything the two simulation paths share: time grid, reference, known torques, gains, knee.

    Arrays are time-major: ``ref`` (3, n) or (3, n, B) per row, ``feedforward`` (n,) or (n, B);
    ``knee`` is the plant's knee (its arrays (n,) or (n, B)), None for the free rotation.
    """

    cfg: ControlConfig
    inertia: BraceInertia
    gains: ControlGains
    time: np.ndarray  # (n,) s
    ref: np.ndarray  # θ_des, θ̇_des, θ̈_des
    nonlinear: np.ndarray  # (n,) N·m
    period: float
    t0: float
    gravity: float
    hard_stop: float = 0.0
    knee: KneeGrid | None = None
    feedforward: np.ndarray | float = 0.0
    rho: float | np.ndarray = 0.0
    rho_disturbance: float = 0.0
    model_bound: float | np.ndarray = 0.0
    margin: float | np.ndarray = 0.0  # nominal knee: τ change for the accepted tracking error
    stiffness_bound: float = 0.0  # the same over the uncertainty box (what ρ covers)
    boundary_layer: float | np.ndarray = 0.0
    # (B,) int: the column of ``ref``/``feedforward`` that row i follows, when they hold one column per
    # target instead of one per row (:func:`stack_setups`); None: one column per row, or one shared
    row_source: np.ndarray | None = None

    @property
    def dt(self) -> float:
        return 1.0 / self.cfg.sample_rate_hz

    @property
    def metric_mask(self) -> np.ndarray:
        return self.time >= self.cfg.settle_time_s

    @property
    def steps_per_cycle(self) -> int:
        return int(round(self.period * self.cfg.sample_rate_hz))


def prepare(time, theta_des, cfg: ControlConfig, *, omega_eta=None, omega_zeta=None, inertia=None,
            knee: KneeCycle | None = None, plant_knee: KneeCycle | None = None, hard_stop: float | None = None,
            n_cycles: int | None = None) -> ClosedLoopSetup:
    """Fit the periodic reference, build the grid, the gyroscopic torque, the knee and its feedforward, the gains.

    ``knee``: the nominal knee over the cycle (:func:`pipeline.control.knee.knee_cycle`), used by
    the controller and, unless ``plant_knee`` (e.g. perturbed rows) is given, by the plant;
    ignored when ``cfg.knee_coupling`` is off. ``hard_stop``: [brace] hard_stop (rad).

    The last few setups are remembered: a call with the same inputs (the same knee, inertia and
    ω arrays, equal time, θ_des and config; e.g. the control stage and then the sweep of one
    trial, or a case whose θ_des is the tracked one) gets a copy of one instead of a second fit
    and robust-bound evaluation. What does not depend on θ_des (grid, gains, gyroscopic term,
    the knee on the grid) is shared by the setups of one trial.
    """
    objects = (knee, plant_knee, inertia)
    key = (cfg, *map(id, objects), hard_stop, n_cycles)
    values = (time, theta_des, omega_eta, omega_zeta)  # compared by value (an array may change in place)
    for k, objs, vals, setup in list(_PREPARED):  # entries are whole tuples: threads may add one meanwhile
        if k == key and all(a is b for a, b in zip(objs, objects)) and all(_same(a, b) for a, b in zip(vals, values)):
            return dataclasses.replace(setup)
    setup = _prepare(time, theta_des, cfg, omega_eta=omega_eta, omega_zeta=omega_zeta, inertia=inertia, knee=knee,
                     plant_knee=plant_knee, hard_stop=hard_stop, n_cycles=n_cycles)
    _PREPARED.insert(0, (key, objects, tuple(map(_copy, values)), setup))
    del _PREPARED[_REMEMBERED:]
    return dataclasses.replace(setup)


_REMEMBERED = 6  # setups kept: a trial's tracked correction and its cases
_PREPARED: list = []  # (key, the objects compared by identity, (time, θ_des, ω_η, ω_ζ), setup), the newest first


def _copy(a):
    return None if a is None else np.array(a, dtype=float, copy=True)


def _same(kept, given) -> bool:
    return given is None if kept is None else (given is not None and np.array_equal(kept, given))


def _prepare(time, theta_des, cfg: ControlConfig, *, omega_eta, omega_zeta, inertia, knee, plant_knee, hard_stop,
             n_cycles) -> ClosedLoopSetup:
    """:func:`prepare` without the memory of the last call (the parts shared by a trial's setups aside)."""
    reference = PeriodicSignal.fit(time, theta_des)
    inertia, gains, grid, nonlinear, knee_grids = _trial_parts(time, reference, cfg, omega_eta=omega_eta,
                                                               omega_zeta=omega_zeta, inertia=inertia, knee=knee,
                                                               plant_knee=plant_knee, n_cycles=n_cycles)
    t_abs = reference.t0 + grid
    ref = np.stack([reference(t_abs, k) for k in range(3)])
    stop = hinge_stop(cfg, hard_stop)
    reach = float(np.max(np.abs(ref[0])))
    if stop > 0 and reach >= stop:
        raise UnloaderError(
            f"theta_des reaches {math.degrees(reach):.2f}°, at or beyond the hinge hard stops "
            f"±{math.degrees(stop):.2f}°: the brace cannot track it ([control] hinge_stops = false disables the stops)"
        )
    setup = ClosedLoopSetup(
        cfg=cfg, inertia=inertia, gains=gains, time=grid, ref=ref,
        nonlinear=nonlinear, period=reference.period, t0=reference.t0,
        gravity=cfg.gravity_m_s2 if cfg.include_gravity else 0.0, hard_stop=stop,
        rho=cfg.rho_nm, rho_disturbance=cfg.rho_nm,
    )
    if knee is not None and cfg.knee_coupling:
        _add_knee(setup, reference, knee, *knee_grids)
    h = setup.dt
    eps = cfg.boundary_layer_rad_s
    setup.boundary_layer = max(eps, setup.rho * h / inertia.frontal) if eps > 0 else 0.0
    return setup


def _trial_parts(time, reference: PeriodicSignal, cfg: ControlConfig, *, omega_eta, omega_zeta, inertia, knee, plant_knee,
                 n_cycles) -> tuple:
    """(inertia, gains, grid, gyroscopic torque, (nominal knee, plant knee) on the grid): what a setup does not
    take from θ_des. The last trial's are kept (equal time and ω values, the same knee and inertia objects)."""
    objects = (inertia, knee, plant_knee)
    key = (cfg, *map(id, objects), n_cycles)
    if _SHARED and _SHARED[0] == key and all(a is b for a, b in zip(_SHARED[1], objects)) \
            and all(_same(a, b) for a, b in zip(_SHARED[2], (time, omega_eta, omega_zeta))):
        return _SHARED[3]
    inertia_used = as_brace_inertia(inertia) or brace_inertia(cfg)
    cycles = cfg.n_cycles if n_cycles is None else int(n_cycles)
    n = int(round(cycles * reference.period * cfg.sample_rate_hz))
    grid = np.arange(n) / cfg.sample_rate_hz
    t_abs = reference.t0 + grid
    nonlinear = np.zeros(n)
    if omega_eta is not None and omega_zeta is not None:
        w_eta = PeriodicSignal.fit(time, omega_eta)(t_abs)
        w_zeta = PeriodicSignal.fit(time, omega_zeta)(t_abs)
        nonlinear = inertia_used.gyro_coefficient * w_eta * w_zeta
    elif (omega_eta is None) != (omega_zeta is None):
        raise UnloaderError("give both omega_eta and omega_zeta, or neither")
    knees = (None, None)
    if knee is not None and cfg.knee_coupling:
        nominal = knee_grid(knee, t_abs)
        knees = (nominal, nominal if plant_knee is None else knee_grid(plant_knee, t_abs))
    parts = (inertia_used, design_gains(cfg, inertia_used), grid, nonlinear, knees)
    _SHARED[:] = [key, objects, (_copy(time), _copy(omega_eta), _copy(omega_zeta)), parts]
    return parts


_SHARED: list = []  # [key, the objects compared by identity, (time, ω_η, ω_ζ), parts]: the last trial's


def _add_knee(setup: ClosedLoopSetup, reference: PeriodicSignal, knee: KneeCycle, nominal: KneeGrid,
              plant: KneeGrid) -> None:
    """The nominal feedforward at θ_des and ρ sized from the model's uncertainty (``nominal``, ``plant``: the
    nominal and the plant's knee on the grid)."""
    cfg = setup.cfg
    s_des = nominal.theta_natural - setup.ref[0]
    setup.feedforward = -knee_torque(nominal, s_des)["torque"]
    setup.knee = plant
    s_cycle = knee.theta_natural - reference(knee.time)
    e_max = math.radians(cfg.max_error_deg)
    if cfg.size_rho_from_model:  # tracking_margin(knee), model_error_bound, tracking_margin(box) in one go
        margin, setup.model_bound, box_margin = robust_bounds(knee, _uncertainty_box(knee, cfg.uncertainty), s_cycle, e_max)
        setup.margin = margin
        setup.stiffness_bound = max(margin, box_margin)
        setup.rho = cfg.rho_nm + setup.model_bound + setup.stiffness_bound
    else:
        setup.margin = tracking_margin(knee, s_cycle, e_max)


_BOX: list = []  # [(knee, uncertainty, box)]: the last box, reused by the sweep's prepare per correction


def _uncertainty_box(knee: KneeCycle, unc) -> KneeCycle:
    """The knee over the corners and samples of the uncertainty box (the same for every correction of a trial)."""
    if _BOX and _BOX[0][0] is knee and _BOX[0][1] == unc:
        return _BOX[0][2]
    box = perturbed_cycle(knee, corners_and_samples(unc, unc.bound_samples))
    _BOX[:] = [(knee, unc, box)]
    return box


def stack_setups(setups: list[ClosedLoopSetup], repeats) -> ClosedLoopSetup:
    """One batch setup whose rows are ``repeats[i]`` copies of ``setups[i]`` (same grid and plant knee).

    The setups differ in their reference, feedforward and ρ (e.g. the paper's cases); the
    plant's knee and the gyroscopic term are taken from the first.
    """
    repeats = [int(r) for r in repeats]
    first = setups[0]
    for other in setups[1:]:
        if other.time.size != first.time.size or not math.isclose(other.period, first.period):
            raise UnloaderError("stacked setups need the same time grid")
    col = lambda x: np.broadcast_to(np.asarray(x, dtype=float), first.time.shape)  # noqa: E731
    ref = np.stack([s.ref for s in setups], axis=2)  # one column per setup, ``row_source`` says which row follows which
    ff = np.stack([col(s.feedforward) for s in setups], axis=1)
    per_row = lambda name: np.concatenate([np.full(r, float(getattr(s, name))) for s, r in zip(setups, repeats)])  # noqa: E731
    return dataclasses.replace(first, ref=ref, feedforward=ff, rho=per_row("rho"), model_bound=per_row("model_bound"),
                               margin=per_row("margin"), boundary_layer=per_row("boundary_layer"),
                               row_source=np.repeat(np.arange(len(setups)), repeats))


def _one_column_per_row(setup: ClosedLoopSetup) -> ClosedLoopSetup:
    """``setup`` with ``ref``/``feedforward`` repeated to one column per row (``row_source`` resolved)."""
    if setup.row_source is None:
        return setup
    src = setup.row_source
    return dataclasses.replace(setup, ref=setup.ref[:, :, src], feedforward=np.asarray(setup.feedforward)[:, src],
                               row_source=None)


def _metrics(setup: ClosedLoopSetup, error, command, t_max):
    mask = setup.metric_mask
    e = error[..., mask]
    return dict(
        max_abs_error_rad=np.max(np.abs(e), axis=-1),
        rms_error_rad=np.sqrt(np.mean(e**2, axis=-1)),
        saturated_time_s=np.sum(np.abs(command) > t_max, axis=-1) * setup.dt,
        peak_command_nm=np.max(np.abs(command), axis=-1),
    )


def accepted(cfg: ControlConfig, max_abs_error_rad, rms_error_rad):
    """The acceptance criterion: max |e| ≤ max_error_deg and RMS e ≤ rms_error_deg (arrays ok)."""
    return (np.asarray(max_abs_error_rad) <= math.radians(cfg.max_error_deg)) & (
        np.asarray(rms_error_rad) <= math.radians(cfg.rms_error_deg)
    )


_HISTORIES = ("theta", "omega", "command", "torque", "robust", "knee_torque", "MCF", "LCF")


def simulate_aba(setup: ClosedLoopSetup, d: np.ndarray, *, t_max: float | None = None, rho: float | None = None,
                 theta0: float | None = None) -> dict:
    """Scalar closed loop with Pinocchio ABA, plain floats per step; histories as a dict of arrays (SI).

    Without gravity the plant's θ̈ is D⁻¹τ exactly (the bias of a rotation about the hinge axis
    is zero), so the loop runs compiled (:func:`pipeline.control.compiled.run_scalar`) with D⁻¹
    taken from ``pin.aba`` at τ = 1: the same floating-point operations as
    :func:`simulate_aba_python`, which stays the reference (and the path with gravity or
    without numba).
    """
    cfg = setup.cfg
    if setup.ref.ndim != 2:
        raise UnloaderError("the scalar path simulates one reference, not a batch")
    if setup.gravity or not compiled.available() or (setup.knee is not None and setup.knee.batch is not None):
        return simulate_aba_python(setup, d, t_max=t_max, rho=rho, theta0=theta0)
    plant = FrontalPlant(setup.inertia, 0.0)
    return compiled.run_scalar(
        setup, d, t_max=float(cfg.t_max_nm if t_max is None else t_max), rho=float(setup.rho if rho is None else rho),
        eps=float(setup.boundary_layer), theta=float(setup.ref[0, 0] + (cfg.initial_error_rad if theta0 is None else theta0)),
        omega=float(setup.ref[1, 0]), dinv=plant.acceleration(0.0, 0.0, 1.0),
        knee=setup.knee,
    )


def simulate_aba_python(setup: ClosedLoopSetup, d: np.ndarray, *, t_max: float | None = None, rho: float | None = None,
                        theta0: float | None = None) -> dict:
    """:func:`simulate_aba` in Python: one ``pin.aba`` call and plain floats per step (the reference path)."""
    cfg, gains, I = setup.cfg, setup.gains, setup.inertia
    if setup.ref.ndim != 2:
        raise UnloaderError("the scalar path simulates one reference, not a batch")
    t_max = float(cfg.t_max_nm if t_max is None else t_max)
    rho = float(setup.rho if rho is None else rho)
    eps = float(setup.boundary_layer)
    plant = FrontalPlant(I, setup.gravity)
    n, dt, stop = setup.time.size, setup.dt, float(setup.hard_stop)
    theta = float(setup.ref[0, 0] + (cfg.initial_error_rad if theta0 is None else theta0))
    omega = float(setup.ref[1, 0])
    out = {k: [0.0] * n for k in _HISTORIES}
    r0s, r1s, r2s = (row.tolist() for row in setup.ref)
    nonlinear = setup.nonlinear.tolist()
    ff = np.broadcast_to(np.asarray(setup.feedforward, dtype=float), setup.time.shape).tolist()
    ds = np.asarray(d, dtype=float).tolist()
    knee = KneeFloat(setup.knee) if setup.knee is not None else None
    u, tau_k, f_m, f_l = 0.0, 0.0, 0.0, 0.0
    h_theta, h_omega, h_command, h_torque, h_robust, h_knee, h_mcf, h_lcf = (out[name] for name in _HISTORIES)
    with_gravity = bool(setup.gravity)
    for k in range(n):
        grav = plant.gravity(theta) if with_gravity else 0.0
        command, v = brace_command_float(theta, omega, r0s[k], r1s[k], r2s[k], nonlinear[k] + grav + ff[k], gains, rho, eps)
        torque = t_max if command > t_max else (-t_max if command < -t_max else command)
        if knee is not None:
            tau_k, f_m, f_l, u = knee.step(k, theta, u)
        h_theta[k], h_omega[k], h_command[k], h_torque[k] = theta, omega, command, torque
        h_robust[k], h_knee[k], h_mcf[k], h_lcf[k] = v, tau_k, f_m, f_l
        theta, omega = hard_stop_float(*plant.step(theta, omega, torque + ds[k] - nonlinear[k] + tau_k, dt), stop)
    return {k: np.array(v) for k, v in out.items()}


def simulate_batch(setup: ClosedLoopSetup, d: np.ndarray, *, t_max=None, rho=None, theta0=None, record: bool = False,
                   keep_from: int | None = None, stop_failed=False, first_pass=None) -> dict:
    """Vectorised closed loop over a batch (numpy); d has shape (B, n) or (n,).

    ``t_max``, ``rho``, ``theta0`` (initial error, rad) may be scalars or (B,) arrays. Returns
    the summary metrics as (B,) arrays, plus histories (B, n) when ``record``; with
    ``keep_from`` = k the angle θ, MCF and LCF of steps ≥ k (e.g. the last cycle) as (B, n − k).
    ``stop_failed`` (bool or (B,) bool): rows whose only use is :func:`accepted` — the compiled
    loop may stop such a row at the step its max |e| or RMS e already exceeds the acceptance
    (both only grow), so its metrics are those of the steps run (still rejected) and its kept
    cycle nan; the acceptance of every row is the same as without. ``first_pass`` ((B,) int, or
    None): rows of one group (≥ 0; its rows contiguous, e.g. one target's levels in ascending
    order) are run in order and those after the group's first accepted row are not simulated
    by the compiled loop (nan metrics: not accepted), so the first accepted row of each group is
    the same as without; −1: always simulated. The numpy path simulates every row.

    Example
    -------
    >>> from pipeline.control.trajectory import synthetic_desired_kaa
    >>> t = np.linspace(0.0, 1.1, 111)
    >>> cfg = ControlConfig(n_cycles=1)
    >>> setup = prepare(t, synthetic_desired_kaa(t), cfg)
    >>> from pipeline.control.disturbance import default_disturbance
    >>> d = default_disturbance(setup.time, setup.period, cfg.disturbance, cfg.rho_nm, seeds=range(4))
    >>> simulate_batch(setup, d)["max_abs_error_rad"].shape
    (4,)
    """
    cfg, gains, I = setup.cfg, setup.gains, setup.inertia
    d = np.asarray(d, dtype=float)
    n = setup.time.size
    compact = setup.row_source is not None and not record and compiled.available()
    if not compact:
        setup = _one_column_per_row(setup)
    columns = setup.row_source.size if setup.row_source is not None else (setup.ref.shape[2] if setup.ref.ndim == 3 else 1)
    rows = [d.shape[0] if d.ndim == 2 else 1, columns]
    if setup.knee is not None and setup.knee.batch:
        rows.append(setup.knee.batch)
    for name, value in (("t_max", t_max), ("rho", rho), ("theta0", theta0)):
        rows.append(np.size(value) if value is not None else 1)
    B = max(rows)
    t_max = np.broadcast_to(np.asarray(cfg.t_max_nm if t_max is None else t_max, dtype=float), (B,))
    rho = np.broadcast_to(np.asarray(setup.rho if rho is None else rho, dtype=float), (B,))
    eps = np.broadcast_to(np.asarray(setup.boundary_layer, dtype=float), (B,))
    theta0 = np.broadcast_to(np.asarray(cfg.initial_error_rad if theta0 is None else theta0, dtype=float), (B,))
    dt, g, stop = setup.dt, setup.gravity, setup.hard_stop
    ref, knee = setup.ref, setup.knee
    ff = np.asarray(setup.feedforward, dtype=float)
    start = ref[:, 0][:, setup.row_source] if compact else ref[:, 0]  # θ_des, θ̇_des at the first step, per row
    theta = start[0] + theta0.copy()
    omega = np.broadcast_to(start[1], (B,)).copy()
    if not record and compiled.available():  # the same loop, row by row in compiled code
        drive = (d.T if d.ndim == 2 else d[:, None]) - setup.nonlinear[:, None]
        return compiled.run(setup, drive, theta, omega, t_max, rho, eps, bool(np.all(eps > 0)), keep_from,
                            stop_failed=stop_failed, first_pass=first_pass)
    dT = np.ascontiguousarray(np.broadcast_to(d if d.ndim == 2 else d[None, :], (B, n)).T)  # time-major
    u = np.zeros(B)
    mask = setup.metric_mask
    hist = {k: np.empty((n, B)) for k in _HISTORIES} if record else None  # time-major while simulating
    kept = {k: np.empty((B, n - keep_from)) for k in ("theta", "MCF", "LCF")} if keep_from is not None else None
    errors, commands = np.empty((n, B)), np.empty((n, B))  # the metrics are reduced after the loop
    tau_k = f_m = f_l = np.zeros(B)
    known = setup.nonlinear
    drive = dT - known[:, None]  # d − (I_bη − I_bζ) ω_η ω_ζ, per step: what the plant gets besides T and τ_knee
    use_layer = bool(np.all(eps > 0))
    inv_eps = 1.0 / eps if use_layer else None
    I_f, kp, kd, lam, inv_I = gains.inertia, gains.kp, gains.kd, gains.lam, 1.0 / I.frontal
    # the known part of the command per step, (n, B) or (n, 1): (I θ̈_des + gyroscopic) + feedforward
    column = lambda a: a[:, None] if a.ndim == 1 else a  # noqa: E731
    base = column(I_f * ref[2]) + known[:, None]
    base = base + (column(ff) if ff.ndim else ff)
    r0s = ref[0] if ref.ndim == 3 else ref[0][:, None]
    r1s = ref[1] if ref.ndim == 3 else ref[1][:, None]
    neg_t_max = -t_max
    minimum, maximum = np.minimum, np.maximum
    for k in range(n):
        e = theta - r0s[k]
        ed = omega - r1s[k]
        if use_layer:
            v = rho * minimum(maximum((ed + lam * e) * inv_eps, -1.0), 1.0)
        else:
            v = rho * np.sign(ed + lam * e)
        command = base[k] - kp * e - kd * ed - v
        if g:
            command = command + gravity_torque(theta, I, g)
        torque = minimum(maximum(command, neg_t_max), t_max)  # = saturate(); np.clip is slower per call
        errors[k] = e
        commands[k] = command
        if knee is not None:
            tau_k, f_m, f_l, u = knee_step_batch(knee, k, theta, u)
        if record:
            for name, value in zip(_HISTORIES, (theta, omega, command, torque, v, tau_k, f_m, f_l)):
                hist[name][k] = value
        if kept is not None and k >= keep_from:
            kept["theta"][:, k - keep_from], kept["MCF"][:, k - keep_from], kept["LCF"][:, k - keep_from] = theta, f_m, f_l
        if g:
            omega = omega + dt * numpy_acceleration(theta, torque + drive[k] + tau_k, I, g)
        else:
            omega = omega + (dt * inv_I) * (torque + drive[k] + tau_k)
        theta, omega = hard_stop(theta + dt * omega, omega, stop)
    masked = np.abs(errors[mask])
    abs_command = np.abs(commands)
    out = dict(
        max_abs_error_rad=np.max(masked, axis=0, initial=0.0),
        rms_error_rad=np.sqrt(np.add.reduce(masked * masked, axis=0) / max(int(mask.sum()), 1)),
        saturated_time_s=np.count_nonzero(abs_command > t_max, axis=0) * dt, peak_command_nm=np.max(abs_command, axis=0),
    )
    if record:
        hist = {name: np.ascontiguousarray(values.T) for name, values in hist.items()}
    if record:
        out.update(hist)
    if kept is not None:
        out["kept"] = kept
    return out


def _on_stop(theta, stop: float):
    return (np.abs(theta) >= stop * (1 - 1e-12)) if stop > 0 else np.zeros(np.shape(theta), dtype=bool)


def _result(setup: ClosedLoopSetup, d: np.ndarray, hist: dict, *, t_max: float, rho: float, method: str) -> ControlResult:
    error = hist["theta"] - setup.ref[0]
    m = _metrics(setup, error, hist["command"], t_max)
    duration = setup.time.size * setup.dt
    return ControlResult(
        time=setup.time, theta_des=setup.ref[0].copy(), theta=hist["theta"], error=error,
        error_rate=hist["omega"] - setup.ref[1], torque_command=hist["command"], torque=hist["torque"],
        robust=hist["robust"], disturbance=d, nonlinear=setup.nonlinear, knee_torque=hist["knee_torque"],
        feedforward=np.broadcast_to(np.asarray(setup.feedforward, dtype=float), setup.time.shape).copy(),
        MCF=hist["MCF"], LCF=hist["LCF"],
        t_max_nm=float(t_max), rho_nm=float(rho), rho_disturbance_nm=float(setup.rho_disturbance),
        model_error_bound_nm=float(setup.model_bound), tracking_margin_nm=float(setup.margin),
        stiffness_bound_nm=float(setup.stiffness_bound),
        boundary_layer_rad_s=float(setup.boundary_layer),
        saturated_time_s=float(m["saturated_time_s"]), saturated_fraction=float(m["saturated_time_s"]) / duration,
        max_abs_error_rad=float(m["max_abs_error_rad"]), rms_error_rad=float(m["rms_error_rad"]),
        peak_command_nm=float(m["peak_command_nm"]), peak_torque_nm=float(np.max(np.abs(hist["torque"]))),
        hard_stop_rad=float(setup.hard_stop),
        hard_stop_time_s=float(np.sum(_on_stop(hist["theta"], setup.hard_stop))) * setup.dt,
        accepted=bool(accepted(setup.cfg, m["max_abs_error_rad"], m["rms_error_rad"])),
        knee_coupled=setup.knee is not None,
        period_s=setup.period, sample_rate_hz=setup.cfg.sample_rate_hz, method=method, integrator=INTEGRATOR,
        gains=setup.gains, inertia=setup.inertia,
    )


def control_stage(
    time,
    theta_des,
    cfg: ControlConfig | None = None,
    *,
    omega_eta=None,
    omega_zeta=None,
    inertia=None,
    disturbance=None,
    knee: KneeCycle | None = None,
    hard_stop: float | None = None,
    method: str = "aba",
    t_max: float | None = None,
    rho: float | None = None,
    cases=None,
) -> ControlResult:
    """Track θ_des (one gait cycle, rad, on ``time`` in s) for ``cfg.n_cycles`` cycles.

    ``omega_eta``, ``omega_zeta`` (rad/s, on ``time``) give the gyroscopic term of Eq. 10
    (zero if not given); ``inertia`` a :class:`BraceInertia` (default from ``cfg.inertia``);
    ``disturbance`` None (the default shape + noise of ``cfg.disturbance``), a function of
    time (s) returning N·m, or a (time, values) pair repeated periodically; ``knee`` the knee
    over the cycle (:func:`pipeline.control.knee.knee_cycle`; None = free rotation);
    ``hard_stop`` the [brace] hard_stop, rad. ``t_max``/``rho`` override the config (ρ: the
    whole robust amplitude). ``method`` 'aba' (Pinocchio) or 'numpy'. ``cases`` is accepted and
    ignored (the sweep's per-case references). Raises :class:`UnloaderError` for malformed
    inputs, a d(t) beyond rho_nm, or a θ_des beyond the hinge hard stops.

    Example
    -------
    >>> from pipeline.control.trajectory import synthetic_desired_kaa
    >>> t = np.linspace(0.0, 1.1, 111)
    >>> r = control_stage(t, synthetic_desired_kaa(t), ControlConfig(n_cycles=1))
    >>> r.accepted, r.saturated_time_s
    (True, 0.0)
    """
    cfg = ControlConfig() if cfg is None else cfg
    setup = prepare(time, theta_des, cfg, omega_eta=omega_eta, omega_zeta=omega_zeta, inertia=inertia, knee=knee,
                    hard_stop=hard_stop)
    t_max = cfg.t_max_nm if t_max is None else float(t_max)
    rho = setup.rho if rho is None else float(rho)
    bound = cfg.rho_nm if rho is None else max(cfg.rho_nm, rho)  # the bound of d(t)
    d = evaluate_disturbance(disturbance, setup.t0 + setup.time, setup.period, cfg.disturbance, bound, t0=setup.t0)
    if method == "aba":
        hist = simulate_aba(setup, d, t_max=t_max, rho=rho)
    elif method == "numpy":
        hist = {k: v[0] for k, v in simulate_batch(setup, d, t_max=t_max, rho=rho, record=True).items() if k in _HISTORIES}
    else:
        raise UnloaderError(f"method must be 'aba' or 'numpy', not {method!r}")
    return _result(setup, d, hist, t_max=t_max, rho=rho, method=method)
