"""Saturation sweep, the required brace torque per correction, and the Monte Carlo over the uncertain knee.

Everything here is one vectorised batch per round (:func:`~pipeline.control.simulate.simulate_batch`):

- :func:`torque_sweep` — round 0: every correction without saturation (its unclipped peak
  command) and the tracked correction at the table's levels; round 1: each correction at a
  grid of ``grid`` levels from 0 to its unclipped peak (the tracked correction's rows are the
  unloading-per-torque curve: the last simulated cycle of θ is kept); round 2: the same grid
  inside the bracket round 1 found. The smallest acceptable T_max (the required torque) is
  then known to (peak/(grid − 1))/(grid − 1), and "verified_above" says that every grid level
  above it passed (the error does not increase with T_max on that grid). The other cases' rows
  run in ascending order and stop at their first passing level (the levels above it do not
  change the first pass: they are not simulated), and a row stops at the step it fails.
- :func:`monte_carlo` — the plant's knee drawn from [control.uncertainty] (K1, K2, arms,
  axial load) and d(t) from its seed, the controller nominal; the required torque per sample
  by vectorised bisection.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from pipeline.control.config import ControlConfig
from pipeline.control.disturbance import default_disturbance, evaluate_disturbance
from pipeline.control.knee import perturbed_cycle, sample_box
from pipeline.control.simulate import accepted, prepare, simulate_batch, stack_setups
from pipeline.errors import UnloaderError
from pipeline.params import quantity

PAPER_T_MAX = (20.0, 25.0, 27.4, 27.5, 27.6, 28.0)
_BRACKET = 0.6  # Monte Carlo: bisect in [0.6, 1] x the unclipped peak first (falls back to [0, 0.6] if it all passes)


@dataclass
class SweepResult:
    """Tracking error against saturation level, the required torque per correction, the unloading curve's θ."""

    t_max_nm: np.ndarray = quantity("N·m", "saturation levels of the table")
    max_abs_error_rad: np.ndarray = quantity("rad", "max |e| per level")
    rms_error_rad: np.ndarray = quantity("rad", "RMS e per level")
    saturated_time_s: np.ndarray = quantity("s", "time in saturation per level")
    accepted: np.ndarray = quantity("", "acceptance per level")
    smallest_t_max_nm: float = quantity("N·m", "required brace torque: smallest acceptable T_max of the tracked correction; nan if none")
    bisection_tol_nm: float = quantity("N·m", "width of the final bracket of smallest_t_max_nm")
    unsaturated_peak_nm: float = quantity("N·m", "peak |T_command| without saturation")
    unsaturated_max_abs_error_rad: float = quantity("rad", "max |e| without saturation")
    verified_above: bool = quantity("", "every grid level between smallest_t_max_nm and the unsaturated peak also passes")
    max_error_deg: float = quantity("deg", "acceptance: max |e|")
    rms_error_deg: float = quantity("deg", "acceptance: RMS e")
    method: str = quantity("", "simulation path")
    knee_coupled: bool = quantity("", "the plant carried the knee's contact moment")
    rho_nm: float = quantity("N·m", "robust amplitude ρ of the tracked correction")
    rho_disturbance_nm: float = quantity("N·m", "bound of d(t) ([control] rho_nm)")
    model_error_bound_nm: float = quantity("N·m", "bound of the nominal knee model's error (tracked correction)")
    tracking_margin_nm: float = quantity("N·m", "knee-torque change the accepted tracking error allows (tracked correction, nominal knee)")
    stiffness_bound_nm: float = quantity("N·m", "the same over the uncertainty box (part of ρ)")
    contact_moment_change_nm: float = quantity("N·m", "peak brace torque the nominal knee needs to hold the tracked θ_des: max |τ̂_knee(θ_des)|")
    case_names: list = quantity("", "names of the corrections whose required torque is reported")
    case_required_t_max_nm: np.ndarray = quantity("N·m", "required torque per case (nan: untrackable or beyond the stops)")
    case_unsaturated_peak_nm: np.ndarray = quantity("N·m", "unclipped peak command per case")
    case_contact_moment_change_nm: np.ndarray = quantity("N·m", "max |τ̂_knee(θ_des)| per case")
    case_notes: list = quantity("", "per case: '' or why it has no required torque")
    curve_t_max_nm: np.ndarray = quantity("N·m", "saturation levels of the unloading curve (tracked correction)")
    curve_max_abs_error_rad: np.ndarray = quantity("rad", "max |e| per curve level")
    curve_time: np.ndarray = quantity("s", "last simulated cycle, on the trial's clock (mod the period)")
    curve_theta: np.ndarray = quantity("rad", "closed-loop θ over the last cycle per curve level (levels, samples)")
    curve_theta_natural: np.ndarray = quantity("rad", "natural (unbraced) adduction angle over the last cycle")
    curve_theta_des: np.ndarray = quantity("rad", "θ_des over the last cycle")
    period_s: float = quantity("s", "gait-cycle period")

    def table(self) -> str:
        """The sweep as a text table (degrees at this edge)."""
        lines = ["T_max [N·m]  max|e| [deg]  RMS e [deg]  saturated [s]  accepted"]
        for row in zip(self.t_max_nm, self.max_abs_error_rad, self.rms_error_rad, self.saturated_time_s, self.accepted):
            lines.append(f"{row[0]:11.3f}  {math.degrees(row[1]):12.4f}  {math.degrees(row[2]):11.4f}  {row[3]:13.4f}  {bool(row[4])}")
        lines.append(
            f"required brace torque (smallest acceptable T_max) = {self.smallest_t_max_nm:.2f} N·m "
            f"(±{self.bisection_tol_nm:.2f}); unsaturated peak |T| = {self.unsaturated_peak_nm:.2f} N·m; "
            f"all grid levels above pass: {self.verified_above}"
        )
        if self.knee_coupled:
            lines.append(
                f"knee-coupled plant: holding θ_des takes up to {self.contact_moment_change_nm:.2f} N·m of contact moment; "
                f"ρ = {self.rho_nm:.2f} N·m = d bound {self.rho_disturbance_nm:.2f} + model error {self.model_error_bound_nm:.2f} "
                f"+ stiffness term {self.stiffness_bound_nm:.2f} (accepted-error margin, nominal knee: {self.tracking_margin_nm:.2f})"
            )
        for name, req, peak, note in zip(self.case_names, self.case_required_t_max_nm, self.case_unsaturated_peak_nm,
                                         self.case_notes):
            lines.append(f"  {name:<15} required {req:7.2f} N·m (unsaturated peak {peak:7.2f} N·m)" + (f"  {note}" if note else ""))
        return "\n".join(lines)


