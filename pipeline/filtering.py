"""Coordinate processing before inverse dynamics: filter, spline, differentiate.

The default (``method="opensim"``) replicates OpenSim 4.6's InverseDynamicsTool step by step
(opensim-core ``InverseDynamicsTool::run``, ``Storage::pad``, ``Storage::lowpassIIR``,
``Storage::resample``, ``Signal::LowpassIIR``, ``GCVSplineSet``):

1. with a cutoff ≥ 0, pad both ends by ``N // 2`` rows with the odd reflection about the
   end value (``2·x0 − x``; the time column is padded the same way);
2. if the padded time step is uneven (mean − min > machine ε) resample every column on
   ``t0, t0 + dt, t0 + 2·dt, … ≤ t_end`` (dt the smallest step, accumulated by repeated
   addition like OpenSim) with the quintic interpolating spline of step 3;
3. 3rd-order Butterworth low-pass (bilinear transform, prewarped), forward then backward;
   each pass copies the first three samples and starts the recursion at the fourth
   (OpenSim's start-up, not scipy's ``filtfilt`` edge padding);
4. a quintic interpolating spline through the whole processed series with natural ends
   (3rd and 4th derivatives zero: Woltring's GCVSPL with zero error variance); q̇ and q̈
   are its analytic derivatives;
5. output at the processed storage's own time stamps from the last one ≤ the window start
   to the last one ≤ the window end (hence 0.39999976 s rather than 0.4 s).

Without filtering (cutoff < 0) steps 1–3 are skipped. ``method="filtfilt"`` is the
documented alternative: scipy's Butterworth ``sosfiltfilt`` of any order (its cutoff is
the single-pass −3 dB frequency), with OpenSim's padding or scipy's own; steps 4–5 are
the same. All values are SI (rad, m, s); filtering is linear, so OpenSim filtering in
degrees and this module filtering in radians agree to rounding.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline import dynamics_kernels as kernels
from pipeline.errors import UnloaderError
from pipeline.params import param

METHODS = ("opensim", "filtfilt")
PADDINGS = ("odd_half", "scipy_odd")
_EPS = np.finfo(float).eps  # SimTK::Eps, the test for an uneven time step


MAX_FILTER_ORDER = 12  # a 6 Hz gait low-pass of order 12 already falls 72 dB per octave


@dataclass(frozen=True)
class FilterConfig:
    """How coordinates are low-passed and differentiated before inverse dynamics.

    Example
    -------
    >>> FilterConfig().cutoff_hz
    6.0
    >>> FilterConfig(cutoff_hz=-1.0).filtered
    False
    """

    method: str = param(
        "opensim",
        "",
        "'opensim': OpenSim 4.6 InverseDynamicsTool (3rd-order Butterworth forward and "
        "backward with OpenSim's start-up); 'filtfilt': scipy sosfiltfilt of `order`",
        "opensim-core Signal::LowpassIIR, Storage::lowpassIIR",
    )
    cutoff_hz: float = param(
        6.0,
        "Hz",
        "low-pass cutoff of each pass; negative = no filtering (spline through the data)",
        "OpenSim example ID setups (subject01_Setup_InverseDynamics.xml)",
    )
    order: int = param(3, "", "Butterworth order of one pass ('opensim' requires 3)", "OpenSim")
    padding: str = param(
        "odd_half",
        "",
        "'odd_half': N//2 rows each end, odd reflection 2·x0 − x (OpenSim); "
        "'scipy_odd': scipy filtfilt's own odd padding ('filtfilt' only)",
        "opensim-core Signal::Pad",
    )

    def __post_init__(self):
        if not np.isfinite(self.cutoff_hz):
            raise UnloaderError(f"lowpass cutoff must be a number of Hz (negative: no filtering), not {self.cutoff_hz}")
        if not (isinstance(self.order, int) and 1 <= self.order <= MAX_FILTER_ORDER):  # beyond: no use, ill-conditioned
            raise UnloaderError(f"filter order must be an integer 1-{MAX_FILTER_ORDER}, not {self.order!r}")

    @property
    def filtered(self) -> bool:
        return self.cutoff_hz >= 0

    def as_dict(self) -> dict:
        """The settings as recorded in the results."""
        d = dataclasses.asdict(self)
        d["filter"] = f"Butterworth low-pass, order {self.order}, forward-backward" if self.filtered else "none"
        return d


@dataclass
class Kinematics:
    """Processed coordinates: q (rad or m), q̇ (/s), q̈ (/s²), each (N, C), at ``time`` (N,) s."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    settings: dict


