"""The compiled kernels (pipeline/dynamics_kernels.py) against LAPACK's and numpy's paths and scipy's splines.

Each kernel replaces a LAPACK solve that sweeps one series after another; these tests compare the
compiled path with the LAPACK path (UNLOADER_NUMBA=0 turns the kernels off) and with scipy's own
splines (code the kernels did not produce), on long, uneven records.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline import dynamics_kernels as kernels

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba not installed")


def lapack_path(monkeypatch, fn, *args):
    """``fn(*args)`` with the compiled kernels off."""
    with monkeypatch.context() as m:
        m.setenv("UNLOADER_NUMBA", "0")
        assert not kernels.wanted(10**9)
        return fn(*args)


def peak_relative(got, ref, floor: float = 1e-300):
    """The largest difference, relative to each column's peak (at least ``floor``)."""
    return float(np.max(np.abs(got - ref) / np.maximum(np.abs(ref).max(axis=0), floor)))


def test_wanted_follows_the_switch_and_the_series_length_alone(monkeypatch):
    """The kernels are used on long series only, whatever the process loaded before (a short trial's
    results are the LAPACK path's in every process: serial, batch worker, Dask)."""
    assert kernels.wanted(kernels.COMPILED_FROM_FRAMES)
    kernels._compiled("cubic")  # numba set up, kernels loaded: no difference
    assert not kernels.wanted(kernels.COMPILED_FROM_FRAMES - 1)
    monkeypatch.setenv("UNLOADER_NUMBA", "0")
    assert not kernels.wanted(10**9)


def test_take_columns_is_numpys_take_with_zero_columns():
    rng = np.random.default_rng(1)
    values = rng.normal(size=(kernels.COMPILED_FROM_FRAMES, 5))
    source = np.array([3, 5, 0, 0, 4, 7, 1])  # 5 and 7: past the last column → 0
    got = kernels.take_columns(values, source)
    ref = np.take(np.hstack([values, np.zeros((len(values), 1))]), np.minimum(source, 5), axis=1)
    assert np.array_equal(got, ref) and got.flags.c_contiguous
    assert kernels.take_columns(values[:10], source) is None  # a short series: numpy's path


def test_grf_spline_compiled_equals_lapack_and_scipy(monkeypatch):
    """natural_cubic_window on a long uneven 600 Hz record, several blocks: the compiled sweeps equal
    the LAPACK (dpttrs) path to rounding and scipy's natural CubicSpline through every sample."""
    from scipy.interpolate import CubicSpline

    from pipeline.dynamics import GRF_BLOCK, natural_cubic_window

    rng = np.random.default_rng(11)
    n = 30_000
    t = np.cumsum(rng.uniform(0.5, 1.5, n)) / 600.0
    force = np.cumsum(rng.normal(size=(n, 3)), axis=0) * 10.0 + 700.0
    point = np.sin(t[:, None] * [1.0, 2.0, 3.0])
    torque = rng.normal(size=(n, 3))[:, :2]  # another width
    at = np.sort(rng.uniform(t[100], t[-100], 6000))
    assert np.searchsorted(t, at[-1]) - np.searchsorted(t, at[0]) > 3 * GRF_BLOCK
    assert kernels.wanted(len(at))
    got = natural_cubic_window(t, [force, point, torque], at)
    ref = lapack_path(monkeypatch, natural_cubic_window, t, [force, point, torque], at)
    assert peak_relative(got, ref) < 1e-14
    whole = np.hstack([CubicSpline(t, x, bc_type="natural")(at) for x in (force, point, torque)])
    assert peak_relative(got, whole) < 1e-12