def _bisect(passes, lo, hi, tol: float):
    """Vectorised bisection: smallest x in [lo, hi] with passes(x) True, assuming hi passes, lo fails."""
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    while np.max(hi - lo) > tol:
        mid = 0.5 * (lo + hi)
        ok = passes(mid)
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    return hi


def _first_pass(ok: np.ndarray) -> np.ndarray:
    """Per row of a (targets, grid) acceptance table, the first passing column (grid − 1 if only the last)."""
    return np.argmax(ok, axis=1)


def torque_sweep(
    time,
    theta_des,
    cfg: ControlConfig | None = None,
    t_max_values=PAPER_T_MAX,
    *,
    omega_eta=None,
    omega_zeta=None,
    inertia=None,
    disturbance=None,
    knee=None,
    hard_stop: float | None = None,
    cases: dict | None = None,
    grid: int = 32,
    tol: float | None = None,
    method: str = "numpy",
) -> SweepResult:
    """Each T_max of ``t_max_values`` (N·m), the required torque of θ_des and of each of ``cases``, the curve.

    ``cases`` maps a name to another θ_des on ``time`` (e.g. the paper's cases); a case the
    brace cannot track (beyond the hinge stops) gets nan. Same reference grid, inertia, knee and
    d(t) realisation for every row. ``tol`` is accepted for compatibility: the final bracket
    is set by ``grid``. ``method`` must be 'numpy' (the one vectorised batch).

    Example
    -------
    >>> from pipeline.control.trajectory import synthetic_desired_kaa
    >>> t = np.linspace(0.0, 1.1, 111)
    >>> s = torque_sweep(t, synthetic_desired_kaa(t), ControlConfig(n_cycles=1), (10.0, 20.0), grid=8)
    >>> s.accepted.tolist()
    [False, True]
    """
    if method != "numpy":
        raise UnloaderError("the sweep runs as one vectorised batch: method must be 'numpy'")
    cfg = ControlConfig() if cfg is None else cfg
    kw = dict(omega_eta=omega_eta, omega_zeta=omega_zeta, inertia=inertia, knee=knee, hard_stop=hard_stop)
    tracked = prepare(time, theta_des, cfg, **kw)
    names, targets, notes = ["tracked"], [tracked], {}
    for name, values in (cases or {}).items():
        try:
            targets.append(prepare(time, values, cfg, **kw))
            names.append(name)
        except UnloaderError as exc:  # beyond the hinge stops: reported as nan, with the reason
            notes[name] = str(exc).split(":")[0]
    d = evaluate_disturbance(disturbance, tracked.t0 + tracked.time, tracked.period, cfg.disturbance, cfg.rho_nm, t0=tracked.t0)
    values = np.asarray(t_max_values, dtype=float)
    T = len(targets)
    m = tracked.steps_per_cycle
    keep_from = max(tracked.time.size - m, 0)

    # round 0: every target unsaturated, the tracked one at the table's levels
    setup0 = stack_setups(targets + [tracked], [1] * T + [values.size])
    r0 = simulate_batch(setup0, d, t_max=np.concatenate([np.full(T, math.inf), values]))
    free_peak, free_ok = r0["peak_command_nm"][:T], accepted(cfg, r0["max_abs_error_rad"][:T], r0["rms_error_rad"][:T])

    # round 1: a grid from 0 to each target's peak; the tracked rows are the unloading curve
    hi = free_peak * (1 + 1e-9) + 1e-9
    levels1 = np.linspace(0.0, 1.0, grid)[None, :] * hi[:, None]
    # only the tracked rows' errors and cycles are kept: the other rows may stop once they fail, and only
    # their first passing level matters (the levels above it are not simulated)
    not_tracked = np.repeat(np.arange(T), grid) > 0
    groups = np.where(not_tracked, np.repeat(np.arange(T), grid), -1)
    r1 = simulate_batch(stack_setups(targets, [grid] * T), d, t_max=levels1.ravel(), keep_from=keep_from,
                        stop_failed=not_tracked, first_pass=groups)
    ok1 = accepted(cfg, r1["max_abs_error_rad"], r1["rms_error_rad"]).reshape(T, grid)
    j = _first_pass(ok1)
    lo2 = levels1[np.arange(T), np.maximum(j - 1, 0)]
    hi2 = levels1[np.arange(T), j]

    # round 2: the same grid inside each bracket
    levels2 = lo2[:, None] + np.linspace(0.0, 1.0, grid)[None, :] * (hi2 - lo2)[:, None]
    r2 = simulate_batch(stack_setups(targets, [grid] * T), d, t_max=levels2.ravel(), stop_failed=True,
                        first_pass=groups)  # acceptance only; the tracked rows all (verified_above)
    ok2 = accepted(cfg, r2["max_abs_error_rad"], r2["rms_error_rad"]).reshape(T, grid)
    required = levels2[np.arange(T), _first_pass(ok2)]
    required = np.where(free_ok & ok1.any(axis=1), required, np.nan)
    step = (hi2 - lo2) / max(grid - 1, 1)
    verified = bool(free_ok[0] and np.all(ok1[0, j[0]:]) and np.all(ok2[0, np.argmax(ok2[0]):]))

    per_case = {name: (req, peak, float(np.max(np.abs(np.asarray(s.feedforward)))))
                for name, req, peak, s in zip(names, required, free_peak, targets)}
    case_names = [name for name in (cases or {})]
    case_rows = [per_case.get(name, (math.nan, math.nan, math.nan)) for name in case_names]
    table_max, table_rms = r0["max_abs_error_rad"][T:], r0["rms_error_rad"][T:]
    last = slice(keep_from, None)
    return SweepResult(
        t_max_nm=values, max_abs_error_rad=table_max, rms_error_rad=table_rms, saturated_time_s=r0["saturated_time_s"][T:],
        accepted=accepted(cfg, table_max, table_rms), smallest_t_max_nm=float(required[0]), bisection_tol_nm=float(step[0]),
        unsaturated_peak_nm=float(free_peak[0]), unsaturated_max_abs_error_rad=float(r0["max_abs_error_rad"][0]),
        verified_above=verified, max_error_deg=cfg.max_error_deg, rms_error_deg=cfg.rms_error_deg, method=method,
        knee_coupled=tracked.knee is not None, rho_nm=float(tracked.rho), rho_disturbance_nm=float(tracked.rho_disturbance),
        model_error_bound_nm=float(tracked.model_bound), tracking_margin_nm=float(tracked.margin),
        stiffness_bound_nm=float(tracked.stiffness_bound),
        contact_moment_change_nm=per_case["tracked"][2],
        case_names=case_names, case_required_t_max_nm=np.array([r[0] for r in case_rows], dtype=float),
        case_unsaturated_peak_nm=np.array([r[1] for r in case_rows], dtype=float),
        case_contact_moment_change_nm=np.array([r[2] for r in case_rows], dtype=float),
        case_notes=[notes.get(name, "" if np.isfinite(per_case.get(name, (np.nan,))[0]) else "not trackable unsaturated")
                    for name in case_names],
        curve_t_max_nm=levels1[0], curve_max_abs_error_rad=r1["max_abs_error_rad"][:grid],
        curve_time=tracked.t0 + tracked.time[last] - tracked.time[keep_from],
        curve_theta=r1["kept"]["theta"][:grid],
        curve_theta_natural=(tracked.knee.theta_natural[last] if tracked.knee is not None else tracked.ref[0, last]).copy(),
        curve_theta_des=tracked.ref[0, last].copy(), period_s=tracked.period,
    )