# --------------------------------------------------------------------------- steps


def pad_odd(time: np.ndarray, values: np.ndarray, n_pad: int) -> tuple[np.ndarray, np.ndarray]:
    """Pad rows at both ends with the odd reflection about the end rows (OpenSim Signal::Pad).

    ``x[-k] = 2·x[0] − x[k]`` and ``x[N−1+k] = 2·x[N−1] − x[N−1−k]`` for k = 1…n_pad; the time
    column is padded the same way, so the padded series keeps value and slope at the ends.

    Example
    -------
    >>> t, y = pad_odd(np.arange(4.0), np.array([[0.0], [1.0], [4.0], [9.0]]), 2)
    >>> t.tolist(), y[:, 0].tolist()
    ([-2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0], [-4.0, -1.0, 0.0, 1.0, 4.0, 9.0, 14.0, 17.0])
    """
    if n_pad == 0:
        return time.copy(), values.copy()
    if n_pad > len(time) - 1:
        raise UnloaderError(f"cannot pad {len(time)} samples by {n_pad}")
    head = 2.0 * values[0] - values[n_pad:0:-1]
    tail = 2.0 * values[-1] - values[-2 : -n_pad - 2 : -1]
    t_head = 2.0 * time[0] - time[n_pad:0:-1]
    t_tail = 2.0 * time[-1] - time[-2 : -n_pad - 2 : -1]
    return np.concatenate([t_head, time, t_tail]), np.concatenate([head, values, tail])


def padded_rows(values: np.ndarray, n_pad: int, start: int, stop: int) -> np.ndarray:
    """Rows ``start:stop`` of ``pad_odd(time, values, n_pad)[1]`` without padding the rest (the
    same numbers: 2·x0 − x[k] before the data, 2·x[N−1] − x[N−1−k] after it).

    Example
    -------
    >>> y = np.array([[0.0], [1.0], [4.0], [9.0]])
    >>> bool(np.array_equal(padded_rows(y, 2, 1, 7), pad_odd(np.arange(4.0), y, 2)[1][1:7]))
    True
    """
    n = len(values)
    parts = []
    head0, head1 = start, min(stop, n_pad)  # padded rows before the data: 2·x0 − x[n_pad − i]
    if head0 < head1:
        parts.append(2.0 * values[0] - values[n_pad - head0 : n_pad - head1 : -1])
    body0, body1 = max(start, n_pad), min(stop, n_pad + n)
    if body0 < body1:
        parts.append(values[body0 - n_pad : body1 - n_pad])
    tail0, tail1 = max(start, n_pad + n), stop  # after it: 2·x[N−1] − x[N−1−k], k = i − n_pad − N + 1
    if tail0 < tail1:
        k0, k1 = tail0 - n_pad - n + 1, tail1 - n_pad - n + 1
        parts.append(2.0 * values[-1] - values[n - 1 - k0 : (n - 1 - k1 if n - 1 - k1 >= 0 else None) : -1])
    return parts[0].copy() if len(parts) == 1 else np.concatenate(parts)


QUINTIC = 5  # the coordinates' spline degree (OpenSim GCVSpline(5, …))