def test_grf_spline_reads_a_tables_column_views_in_place():
    """A GRF table's force, point and torque are column views of one array: the kernel reads them as
    they are (no copies first), with the same values as from contiguous copies, and a mix of views
    and contiguous arrays (a point of zeros, a gathered column set) gives them too."""
    from pipeline.dynamics import natural_cubic_window

    rng = np.random.default_rng(5)
    n = 12_000
    t = np.cumsum(rng.uniform(0.9, 1.1, n)) / 600.0
    table = np.cumsum(rng.normal(size=(n, 18)), axis=0)
    views = [table[:, 3 * k: 3 * k + 3] for k in range(6)]
    assert not any(v.flags.c_contiguous for v in views)
    at = np.sort(rng.uniform(t[50], t[-50], kernels.COMPILED_FROM_FRAMES))
    got = natural_cubic_window(t, views, at)
    copies = natural_cubic_window(t, [np.ascontiguousarray(v) for v in views], at)
    assert np.array_equal(got, copies)
    mixed = [views[0], np.zeros((n, 3)), np.column_stack([table[:, 8], table[:, 6], table[:, 7]]), *views[3:]]
    ref = natural_cubic_window(t, [np.ascontiguousarray(x) for x in mixed], at)
    assert np.array_equal(natural_cubic_window(t, mixed, at), ref)


def test_grf_spline_compiled_refuses_unordered_time_stamps(monkeypatch):
    from pipeline.dynamics import natural_cubic_window
    from pipeline.errors import UnloaderError

    t = np.arange(8000) / 600.0
    t[4000] = t[3998]  # a stamp out of order
    y = np.ones((8000, 3))
    at = np.linspace(t[10], t[-10], 6000)
    assert kernels.wanted(len(at))
    with pytest.raises(UnloaderError, match="not positive definite"):
        natural_cubic_window(t, [y], at)


def test_butterworth_compiled_equals_lapack_and_the_recursion(monkeypatch):
    from pipeline.filtering import _one_pass_recursive, butterworth3_coefficients, lowpass_iir

    rng = np.random.default_rng(2)
    x = np.cumsum(rng.normal(size=(6000, 7)), axis=0)
    got = lowpass_iir(x, 0.01, 6.0)
    ref = lapack_path(monkeypatch, lowpass_iir, x, 0.01, 6.0)
    assert peak_relative(got, ref) < 1e-13
    b, a = butterworth3_coefficients(0.01, 6.0)
    forward = _one_pass_recursive(b, a, x)
    recursion = _one_pass_recursive(b, a, forward[::-1])[::-1]
    assert peak_relative(got, recursion) < 1e-12
    assert np.array_equal(kernels.iir_pass(b, a, x[:2]), x[:2])  # too short to filter: copied


def test_quintic_spline_compiled_equals_scipys(monkeypatch):
    """_quintic_compiled (de Boor collocation rows, dgbtrf, the compiled dgbtrs) against scipy's
    make_interp_spline with the same natural ends, on an uneven grid: values and derivatives."""
    from pipeline.filtering import quintic_spline

    rng = np.random.default_rng(4)
    n = 6000
    t = np.cumsum(rng.uniform(0.8, 1.2, n)) / 100.0
    y = np.column_stack([np.sin(3 * t), np.cos(t) * t, np.cumsum(rng.normal(size=n)) * 1e-3])
    assert kernels.wanted(n)
    got = quintic_spline(t, y)
    ref = lapack_path(monkeypatch, quintic_spline, t, y)
    assert type(ref).__name__ == type(got).__name__ == "BSpline"
    at = np.concatenate([t[:50], np.sort(rng.uniform(t[0], t[-1], 500)), t[-50:]])
    for nu in (0, 1, 2):  # rounding of the coefficients, amplified ~1/h (here 100) by each derivative (measured
        # 2e-15, 8e-13, 1.2e-10 of the peak)
        assert peak_relative(got(at, nu), ref(at, nu)) < 1e-13 * 100.0 ** (nu + 0.5), nu
    np.testing.assert_allclose(got(t), y, rtol=0, atol=1e-12)  # interpolates
    np.testing.assert_allclose(got(t[[0, -1]], 3), 0.0, atol=1e-6 * np.abs(got(t, 3)).max())  # natural ends
    np.testing.assert_allclose(got(t[[0, -1]], 4), 0.0, atol=1e-6 * np.abs(got(t, 4)).max())