def _twice(setup, per_row_knee: bool):
    """The batch setup with every row repeated once more (a per-row plant knee included)."""
    import dataclasses

    if not per_row_knee:
        return setup
    kg = setup.knee
    cat = lambda a: np.concatenate([a, a], axis=1) if np.ndim(a) == 2 else a  # noqa: E731
    knee = dataclasses.replace(
        kg, delta_M=cat(kg.delta_M), delta_L=cat(kg.delta_L), r_MA=cat(kg.r_MA), r_LA=cat(kg.r_LA),
        F_total=cat(kg.F_total), moment0=cat(kg.moment0),
        K1=np.concatenate([kg.K1, kg.K1]) if np.ndim(kg.K1) else kg.K1,
        K2=np.concatenate([kg.K2, kg.K2]) if np.ndim(kg.K2) else kg.K2,
    )
    return dataclasses.replace(setup, knee=knee)


@dataclass
class MonteCarloResult:
    """Distributions over the uncertain knee and d(t) (one sample per seed)."""

    seeds: np.ndarray = quantity("", "noise seeds of d(t)")
    max_abs_error_rad: np.ndarray = quantity("rad", "max |e| at the configured T_max")
    rms_error_rad: np.ndarray = quantity("rad", "RMS e at the configured T_max")
    accepted: np.ndarray = quantity("", "acceptance at the configured T_max")
    peak_command_nm: np.ndarray = quantity("N·m", "peak |T_command| (at the configured T_max)")
    required_t_max_nm: np.ndarray = quantity("N·m", "smallest acceptable T_max per sample (nan: none)")
    k1_factor: np.ndarray = quantity("1", "K1 of the sample's plant / nominal (1 without knee)")
    k2_factor: np.ndarray = quantity("1", "K2 of the sample's plant / nominal")
    load_factor: np.ndarray = quantity("1", "axial load of the sample's plant / nominal")
    d_r_MA: np.ndarray = quantity("m", "medial arm offset")
    d_r_LA: np.ndarray = quantity("m", "lateral arm offset")
    t_max_nm: float = quantity("N·m", "configured saturation")
    bisection_tol_nm: float = quantity("N·m", "bisection bracket width")
    n_cycles: int = quantity("", "gait cycles simulated per sample")
    knee_coupled: bool = quantity("", "the plant carried the (perturbed) knee")
    runtime_s: float = quantity("s", "wall time of the whole Monte Carlo")
    cpu_s: float = quantity("s", "CPU time of this process for the whole Monte Carlo (less sensitive to a loaded machine)")

    def summary(self) -> str:
        """Percentiles of the distributions, degrees and N·m at this edge."""
        pct = (5, 50, 95, 100)
        e = np.degrees(self.max_abs_error_rad)
        req = self.required_t_max_nm
        what = "contact stiffness, arms, axial load and d(t)" if self.knee_coupled else "d(t)"
        lines = [
            f"{self.seeds.size} samples over {what}, T_max = {self.t_max_nm:.2f} N·m, {self.n_cycles} cycle(s), "
            f"{self.runtime_s:.2f} s wall, {self.cpu_s:.2f} s CPU; accepted {self.accepted.mean():.1%}",
            "max|e| [deg]      p5/p50/p95/max: " + " / ".join(f"{np.percentile(e, p):.4f}" for p in pct),
            "peak |T_cmd| [N·m] p5/p50/p95/max: " + " / ".join(f"{np.percentile(self.peak_command_nm, p):.3f}" for p in pct),
        ]
        if np.any(np.isfinite(req)):
            lines.append("required T_max [N·m] p5/p50/p95/max: " + " / ".join(f"{np.nanpercentile(req, p):.3f}" for p in pct))
            lines.append(f"required torque p50 = {np.nanpercentile(req, 50):.2f} N·m, p95 = {np.nanpercentile(req, 95):.2f} N·m"
                         f" ({np.isnan(req).sum()} samples untrackable)")
        return "\n".join(lines)