def quintic_spline(time: np.ndarray, values: np.ndarray, check_finite: bool = True):
    """Quintic interpolating spline with natural ends (q‴ = q⁗ = 0 at both ends), per column.

    This is OpenSim's ``GCVSpline(5, …)`` with zero error variance. scipy's default
    (not-a-knot) differs near the ends, hence the explicit ``bc_type``. ``check_finite=False``
    skips scipy's scan for NaN/inf (:func:`process_coordinates` checks its input once).

    Example
    -------
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> round(float(quintic_spline(t, t**2)(0.55)), 12)
    0.3025
    """
    if np.ndim(values) == 2 and len(time) > 2 * QUINTIC and kernels.wanted(len(time)):
        if check_finite:  # ValueError for NaN or inf, as scipy's check
            np.asarray_chkfinite(time)
            np.asarray_chkfinite(values)
        return _quintic_compiled(np.asarray(time, dtype=float), np.asarray(values, dtype=float))
    if check_finite:  # ValueError for NaN or inf, as scipy's check
        np.asarray_chkfinite(time)
        np.asarray_chkfinite(values)
    spline = _quintic_lapack(time, values)
    if spline is not None:
        return spline
    zero = np.zeros(np.shape(values)[1:])
    natural = [(3, zero), (4, zero)]
    from scipy.interpolate import make_interp_spline  # lazy: scipy.interpolate costs start-up

    return make_interp_spline(time, values, k=5, bc_type=(natural, natural), axis=0, check_finite=False)


_SCIPY_SPLINE_PARTS: list = []  # (BSpline, _coloc, _handle_lhs_derivatives, dgbsv) once imported, or [None]


def _quintic_lapack(time, values):
    """``make_interp_spline(time, values, k=5, bc_type=(natural, natural), axis=0)`` by the very steps
    scipy takes (its knots, its collocation routine ``_coloc`` and derivative rows
    ``_handle_lhs_derivatives``, LAPACK ``dgbsv``), without its argument handling (aliases, array
    namespaces, boundary-condition parsing, a LAPACK lookup per call): the same coefficients to
    the bit (tests/dynamics/test_filtering.py). None where this scipy lacks those routines or the
    input is not plain (the caller then takes make_interp_spline itself)."""
    if not _SCIPY_SPLINE_PARTS:
        try:
            from scipy.interpolate import BSpline, _dierckx
            from scipy.interpolate._bsplines import _handle_lhs_derivatives
            from scipy.linalg import get_lapack_funcs

            parts = (BSpline, _dierckx._coloc, _handle_lhs_derivatives,
                     get_lapack_funcs(("gbsv",), (np.zeros((1, 1)), np.zeros((1, 1))))[0])
        except (ImportError, AttributeError):  # pragma: no cover - another scipy: its public routine
            parts = None
        _SCIPY_SPLINE_PARTS.append(parts)
        if parts is not None and not _private_steps_agree():  # a scipy whose private routines changed
            _SCIPY_SPLINE_PARTS[0] = None
    parts = _SCIPY_SPLINE_PARTS[0]
    x = np.ascontiguousarray(time, dtype=float)
    y = np.ascontiguousarray(values, dtype=float)
    k = QUINTIC
    if parts is None or x.ndim != 1 or y.ndim not in (1, 2) or y.shape[0] != x.size or x.size < k + 1 \
            or np.any(x[1:] <= x[:-1]):
        return None  # make_interp_spline decides (and names what is wrong)
    BSpline, coloc, lhs_derivatives, gbsv = parts
    t = np.r_[(x[0],) * k, x, (x[-1],) * k]  # scipy's _augknt
    nt = t.size - k - 1
    ab = np.zeros((3 * k + 1, nt), dtype=np.float64, order="F")
    coloc(x, t, k, ab.T, 2)  # the samples' rows after the two rows of the left end
    orders = np.array([3, 4])  # the natural ends: q‴ = q⁗ = 0
    lhs_derivatives(t, k, x[0], ab, k, k, orders)
    lhs_derivatives(t, k, x[-1], ab, k, k, orders, offset=nt - 2)
    width = int(np.prod(y.shape[1:]))
    rhs = np.empty((nt, width), dtype=float)
    rhs[:2] = 0.0
    rhs[2 : nt - 2] = y.reshape(-1, width)
    rhs[nt - 2 :] = 0.0
    _, _, c, info = gbsv(k, k, ab, rhs, overwrite_ab=True, overwrite_b=True)
    if info != 0:
        return None  # singular or illegal: make_interp_spline raises its own error
    return BSpline.construct_fast(t, np.ascontiguousarray(c.reshape((nt,) + y.shape[1:])), k, axis=0)