def test_bspline_derivatives_equal_scipys_evaluation():
    """bspline_derivatives (de Boor's BSPLVD, all orders in one pass) against scipy's BSpline(x, nu), at the
    knots, between them, at both ends, and a little outside (extrapolation)."""
    from scipy.interpolate import make_interp_spline

    rng = np.random.default_rng(8)
    t = np.cumsum(rng.uniform(0.5, 1.5, 300)) / 100.0
    y = np.column_stack([np.sin(5 * t), np.cumsum(rng.normal(size=300))])
    spline = make_interp_spline(t, y, k=5)
    x = np.sort(np.concatenate([t, rng.uniform(t[0], t[-1], 400), [t[0] - 0.01, t[-1] + 0.01]]))
    got = kernels.bspline_derivatives(spline, x, 0, 3)
    for nu in range(4):
        ref = spline(x, nu)
        assert peak_relative(got[nu], ref) < (1e-12 if nu < 3 else 1e-10), nu  # rounding grows with each derivative
    assert np.array_equal(kernels.bspline_derivatives(spline, x, 2, 2)[0], got[2])  # one order alone: the same numbers


def test_coordinates_and_generalized_forces_of_a_long_trial_equal_the_lapack_paths(trial, kmodel, monkeypatch):
    """A 5,110-frame trial (the shipped one ×70, GRF at 600 Hz off the frames): processed coordinates,
    generalized forces and knee/hip loads with the kernels equal those of the LAPACK and numpy paths (≤ 1e-10 and 1e-9 of
    each column's peak; measured 3e-12 for q̈)."""
    from pipeline.filtering import process_coordinates

    from pipeline.dynamics import DynamicsConfig, generalized_forces, inverse_dynamics, natural_cubic
    from pipeline.trial import ExternalLoad, Trial

    reps, per = 70, 10
    dt = float(np.mean(np.diff(trial.time)))
    n = reps * len(trial.time)
    fine = trial.time[0] + (dt / per) * (np.arange(len(trial.time) * per) + 0.37)
    loads = []
    for load in trial.external_loads:
        at = lambda x: np.tile(natural_cubic(load.time, x, np.clip(fine, load.time[0], load.time[-1])), (reps, 1))  # noqa: E731
        loads.append(ExternalLoad(load.name, load.body, trial.time[0] + (dt / per) * (np.arange(n * per) + 0.37),
                                  at(load.force), at(load.point), at(load.torque)))
    long = Trial("long", trial.time[0] + dt * np.arange(n), list(trial.coordinate_names),
                 np.tile(trial.coordinates, (reps, 1)), loads, trial.subject_mass, trial.subject_height)
    assert n >= kernels.COMPILED_FROM_FRAMES
    cfg = DynamicsConfig(start_time=float(long.time[5]), end_time=float(long.time[-5]))
    t, names, got, _ = generalized_forces(long, kmodel, cfg)
    t_ref, _, ref, _ = lapack_path(monkeypatch, generalized_forces, long, kmodel, cfg)
    np.testing.assert_array_equal(t, t_ref)
    assert peak_relative(got, ref) < 1e-9
    full, full_ref = inverse_dynamics(long, kmodel, cfg), lapack_path(monkeypatch, inverse_dynamics, long, kmodel, cfg)
    for name in ("f_knee_tibia", "n_knee_tibia", "n_hip_ground", "kam", "kfm"):  # the kept placements of the chain step
        assert peak_relative(getattr(full, name), getattr(full_ref, name)) < 1e-9, name
    window = (float(long.time[5]), float(long.time[-5]))
    kin = process_coordinates(long.time, long.coordinates, cfg.filter, window)
    kin_ref = lapack_path(monkeypatch, process_coordinates, long.time, long.coordinates, cfg.filter, window)
    for name in ("q", "qd", "qdd"):
        # of each column's peak, at least 1 rad (/s, /s²): a coordinate that barely moves is compared in absolute terms
        assert peak_relative(getattr(kin, name), getattr(kin_ref, name), floor=1.0) < 1e-10, name