def monte_carlo(
    time,
    theta_des,
    cfg: ControlConfig | None = None,
    n_seeds: int = 1000,
    *,
    first_seed: int | None = None,
    omega_eta=None,
    omega_zeta=None,
    inertia=None,
    knee=None,
    hard_stop: float | None = None,
    required_torque: bool = True,
    tol: float = 2.0,
    n_cycles: int | None = None,
    disturbance=None,
    cases=None,
) -> MonteCarloResult:
    """Closed loop over ``n_seeds`` samples at once (numpy): d(t) per seed and, with a ``knee``, a perturbed plant.

    Seeds are ``first_seed + arange(n_seeds)`` (default ``cfg.disturbance.seed``); the knee of
    sample i is drawn from [control.uncertainty] with seed ``first_seed`` (K1, K2 log-uniform,
    arms and axial load uniform); the controller keeps the nominal knee. With
    ``required_torque`` each sample's smallest acceptable T_max is bisected to ``tol`` (N·m),
    first in [0.6, 1] × its unclipped peak command, then in [0, 0.6] × for samples that passed
    at every level tried.
    ``n_cycles`` defaults to the config's (the loop starts on the reference, so one cycle
    already holds the steady demand). ``disturbance``/``cases`` are accepted and ignored.

    Example
    -------
    >>> from pipeline.control.trajectory import synthetic_desired_kaa
    >>> t = np.linspace(0.0, 1.1, 111)
    >>> mc = monte_carlo(t, synthetic_desired_kaa(t), ControlConfig(n_cycles=1), 8, required_torque=False)
    >>> mc.max_abs_error_rad.shape
    (8,)
    """
    start, start_cpu = _time.perf_counter(), _time.process_time()
    cfg = ControlConfig() if cfg is None else cfg
    first = cfg.disturbance.seed if first_seed is None else first_seed
    seeds = first + np.arange(n_seeds)
    ones = np.ones(n_seeds)
    factors = dict(k1_factor=ones, k2_factor=ones, load_factor=ones, d_r_MA=0 * ones, d_r_LA=0 * ones)
    plant_knee = None
    if knee is not None and cfg.knee_coupling:
        p = sample_box(cfg.uncertainty, n_seeds, first)
        factors = dict(k1_factor=p.k1_factor, k2_factor=p.k2_factor, load_factor=p.load_factor, d_r_MA=p.d_r_MA, d_r_LA=p.d_r_LA)
        plant_knee = perturbed_cycle(knee, p)
    setup = prepare(time, theta_des, cfg, omega_eta=omega_eta, omega_zeta=omega_zeta, inertia=inertia, knee=knee,
                    plant_knee=plant_knee, hard_stop=hard_stop, n_cycles=n_cycles)
    d = default_disturbance(setup.t0 + setup.time, setup.period, cfg.disturbance, cfg.rho_nm, seeds=seeds, t0=setup.t0)
    required = np.full(n_seeds, np.nan)
    if required_torque:  # the configured level and no saturation in one batch (rows twice over)
        twice = simulate_batch(_twice(setup, plant_knee is not None), np.concatenate([d, d]),
                               t_max=np.concatenate([np.full(n_seeds, cfg.t_max_nm), np.full(n_seeds, math.inf)]))
        out = {k: v[:n_seeds] for k, v in twice.items()}
        free = {k: v[n_seeds:] for k, v in twice.items()}
        ok = accepted(cfg, free["max_abs_error_rad"], free["rms_error_rad"])

        def passes(levels):
            full = np.where(ok, math.inf, 0.0)
            full[ok] = levels
            r = simulate_batch(setup, d, t_max=full)
            return accepted(cfg, r["max_abs_error_rad"], r["rms_error_rad"])[ok]

        if np.any(ok):
            peak = free["peak_command_nm"][ok]
            lo = _BRACKET * peak  # the required torque sits near the unclipped peak: bisect above a fraction of it
            found = _bisect(passes, lo, peak + tol, tol)
            low = found <= lo + tol  # passed at every level tried: the bracket's floor may be too high
            if np.any(low):
                sub = np.flatnonzero(ok)[low]

                def passes_low(levels):
                    full = np.where(ok, math.inf, 0.0)
                    full[sub] = levels
                    r = simulate_batch(setup, d, t_max=full)
                    return accepted(cfg, r["max_abs_error_rad"], r["rms_error_rad"])[sub]

                found[low] = _bisect(passes_low, np.zeros(sub.size), lo[low] + tol, tol)
            required[ok] = found
    else:
        out = simulate_batch(setup, d)
    return MonteCarloResult(
        seeds=seeds, max_abs_error_rad=out["max_abs_error_rad"], rms_error_rad=out["rms_error_rad"],
        accepted=accepted(cfg, out["max_abs_error_rad"], out["rms_error_rad"]), peak_command_nm=out["peak_command_nm"],
        required_t_max_nm=required, **factors, t_max_nm=cfg.t_max_nm, bisection_tol_nm=tol,
        n_cycles=int(round(setup.time.size / setup.steps_per_cycle)), knee_coupled=plant_knee is not None,
        runtime_s=_time.perf_counter() - start, cpu_s=_time.process_time() - start_cpu,
    )
