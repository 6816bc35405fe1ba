"""Coordinate processing against OpenSim 4.6 itself (reference made by reference/make_reference.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import UnloaderError
from pipeline.filtering import (
    FilterConfig,
    lowpass_iir,
    pad_odd,
    process_coordinates,
    quintic_spline,
)

REFERENCE = Path(__file__).resolve().parent / "reference" / "coordinates_subject01_walk1.npz"
WINDOW = (0.4, 1.6)


@pytest.fixture(scope="module")
def ref():
    return dict(np.load(REFERENCE))


def _assert_close(got, expected, rtol, what):
    """Every column within rtol of its own peak magnitude (floor 1e-3 in rad or m)."""
    scale = np.maximum(np.abs(expected).max(axis=0), 1e-3)
    err = np.abs(got - expected).max(axis=0) / scale
    assert err.max() < rtol, f"{what}: worst column {int(err.argmax())} off by {err.max():.2e} of its peak"


@pytest.mark.parametrize("case, cutoff", [("6hz", 6.0), ("nofilter", -1.0)])
def test_matches_opensim(ref, case, cutoff):
    k = process_coordinates(ref["input_time"], ref["input_values"], FilterConfig(cutoff_hz=cutoff), WINDOW)
    np.testing.assert_array_equal(k.time, ref[f"{case}_time"])  # OpenSim's own (resampled) grid
    _assert_close(k.q, ref[f"{case}_q"], 1e-10, f"{case} q")
    _assert_close(k.qd, ref[f"{case}_qd"], 1e-7, f"{case} qd")
    _assert_close(k.qdd, ref[f"{case}_qdd"], 1e-6, f"{case} qdd")


def test_padded_filtered_samples_match_opensim(ref):
    """Steps 1–3 alone: the samples OpenSim's quintic spline goes through."""
    from pipeline.filtering import _filter

    t, y = _filter(ref["input_time"], ref["input_values"], FilterConfig())
    np.testing.assert_array_equal(t, ref["6hz_grid_time"])
    _assert_close(y, ref["6hz_grid_values"], 1e-11, "filtered samples")


def test_pad_is_odd_reflection():
    t, y = pad_odd(np.arange(5.0), np.arange(5.0)[:, None] ** 2, 2)
    assert t.tolist() == [-2, -1, 0, 1, 2, 3, 4, 5, 6]
    assert y[:, 0].tolist() == [-4, -1, 0, 1, 4, 9, 16, 23, 28]


def test_spline_has_natural_ends():
    t = np.linspace(0.0, 1.0, 20)
    s = quintic_spline(t, np.sin(3 * t)[:, None])
    for end in (0.0, 1.0):
        assert abs(s(end, 3)[0]) < 1e-9 and abs(s(end, 4)[0]) < 1e-9
    np.testing.assert_allclose(s(t)[:, 0], np.sin(3 * t), atol=1e-14)


def test_lowpass_attenuates_above_cutoff():
    dt = 0.01
    t = np.arange(0, 4, dt)
    slow, fast = np.sin(2 * np.pi * 1 * t), np.sin(2 * np.pi * 25 * t)
    y = lowpass_iir(np.stack([slow, fast], axis=1), dt, 6.0)
    mid = slice(100, 300)
    assert np.abs(y[mid, 0] - slow[mid]).max() < 0.01
    assert np.abs(y[mid, 1]).max() < 0.01


def test_filtfilt_option_close_to_opensim(ref):
    """The alternative method: same cutoff, same padding, nearly the same q."""
    cfg = FilterConfig(method="filtfilt")
    k = process_coordinates(ref["input_time"], ref["input_values"], cfg, WINDOW)
    _assert_close(k.q, ref["6hz_q"], 0.02, "filtfilt q")
    assert k.settings["method"] == "filtfilt" and k.settings["cutoff_hz"] == 6.0


def test_refuses_cutoff_at_nyquist(ref):
    with pytest.raises(UnloaderError, match="Nyquist"):
        process_coordinates(ref["input_time"], ref["input_values"], FilterConfig(cutoff_hz=31.0))
    with pytest.raises(UnloaderError):
        process_coordinates(ref["input_time"], ref["input_values"], FilterConfig(order=4))


def test_uneven_time_is_resampled():
    t = np.sort(np.concatenate([np.arange(0, 1, 0.01), [0.505]]))
    k = process_coordinates(t, np.sin(2 * np.pi * t)[:, None], FilterConfig())
    assert np.allclose(np.diff(k.time), 0.005)
    assert np.abs(k.q[20:-20, 0] - np.sin(2 * np.pi * k.time[20:-20])).max() < 0.01


def test_filtfilt_with_scipy_padding_and_higher_order(ref):
    cfg = FilterConfig(method="filtfilt", order=4, padding="scipy_odd")
    k = process_coordinates(ref["input_time"], ref["input_values"], cfg, WINDOW)
    assert k.time[0] == 0.4 and len(k.time) == 73  # no padding: the IK's own time stamps
    _assert_close(k.q, ref["6hz_q"], 0.02, "filtfilt (scipy padding) q")
    with pytest.raises(UnloaderError, match="padding"):
        process_coordinates(ref["input_time"], ref["input_values"], FilterConfig(method="filtfilt", padding="mirror"))


