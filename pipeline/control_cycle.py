"""One whole gait cycle for the controller: the desired adduction angle and signals put on the cycle.

The unloading stage covers only the trial's window; a controller repeats a full cycle. This
module puts a trial's signals on the braced foot's gait cycle (:func:`on_cycle`, tapered
where the trial does not cover it), smooths them periodically (:func:`periodic_lowpass`) and
builds the desired adduction angle θ_des = θ − θ_s of a case (:func:`desired_cycle`, several
cases at once: :func:`desired_cycles`).
"""

from __future__ import annotations

import numpy as np

from typing import TYPE_CHECKING

from pipeline.normative_adduction import adduction_angle_for_trial

if TYPE_CHECKING:
    from pipeline.unloading import UnloadingResult

def _edge_taper(time, start: float, end: float, width: float) -> np.ndarray:
    """1 inside [start, end], raised-cosine down to 0 over ``width`` s inside each edge."""
    time = np.asarray(time, dtype=float)
    weight = np.ones_like(time)
    if width <= 0:
        return ((time >= start) & (time <= end)).astype(float)
    rise = np.clip((time - start) / width, 0.0, 1.0)
    fall = np.clip((end - time) / width, 0.0, 1.0)
    weight *= 0.5 - 0.5 * np.cos(np.pi * rise)
    weight *= 0.5 - 0.5 * np.cos(np.pi * fall)
    return weight