def _private_steps_agree() -> bool:
    """Once per process: :func:`_quintic_lapack` gives make_interp_spline's coefficients to the bit on
    a small uneven problem (scipy's private routines are not a promise; any difference, or an error
    from a changed signature, and the public routine is used from then on)."""
    from scipy.interpolate import make_interp_spline

    x = np.cumsum(np.linspace(0.01, 0.02, 12))
    y = np.column_stack([np.sin(7 * x), np.cos(3 * x) + x ** 2])
    try:
        ours = _quintic_lapack(x, y)
    except Exception:  # noqa: BLE001 - whatever a changed private routine raises
        return False
    natural = [(3, np.zeros(2)), (4, np.zeros(2))]
    reference = make_interp_spline(x, y, k=QUINTIC, bc_type=(natural, natural), axis=0)
    return ours is not None and np.array_equal(ours.c, reference.c) and np.array_equal(ours.t, reference.t)


def _quintic_compiled(time: np.ndarray, values: np.ndarray):
    """:func:`quintic_spline` of the columns of ``values`` (n, C), its collocation system solved by the
    compiled multi-column ``dgbsv`` (:func:`pipeline.dynamics_kernels.banded_solve`), equal to scipy's
    ``make_interp_spline`` to rounding.

    The same system as make_interp_spline's: knots ``x0`` ×5, the samples, ``x_n−1`` ×5; rows
    the 3rd and 4th derivatives at x0 (= 0), one row per sample (the B-spline values there,
    de Boor's recurrence), the 3rd and 4th derivatives at x_n−1; LU with partial pivoting of
    the band (as LAPACK's ``dgbtf2``), every column solved at once."""
    from scipy.interpolate import BSpline  # lazy, as quintic_spline

    k, n = QUINTIC, len(time)
    knots = np.concatenate([np.full(k, time[0]), time, np.full(k, time[-1])])
    nt = n + k - 1  # coefficients: n samples + 2 conditions at each end
    band = np.zeros((3 * k + 1, nt), order="F")  # dgbtrf's layout: kl = ku = k, A[r, c] at row 2k + r − c
    kernels.collocation_rows(time, knots, k, band, 2)  # rows 2 … n + 1: the k + 1 B-splines at each sample
    eye = np.eye(k + 1)
    for at, first, edge in ((time[0], 0, knots[: 2 * k + 2]), (time[-1], nt - k - 1, knots[-2 * k - 2 :])):
        row = 0 if first == 0 else nt - 2
        basis = BSpline.construct_fast(edge, eye, k)
        for order in (3, 4):  # the natural ends: q‴ = q⁗ = 0
            band[2 * k + row - np.arange(first, first + k + 1), np.arange(first, first + k + 1)] = basis(at, order)
            row += 1
    rhs = np.empty((nt, values.shape[1]))
    rhs[[0, 1, -2, -1]] = 0.0  # the end conditions' right-hand sides
    rhs[2 : n + 2] = values
    info = kernels.banded_solve(band, k, k, rhs)  # LAPACK dgbsv's LU and solve, every column at once
    if info != 0:  # pragma: no cover - the collocation matrix of distinct, increasing samples is regular
        raise UnloaderError(f"quintic spline: the collocation matrix is singular (zero pivot in column {info})")
    return BSpline.construct_fast(knots, rhs, k, axis=0)


def spline_values(spline, at: np.ndarray, lo: int = 0, hi: int | None = None):
    """Derivatives ``lo`` … ``hi`` (default: ``lo`` alone) of a quintic spline of (n, C) series at the sorted
    points ``at``: the array of the one derivative, or a tuple of them. Compiled for a long series
    (:func:`pipeline.dynamics_kernels.bspline_derivatives`, all derivatives in one pass), scipy's evaluation
    otherwise; equal to rounding."""
    hi = lo if hi is None else hi
    if np.ndim(spline.c) == 2 and kernels.wanted(len(at)):
        out = kernels.bspline_derivatives(spline, at, lo, hi)
        return out[0] if hi == lo else tuple(out)
    out = [spline(at, nu) for nu in range(lo, hi + 1)]
    return out[0] if hi == lo else tuple(out)