@pytest.mark.parametrize("rate_hz, seconds, cutoff_hz, window",
                         [(60.0, 40.0, 6.0, None), (100.0, 20.0, 6.0, (3.0, 9.5)), (600.0, 12.0, 12.0, (1.0, 2.0))])
def test_long_trial_filtered_only_where_the_window_needs_it(rate_hz, seconds, cutoff_hz, window):
    """process_coordinates works on the window plus margins (SPLINE_MARGIN + lowpass_margin) of a
    long trial: the same q, q̇, q̈ as padding, resampling and filtering the whole trial (OpenSim's
    steps, :func:`_filter`) and one spline through all of it, to 1e-12 of each column's range
    (q̈ 1e-10: rounding grows as 1/dt² at 600 Hz)."""
    from pipeline.filtering import _filter, _filter_for_window, quintic_spline, window_indices

    rng = np.random.default_rng(5)
    n = int(seconds * rate_hz)
    time = np.round(np.arange(n) / rate_hz + 0.2, 8)  # a file's 8 decimals: an uneven step, resampled
    values = np.cumsum(rng.normal(size=(n, 4)), axis=0) * 0.01 + np.sin(2 * np.pi * 1.1 * time)[:, None]
    cfg = FilterConfig(cutoff_hz=cutoff_hz)
    win = window or (float(time[0]), float(time[-1]))
    got = process_coordinates(time, values, cfg, win)
    part, _, _ = _filter_for_window(time, values, cfg, win)
    full_t, full_v = _filter(time, values, cfg)
    assert len(part) < 0.8 * len(full_t)  # the margins are a small part of a long trial
    spline = quintic_spline(full_t, full_v)
    i0, i1 = window_indices(full_t, max(full_t[0], win[0]), min(full_t[-1], win[1]))
    t_ref = full_t[i0 : i1 + 1]
    np.testing.assert_array_equal(got.time, t_ref)
    for k, x in enumerate((got.q, got.qd, got.qdd)):
        ref = spline(t_ref, k)
        scale = np.ptp(ref, axis=0)
        assert np.max(np.abs(x - ref) / scale) < (1e-12, 1e-12, 1e-10)[k]


def test_non_finite_coordinates_are_refused_once_and_q_is_the_spline_at_its_knots():
    """A NaN or inf coordinate is an UnloaderError (checked once; the splines skip scipy's own scan),
    and q is the processed series at its own time stamps, which the quintic spline interpolates."""
    t = np.arange(0.0, 2.0, 0.01)
    values = np.stack([np.sin(2 * np.pi * t), np.cos(3 * t)], axis=1)
    for bad in (np.nan, np.inf):
        broken = values.copy()
        broken[50, 1] = bad
        with pytest.raises(UnloaderError, match="NaN or infinite"):
            process_coordinates(t, broken, FilterConfig())
    k = process_coordinates(t, values, FilterConfig(cutoff_hz=-1))
    np.testing.assert_array_equal(k.q, values)
    np.testing.assert_allclose(quintic_spline(t, values)(t), k.q, rtol=0, atol=1e-14)


@pytest.mark.parametrize("columns", [None, 1, 23])
def test_quintic_spline_is_scipys_to_the_bit(columns):
    """quintic_spline takes make_interp_spline's own steps without its argument handling: the same
    knots and coefficients, bit for bit, on uneven samples (as the resampling sees them) and even ones."""
    from scipy.interpolate import make_interp_spline

    from pipeline.filtering import quintic_spline

    rng = np.random.default_rng(7)
    for time in (np.cumsum(rng.uniform(0.005, 0.02, 120)), np.arange(90) / 60.0):
        values = rng.normal(size=(len(time),) if columns is None else (len(time), columns)) * 30.0
        zero = np.zeros(values.shape[1:])
        ours = quintic_spline(time, values)
        scipy = make_interp_spline(time, values, k=5, bc_type=([(3, zero), (4, zero)],) * 2, axis=0)
        assert np.array_equal(ours.t, scipy.t) and ours.k == scipy.k == 5
        assert ours.c.shape == scipy.c.shape and np.array_equal(ours.c.view(np.uint64), scipy.c.view(np.uint64))
        at = np.linspace(time[0], time[-1], 301)
        for nu in range(3):
            assert np.array_equal(ours(at, nu), scipy(at, nu))


def test_quintic_spline_refuses_what_scipy_refuses():
    from pipeline.filtering import quintic_spline

    with pytest.raises(ValueError):
        quintic_spline(np.array([0.0, 1.0, 2.0, np.nan, 4.0, 5.0, 6.0]), np.zeros(7))
    with pytest.raises(ValueError):  # not increasing: make_interp_spline's own error
        quintic_spline(np.array([0.0, 1.0, 1.0, 2.0, 3.0, 4.0, 5.0]), np.zeros(7))