def periodic_lowpass(values, dt: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase low-pass of one period of a periodic signal (sampled every ``dt`` s).

    Applies the magnitude response of a Butterworth filter run forward and backward,
    |H(f)|² = 1 / (1 + (f/f_c)^(2·order)), in the frequency domain: exact for a periodic
    signal, with no edge transients. ``values`` holds one period without its repeated end point.

    Example
    -------
    >>> t = np.arange(100) / 100.0
    >>> y = periodic_lowpass(np.sin(2 * np.pi * t) + np.sin(2 * np.pi * 30 * t), 0.01, 6.0)
    >>> bool(np.allclose(y, np.sin(2 * np.pi * t), atol=0.01))
    True
    """
    values = np.asarray(values, dtype=float)
    spectrum = np.fft.rfft(values)
    f = np.fft.rfftfreq(values.size, dt)
    return np.fft.irfft(spectrum / (1.0 + (f / cutoff_hz) ** (2 * order)), n=values.size)


def on_cycle(cycle_time, time, values, taper_s: float) -> np.ndarray:
    """``values`` (sampled at ``time``) on the gait cycle ``cycle_time``, 0 where not covered.

    Where the trial's window ends inside the cycle, a raised-cosine taper over ``taper_s`` s
    brings the signal to 0 so the repeated cycle stays smooth (used for swing-phase signals,
    whose values there are small).

    Example
    -------
    >>> on_cycle(np.linspace(0, 1, 5), np.array([0.0, 0.5]), np.array([1.0, 1.0]), 0.0).tolist()
    [1.0, 1.0, 1.0, 0.0, 0.0]
    """
    cycle_time = np.asarray(cycle_time, dtype=float)
    time = np.asarray(time, dtype=float)
    start, end = float(cycle_time[0]), float(cycle_time[-1])
    covered = np.interp(cycle_time, time, np.asarray(values, dtype=float), left=0.0, right=0.0)
    taper = _edge_taper(
        cycle_time,
        float(time[0]) if time[0] > start else -np.inf,
        float(time[-1]) if time[-1] < end else np.inf,
        taper_s,
    )
    return covered * taper


def _periodic_smooth(values, dt: float, cutoff_hz: float) -> np.ndarray:
    """:func:`periodic_lowpass` of a cycle sampled with its end point repeated."""
    out = np.array(values, dtype=float)
    out[:-1] = periodic_lowpass(out[:-1], dt, cutoff_hz)
    out[-1] = out[0]
    return out


HINGE_MARGIN_RAD = np.radians(0.2)  # how far inside the hinge stops a held θ_des is aimed


def within_hinge_stops(theta_des, dt: float, stop_rad: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """θ_des (rad, one cycle with its end point repeated, sampled every ``dt`` s) held inside the
    brace's hinge stops ±``stop_rad``, and the mask of the samples it changed.

    A hinge cannot turn past its stops: where θ_des reaches them (a natural knee adduction angle
    of several degrees in swing, say) the brace can only hold near the stop. The part beyond
    ``stop − 0.2°`` is taken off and that difference low-passed like the cycle
    (``cutoff_hz``), so the held cycle stays smooth and, away from the stops, unchanged; the
    level is lowered until the result is inside the stops. ``stop_rad <= 0``: no stops.

    Example
    -------
    >>> t = np.linspace(0.0, 1.0, 201)
    >>> held, changed = within_hinge_stops(np.radians(5.0) * np.sin(2 * np.pi * t), t[1] - t[0], np.radians(4.0), 6.0)
    >>> bool(np.degrees(np.abs(held).max()) < 4.0), bool(changed[0]), bool(changed[50])
    (True, False, True)
    """
    theta = np.asarray(theta_des, dtype=float)
    if stop_rad <= 0 or np.max(np.abs(theta)) < stop_rad - 0.25 * HINGE_MARGIN_RAD:
        return theta.copy(), np.zeros(theta.shape, dtype=bool)
    level = stop_rad - HINGE_MARGIN_RAD
    for _ in range(8):
        held = theta + _periodic_smooth(np.clip(theta, -level, level) - theta, dt, cutoff_hz)
        if np.max(np.abs(held)) < stop_rad - 0.25 * HINGE_MARGIN_RAD:
            break
        level -= HINGE_MARGIN_RAD
    return held, np.abs(held - theta) > np.radians(0.01)


def desired_cycle(result: UnloadingResult, trial, events, *, n: int = 400, side: str = "r", case=None, neutral: float = 0.0,
                  coordinate: str | None = None):
    """The desired adduction angle over one whole gait cycle, for the controller.

    The unloading stage covers only the trial's window; a controller repeats a full cycle.
    Over the cycle ``events.cycle_start``–``cycle_end`` (s): θ is the measured or normative
    adduction angle (:func:`adduction_angle_for_trial`), θ_s the chosen correction (else the
    medial minimum) where the trial covers the cycle (:func:`on_cycle`: 0 elsewhere, tapered
    over ``desired_taper_s``), both low-passed over the periodic cycle at
    ``desired_cutoff_hz`` (:func:`periodic_lowpass`) so that the brace is not asked for the
    kinks of the load-derived correction (lift-off, 60-Hz sampling) as accelerations.
    θ_des = θ − θ_s.

    ``neutral``: the model's neutral adduction (rad) and ``coordinate`` its name
    (:func:`adduction_angle_for_trial`). ``case`` (an :class:`~pipeline.load_shift.UnloadingCase`, default the tracked one: chosen,
    else the medial minimum) selects the correction. Returns ``(time, theta_des, theta_s)``:
    (n,) s, rad, rad; the natural (unbraced) angle on the cycle is ``theta_des + theta_s``.
    """
    t, theta = _natural_cycle(result, trial, events, n=n, side=side, neutral=neutral, coordinate=coordinate)
    theta_s = _correction_cycle(result, t, case or result.chosen or result.medial_minimum)
    return t, theta - theta_s, theta_s


def desired_cycles(result: UnloadingResult, trial, events, case_names, *, n: int = 400, side: str = "r",
                   neutral: float = 0.0, coordinate: str | None = None):
    """:func:`desired_cycle` of the tracked case and of each case of ``case_names`` at once (the natural
    angle on the cycle taken once). Returns ``(time, theta_des, theta_s, {name: theta_des of the case})``."""
    t, theta = _natural_cycle(result, trial, events, n=n, side=side, neutral=neutral, coordinate=coordinate)
    theta_s = _correction_cycle(result, t, result.chosen or result.medial_minimum)
    cases = {name: theta - _correction_cycle(result, t, result.cases[name]) for name in case_names}
    return t, theta - theta_s, theta_s, cases


def _natural_cycle(result: UnloadingResult, trial, events, *, n: int, side: str, neutral: float,
                   coordinate: str | None = None):
    """(time, θ) of :func:`desired_cycle`: the cycle's samples (s) and its smoothed natural angle (rad)."""
    start, end = float(events.cycle_start), float(events.cycle_end)
    t = np.linspace(start, end, n)
    theta, _ = adduction_angle_for_trial(trial, t, side=side, heel_strike=start, stride_time=end - start, neutral=neutral,
                                         coordinate=coordinate)
    return t, _periodic_smooth(theta, t[1] - t[0], result.config.desired_cutoff_hz)


def _correction_cycle(result: UnloadingResult, t, case) -> np.ndarray:
    """θ_s of ``case`` on the cycle ``t`` as :func:`desired_cycle` forms it (rad)."""
    cfg = result.config
    theta_s = on_cycle(t, result.time, case.theta_s, cfg.desired_taper_s)
    return _periodic_smooth(theta_s, t[1] - t[0], cfg.desired_cutoff_hz)