def opensim_grid(t0: float, t1: float, dt: float) -> np.ndarray:
    """OpenSim's resampling grid ``for (x = t0; x <= t1; x += dt)``: repeated addition, not t0 + k·dt.

    ``np.add.accumulate`` adds strictly in sequence, so the rounding is OpenSim's.

    Example
    -------
    >>> opensim_grid(0.0, 0.35, 0.1).tolist()
    [0.0, 0.1, 0.2, 0.30000000000000004]
    """
    n = int(np.floor((t1 - t0) / dt)) + 2  # one more than needed, trimmed below
    grid = np.add.accumulate(np.concatenate([[t0], np.full(n, dt)]))
    return grid[grid <= t1]


def resample_if_uneven(time: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Resample on the smallest time step when the step is uneven (OpenSim Storage::lowpassIIR).

    Returns (time, values, dt). The test is OpenSim's: mean step − min step > machine ε.
    """
    steps = np.diff(time)
    dt = float(np.min(steps))
    if dt < _EPS:
        raise UnloaderError("time stamps repeat: the coordinates cannot be resampled")
    mean = (time[-1] - time[0]) / (len(time) - 1)
    if mean - dt > _EPS:
        grid = opensim_grid(float(time[0]), float(time[-1]), dt)
        values = quintic_spline(time, values)(grid)
        time = grid
    return time, values, dt


def butterworth3_coefficients(dt: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """OpenSim's 3rd-order Butterworth low-pass (bilinear, prewarped): numerator, denominator.

    Example
    -------
    >>> b, a = butterworth3_coefficients(0.01, 6.0)
    >>> round(float(b.sum() / a.sum()), 12)  # unit gain at DC
    1.0
    """
    wa = np.tan(2.0 * np.pi * cutoff_hz * dt / 2.0)  # prewarped analogue cutoff
    wa2, wa3 = wa * wa, wa * wa * wa
    denom = (wa + 1.0) * (wa2 + wa + 1.0)
    b = np.array([wa3, 3 * wa3, 3 * wa3, wa3]) / denom
    a = np.array(
        [
            1.0,
            (3 * wa3 + 2 * wa2 - 2 * wa - 3) / denom,
            (3 * wa3 - 2 * wa2 - 2 * wa + 3) / denom,
            (wa - 1.0) * (wa2 - wa + 1.0) / denom,
        ]
    )
    return b, a


def _one_pass(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y[0:3] = x[0:3]; y[i] = Σ b_k x[i−k] − Σ a_k y[i−k] for i ≥ 3 (OpenSim's start-up).

    The recursion is a lower-triangular banded linear system in y (ones on the diagonal, a_k on
    the k-th subdiagonal from row 3 on; right-hand side x on rows 0–2, Σ b_k x[i−k] below),
    solved by forward substitution in LAPACK (``dtbtrs``, no pivoting: the recursion itself),
    every column at once. Equal to scipy's lfilter with its state primed by the three copied
    samples (y = x there) to rounding (tests/dynamics/test_scipy_free.py), 5× faster than the
    sample-by-sample recursion :func:`_direct_form_2t`.
    """
    from scipy.linalg.lapack import dtbtrs  # scipy.linalg is loaded by the splines already

    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    x = np.asarray(x, dtype=float)
    order = len(a) - 1
    n = x.shape[0]
    if n <= order:
        return x.copy()
    columns = np.asfortranarray(x.reshape(n, -1))  # one layout for every step below (LAPACK's)
    rhs = np.empty(columns.shape, order="F")
    rhs[:order] = columns[:order]
    body = rhs[order:]  # Σ b_k x[i−k], summed in the order k = 0, 1, …
    np.multiply(columns[order:], b[0], out=body)
    for k in range(1, order + 1):
        body += b[k] * columns[order - k : n - k]
    band = np.zeros((order + 1, n))
    band[0] = 1.0
    for k in range(1, order + 1):
        band[k, order - k:n - k] = a[k]  # row i ≥ order: a_k y[i−k]
    y, info = dtbtrs(band, rhs, uplo="L", diag="U", overwrite_b=1)  # unit diagonal: no divisions
    if info != 0:  # pragma: no cover - a unit diagonal is never singular
        raise UnloaderError(f"IIR filter: LAPACK dtbtrs failed (info {info})")
    return y.reshape(x.shape)


def _one_pass_recursive(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """:func:`_one_pass` sample by sample: scipy's lfilter recursion (direct form II transposed)
    from sample 3 on, its state primed by the three copied samples (y = x there):
    z2 = b3 x2 − a3 x2, z1 = (b2 − a2) x2 + (b3 − a3) x1, z0 = (b1 − a1) x2 + (b2 − a2) x1 + (b3 − a3) x0.
    The reference the tests compare :func:`_one_pass` with."""
    y = np.empty_like(x)
    y[:3] = x[:3]
    c = b - a  # y = x on the first three samples
    zi = np.stack(
        [
            c[1] * x[2] + c[2] * x[1] + c[3] * x[0],
            c[2] * x[2] + c[3] * x[1],
            c[3] * x[2],
        ]
    )
    y[3:] = _direct_form_2t(b, a, x[3:], zi)
    return y


def _direct_form_2t(b: np.ndarray, a: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """``scipy.signal.lfilter(b, a, x, axis=0, zi=zi)[0]`` for a0 = 1: the same recursion, the same
    operations in the same order (scipy's direct form II transposed), vectorised over columns;
    kept here so that the run path does not import scipy.signal (which imports scipy.stats)."""
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    b, a = [float(v) for v in b], [float(v) for v in a]
    order = len(b) - 1
    z = [np.array(zk, dtype=float) for zk in zi]
    y = np.empty_like(x)
    for i in range(x.shape[0]):
        xi = x[i]
        yi = z[0] + b[0] * xi
        for k in range(order - 1):
            z[k] = z[k + 1] + xi * b[k + 1] - yi * a[k + 1]
        z[order - 1] = xi * b[order] - yi * a[order]
        y[i] = yi
    return y


def lowpass_iir(values: np.ndarray, dt: float, cutoff_hz: float) -> np.ndarray:
    """OpenSim's Signal::LowpassIIR on each column: 3rd-order Butterworth forward then backward.

    Example
    -------
    >>> y = lowpass_iir(np.ones((50, 2)), 0.01, 6.0)
    >>> bool(np.allclose(y, 1.0))
    True
    """
    b, a = butterworth3_coefficients(dt, cutoff_hz)
    values = np.asarray(values, dtype=float)
    if values.ndim == 2 and len(a) == 4 and kernels.wanted(len(values)):  # compiled, every column of a row at once
        return kernels.iir_pass(b, a, kernels.iir_pass(b, a, values), reverse=True)
    forward = _one_pass(b, a, values)
    return _one_pass(b, a, forward[::-1])[::-1]


def check_cutoff(cutoff_hz: float, dt: float) -> None:
    """Refuse a zero cutoff and one at or above the Nyquist frequency 1/(2·dt)."""
    nyquist = 0.5 / dt
    if cutoff_hz == 0:
        raise UnloaderError("lowpass cutoff 0 Hz: use a positive cutoff, or a negative one for no filtering")
    if cutoff_hz >= nyquist:
        raise UnloaderError(
            f"lowpass cutoff {cutoff_hz:g} Hz is at or above the Nyquist frequency {nyquist:g} Hz "
            f"of the coordinates (sampled every {dt:g} s)"
        )


def _check_config(cfg: FilterConfig) -> None:
    if cfg.method not in METHODS:
        raise UnloaderError(f"filter method {cfg.method!r} is not one of {METHODS}")
    if cfg.padding not in PADDINGS:
        raise UnloaderError(f"filter padding {cfg.padding!r} is not one of {PADDINGS}")
    if cfg.method == "opensim" and (cfg.order != 3 or cfg.padding != "odd_half"):
        raise UnloaderError("filter method 'opensim' is 3rd order with 'odd_half' padding; use 'filtfilt' otherwise")
    if cfg.order < 1:
        raise UnloaderError(f"filter order must be ≥ 1, not {cfg.order}")


def _filter(time: np.ndarray, values: np.ndarray, cfg: FilterConfig) -> tuple[np.ndarray, np.ndarray]:
    """Steps 1–3: pad, resample if uneven, low-pass. Returns the processed (time, values)."""
    if cfg.padding == "odd_half":
        time, values = pad_odd(time, values, len(time) // 2)
    time, values, dt = resample_if_uneven(time, values)
    check_cutoff(cfg.cutoff_hz, dt)
    if cfg.method == "opensim":
        return time, lowpass_iir(values, dt, cfg.cutoff_hz)
    from scipy.signal import butter, sosfiltfilt  # lazy: scipy.signal imports scipy.stats

    sos = butter(cfg.order, cfg.cutoff_hz, btype="low", fs=1.0 / dt, output="sos")
    padlen = 0 if cfg.padding == "odd_half" else None  # None: scipy's default odd padding
    return time, sosfiltfilt(sos, values, axis=0, padlen=padlen)


SPLINE_MARGIN = 80  # knots kept beyond what a quintic spline is evaluated on (see _filter_for_window)
_LOWPASS_DECAY = 1e-20  # what is left of a filter pass's start-up after the margin (see lowpass_margin)


def lowpass_margin(a: np.ndarray) -> int:
    """Samples after which a pass of the IIR filter with denominator ``a`` has forgotten its
    start: ρⁿ ≤ 1e-20 with ρ the largest pole radius (ρ < 1: a stable low-pass).

    Example
    -------
    >>> b, a = butterworth3_coefficients(0.01, 6.0)
    >>> 100 < lowpass_margin(a) < 300
    True
    """
    rho = float(np.max(np.abs(np.roots(a))))
    return int(np.ceil(np.log(_LOWPASS_DECAY) / np.log(rho))) + 10


def _filter_for_window(time: np.ndarray, values: np.ndarray, cfg: FilterConfig, window: tuple[float, float]):
    """:func:`_filter` (OpenSim method) computed only where the window needs it.

    Returns (time, values) of a stretch of the processed series and the processed series'
    first and last time. OpenSim pads by half the trial at each end, resamples and filters
    all of it; in the window, the result depends on what lies further away only through
    decaying terms: a filter pass forgets its start-up as ρⁿ (:func:`lowpass_margin`) and a
    quintic interpolating spline its far knots as 0.43ⁿ (80 knots: < 1e-29). So the stretch
    is the window plus ``SPLINE_MARGIN`` + the filter margin at each end, on OpenSim's own
    resampling grid, resampled from the samples around it: equal to the whole computation
    to rounding (tests/dynamics/test_filtering.py), with the work of a long trial halved.
    When the stretch is the whole series (a short trial) this is :func:`_filter` exactly.
    """
    n_pad = len(time) // 2
    original = values
    time = pad_odd(time, time[:, None], n_pad)[0]  # the padded values only where they are used (below)
    steps = np.diff(time)
    dt = float(np.min(steps))
    if dt < _EPS:
        raise UnloaderError("time stamps repeat: the coordinates cannot be resampled")
    uneven = (time[-1] - time[0]) / (len(time) - 1) - dt > _EPS  # resample_if_uneven's test
    grid = opensim_grid(float(time[0]), float(time[-1]), dt) if uneven else time
    check_cutoff(cfg.cutoff_hz, dt)
    i0, i1 = window_indices(grid, max(float(grid[0]), window[0]), min(float(grid[-1]), window[1]))
    limits = (float(grid[0]), float(grid[-1]))
    g0, g1 = 0, len(grid) - 1
    if i0 > SPLINE_MARGIN or i1 + SPLINE_MARGIN < len(grid) - 1:  # else the whole series is needed anyway
        margin = SPLINE_MARGIN + lowpass_margin(butterworth3_coefficients(dt, cfg.cutoff_hz)[1])
        g0, g1 = max(i0 - margin, 0), min(i1 + margin, len(grid) - 1)
    if g0 == 0 and g1 == len(grid) - 1:  # the whole series is needed
        values = padded_rows(original, n_pad, 0, len(time))
        return (*_filter_resampled(time, values, grid, uneven, dt, cfg), limits)
    part = grid[g0 : g1 + 1]
    k0 = max(int(np.searchsorted(time, part[0])) - SPLINE_MARGIN, 0)
    k1 = min(int(np.searchsorted(time, part[-1])) + SPLINE_MARGIN, len(time))
    if uneven:
        resampled = spline_values(quintic_spline(time[k0:k1], padded_rows(original, n_pad, k0, k1), check_finite=False),
                                  part)
    else:
        resampled = padded_rows(original, n_pad, g0, g1 + 1)
    return part, lowpass_iir(resampled, dt, cfg.cutoff_hz), limits


def _filter_resampled(time, values, grid, uneven: bool, dt: float, cfg: FilterConfig):
    """Steps 2–3 of :func:`_filter` on the whole padded series."""
    if uneven:
        values = spline_values(quintic_spline(time, values, check_finite=False), grid)
    return grid, lowpass_iir(values, dt, cfg.cutoff_hz)


def window_indices(time: np.ndarray, start: float, end: float) -> tuple[int, int]:
    """OpenSim Storage::findIndex for both ends: the last index with time ≤ t (≥ 0)."""
    first = max(int(np.searchsorted(time, start, side="right")) - 1, 0)
    last = max(int(np.searchsorted(time, end, side="right")) - 1, 0)
    return first, last


# --------------------------------------------------------------------------- API


def process_coordinates(
    time: np.ndarray,
    values: np.ndarray,
    cfg: FilterConfig = FilterConfig(),
    window: tuple[float, float] | None = None,
) -> Kinematics:
    """Filter coordinates and differentiate them like OpenSim's InverseDynamicsTool.

    ``time`` (N,) s, ``values`` (N, C) rad or m. ``window`` (start, end) s defaults to the
    data's range. Returns q, q̇, q̈ at the processed time stamps inside the window.

    Example
    -------
    >>> t = np.arange(0.0, 1.0, 0.01)
    >>> k = process_coordinates(t, np.sin(2 * np.pi * t)[:, None], FilterConfig(cutoff_hz=-1))
    >>> bool(abs(k.qd[50, 0] + 2 * np.pi) < 1e-6)
    True
    """
    _check_config(cfg)
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if len(time) != len(values):
        raise UnloaderError(f"{len(time)} time stamps but {len(values)} rows of coordinates")
    if len(time) < 6:
        raise UnloaderError(f"{len(time)} frames of coordinates: at least 6 are needed for a quintic spline")
    if np.any(np.diff(time) <= 0):
        raise UnloaderError("coordinate time stamps are not strictly increasing")
    if not (np.isfinite(values).all() and np.isfinite(time).all()):
        raise UnloaderError("coordinates hold NaN or infinite values")
    if window is None:
        window = (float(time[0]), float(time[-1]))
    limits = (float(time[0]), float(time[-1]))
    if cfg.filtered and cfg.method == "opensim":
        time, values, limits = _filter_for_window(time, values, cfg, window)
    elif cfg.filtered:
        time, values = _filter(time, values, cfg)
        limits = (float(time[0]), float(time[-1]))
    spline = quintic_spline(time, values, check_finite=False)
    start = max(limits[0], window[0])  # OpenSim clips the window to the processed data
    end = min(limits[1], window[1])
    i0, i1 = window_indices(time, start, end)
    t_out = time[i0 : i1 + 1]
    qd, qdd = spline_values(spline, t_out, 1, 2)
    return Kinematics(
        time=t_out,
        q=values[i0 : i1 + 1].copy(),  # the spline at its knots: the values it interpolates
        qd=qd,
        qdd=qdd,
        settings=cfg.as_dict(),
    )
