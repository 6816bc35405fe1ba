"""Compiled (numba) kernels of the dynamics stage on long trials: banded linear solves of many series
at once — the GRF's natural cubic spline, the coordinates' quintic spline and its derivatives, the
Butterworth passes — and one step down a loaded chain of the batched kinematics.

LAPACK's solvers for several right-hand sides (``dpttrs``, ``dgbtrs``, ``dtbtrs``) sweep one
series after the other: each step waits for the previous one (a multiply and a subtraction,
~6 ns a sample), and ``dgbtrf``/``dgbtrs`` add BLAS calls per row. The kernels here sweep every series
of a row together, C-contiguous time-major (M, C) arrays: independent operations, no copy to
LAPACK's column-major layout. They do the floating-point operations of the LAPACK routine
they replace in the same order, except that the spline's sweeps multiply by reciprocals shared by
every column where LAPACK divides: equal to the LAPACK paths to rounding
(``tests/dynamics/test_dynamics_kernels.py`` compares them).

The chain step (:func:`chain_step`) fuses the dozen array operations per joint of
:func:`pipeline.dynamics._ground_load_torques` (placement, axis, Jᵀw torque, joint motion) into one
pass over the frames, component-first rows as there; :func:`take_columns` is numpy's column
gather of the model's configuration without its per-value cost.

Measured on the 10,000-frame benchmark trial (600 Hz GRF; CPU time per call on the shared 2-core
machine, load ~3, medians of 7, against the tree before these kernels in the same run): GRF
resampling 23.6 → 7.4 ms, coordinate filtering and splines 27.0 → 10.8 ms, the loaded chains'
Jᵀw 13.2 → 8.7 ms, the configuration 5.7 → 3.5 ms; the generalized forces 112.3 → 73.6 ms, of
which Pinocchio's RNEA 37.4 (``benchmarks/bench_dynamics.py``: 69.7 ms wall on one thread, 1.62×
the pin.rnea-with-fext floor, 198× OpenSim 4.6).

``numba`` is optional (``UNLOADER_NUMBA=0`` turns it off, :func:`pipeline.control.compiled.available`);
the LAPACK paths stay the reference. :func:`wanted` says when the kernels are used: on long series
only, whatever else the process has loaded.
"""

from __future__ import annotations

import threading

import numpy as np

#: Frames from which a trial takes the kernels. The choice depends on the trial alone, never on what
#: ran before in the process, so that a trial's results are the same everywhere (serial, batch
#: workers, Dask; the kernels equal the LAPACK paths to rounding, not to the bit). They save ~4 µs
#: a frame (39 ms on 10,000 frames); numba's set-up costs ~0.3–0.5 s once per process (then the
#: kernels load from its disk cache in ~0.1 s), which a batch worker (control kernels) or the reader
#: of a file of this many frames of 600 Hz GRF (``pipeline.opensim.fast_text.COMPILED_FROM_BYTES``)
#: has paid already; the first run ever compiles them (~10 s, cached afterwards).
COMPILED_FROM_FRAMES = 5000

_KERNELS: dict = {}
_LOCK = threading.Lock()


def available() -> bool:
    """True when numba is installed and not turned off (``UNLOADER_NUMBA=0``)."""
    from pipeline.control.compiled import available as numba_available  # numpy only: no numba imported

    return numba_available()


def wanted(frames: int) -> bool:
    """Whether a series of ``frames`` samples takes the compiled kernels: at least
    :data:`COMPILED_FROM_FRAMES` of them and numba :func:`available`."""
    return frames >= COMPILED_FROM_FRAMES and available()


def _compiled(name: str):
    kernel = _KERNELS.get(name)
    if kernel is None:
        with _LOCK:
            if not _KERNELS:
                import numba

                jit = numba.njit(cache=True, nogil=True, error_model="numpy")  # IEEE division: no check per division
                _KERNELS.update(cubic=jit(_cubic_kernel), iir=jit(_iir_kernel),
                                coloc=jit(_collocation_kernel), bspline=jit(_bspline_kernel),
                                chain=jit(_chain_kernel), gather=jit(_gather_kernel),
                                gbsv=jit(_gbsv_kernel))
        kernel = _KERNELS[name]
    return kernel


# --------------------------------------------------------------------------- kernels (plain Python, compiled by numba)


def _cubic_kernel(t, ys, at, blocks, out):
    """Natural cubic splines of every column of the series ``ys`` (a tuple of (M, c) arrays at knots
    t (M,)) at the sorted points ``at`` (P,), into out (P, Σc), block by block: block
    (a0, a1, i0, i1) evaluates points a0:a1 with the spline through samples i0:i1 alone.

    Per block: LAPACK ``dpttrf``'s L D Lᵀ of the system h₋ m₋ + 2 (h₋ + h₊) m + h₊ m₊ = Δslope of
    the inner knots, ``dptts2``'s sweeps (forward B_i −= B_i−1 e_i−1, backward
    B_i = B_i / d_i − B_i+1 e_i, every column of a row together; slopes and the backward sweep
    multiply by the reciprocals 1/h, 1/d shared by every column), then natural_cubic_rows'
    weights s = y_k L/h + y_k+1 R/h + m_k (L³/h − h L)/6 + m_k+1 (R³/h − h R)/6.
    Returns 0, or the 1-based index of the first non-positive pivot (dpttrf's info)."""
    width = out.shape[1]
    for block in range(blocks.shape[0]):
        a0, a1, i0, i1 = blocks[block, 0], blocks[block, 1], blocks[block, 2], blocks[block, 3]
        m = i1 - i0
        n = m - 2
        h = np.empty(m - 1)
        rh = np.empty(m - 1)
        for i in range(m - 1):
            h[i] = t[i0 + i + 1] - t[i0 + i]
            rh[i] = 1.0 / h[i]
        d = np.empty(n)
        e = np.empty(n)
        d[0] = 2.0 * (h[0] + h[1])
        for i in range(n - 1):  # dpttrf
            if d[i] <= 0.0:
                return i + 1
            ei = h[i + 1]
            e[i] = ei / d[i]
            d[i + 1] = 2.0 * (h[i + 1] + h[i + 2]) - e[i] * ei
        if d[n - 1] <= 0.0:
            return n
        y = np.empty((m, width))  # the block's samples, row by row (contiguous: the sweeps below vectorise)
        for i in range(m):
            col = 0
            for s in range(len(ys)):
                series = ys[s]
                for j in range(series.shape[1]):
                    y[i, col] = series[i0 + i, j]
                    col += 1
        b = np.empty((n, width))
        slope = np.empty(width)
        for j in range(width):
            slope[j] = (y[1, j] - y[0, j]) * rh[0]
        for j in range(width):
            s1 = (y[2, j] - y[1, j]) * rh[1]
            b[0, j] = s1 - slope[j]
            slope[j] = s1
        for i in range(1, n):
            r1, ei = rh[i + 1], e[i - 1]
            for j in range(width):
                s1 = (y[i + 2, j] - y[i + 1, j]) * r1
                b[i, j] = (s1 - slope[j]) - b[i - 1, j] * ei
                slope[j] = s1
        rd = 1.0 / d[n - 1]
        for j in range(width):
            b[n - 1, j] = b[n - 1, j] * rd
        for i in range(n - 2, -1, -1):
            rd, ei = 1.0 / d[i], e[i]
            for j in range(width):
                b[i, j] = b[i, j] * rd - b[i + 1, j] * ei
        k = 0
        for p in range(a0, a1):
            x = at[p]
            while k < m - 2 and t[i0 + k + 1] <= x:
                k += 1
            hk = h[k]
            left = t[i0 + k + 1] - x
            right = x - t[i0 + k]
            w0, w1 = left / hk, right / hk
            w2 = left * left * left / hk - hk * left if k > 0 else 0.0
            w3 = right * right * right / hk - hk * right if k + 1 < m - 1 else 0.0
            m0, m1 = max(k - 1, 0), min(k, m - 3)
            for j in range(width):
                v = y[k, j] * w0
                v += y[k + 1, j] * w1
                v += b[m0, j] * w2
                v += b[m1, j] * w3
                out[p, j] = v
    return 0


def _iir_kernel(b, a, x, y, reverse):
    """One pass of a 3rd-order IIR filter with OpenSim's start-up (y = x on the first three samples),
    every column at once, into y (n, C); with ``reverse`` the pass runs from the last row to the
    first (sample i is row n − 1 − i of x and of y). The right-hand side Σ b_q x_i−q (q = 0 … 3 in
    order), then the unit lower triangular banded solve as ``dtbsv`` does it (the term of y_i−3 first)."""
    n, c = x.shape
    b0, b1, b2, b3 = b[0], b[1], b[2], b[3]
    a1, a2, a3 = a[1], a[2], a[3]
    step = -1 if reverse else 1
    first = n - 1 if reverse else 0
    for i in range(min(3, n)):
        r0 = first + step * i
        for j in range(c):
            y[r0, j] = x[r0, j]
    for i in range(3, n):
        r0 = first + step * i
        r1, r2, r3 = r0 - step, r0 - 2 * step, r0 - 3 * step
        for j in range(c):
            r = x[r0, j] * b0
            r += b1 * x[r1, j]
            r += b2 * x[r2, j]
            r += b3 * x[r3, j]
            r = r - y[r3, j] * a3
            r = r - y[r2, j] * a2
            y[r0, j] = r - y[r1, j] * a1


def _collocation_kernel(x, t, k, band, offset):
    """The B-spline values at each sample x_i (the rows ``offset + i`` of the collocation matrix) into
    ``band``, dgbtrf's layout (A[r, col] at row 2k + r − col; kl = ku = k): de Boor's recurrence
    (BSPLVB) on the interval [t_l, t_l+1) holding x_i, l = i + k (the last sample: the last interval)."""
    n = x.shape[0]
    nt = t.shape[0] - k - 1
    values = np.empty(k + 1)
    left = np.empty(k + 1)
    right = np.empty(k + 1)
    for i in range(n):
        xi = x[i]
        l = min(i + k, nt - 1)
        values[0] = 1.0
        for j in range(1, k + 1):
            left[j] = xi - t[l + 1 - j]
            right[j] = t[l + j] - xi
            saved = 0.0
            for r in range(j):
                temp = values[r] / (right[r + 1] + left[j - r])
                values[r] = saved + right[r + 1] * temp
                saved = left[j - r] * temp
            values[j] = saved
        row = offset + i
        for r in range(k + 1):
            col = l - k + r
            band[2 * k + row - col, col] = values[r]


def _bspline_kernel(t, c, k, lo, x, out):
    """Derivatives lo … hi (hi = lo + len(out) − 1 ≤ k) at x (P,) of the B-spline of degree k with knots
    t and coefficients c (nt, C), into out (hi − lo + 1, P, C).

    Per point: the interval t_l ≤ x < t_l+1 (l ≤ nt − 1: the last sample in the last interval; a
    walk from the previous point's, so sorted points take one step each); de Boor's recurrence
    (BSPLVB) raises the B-splines there degree by degree, and at degree k − nu their values are
    turned into the weights of the nu-th derivative of the k + 1 degree-k B-splines, nu times
    N′_i,d = d (N_i,d−1 / (t_i+d − t_i) − N_i+1,d−1 / (t_i+d+1 − t_i+1)) (de Boor's BSPLVD, as scipy's
    evaluation); the derivative is then Σ_r w_r c_l−k+r over every column."""
    nt = t.shape[0] - k - 1
    width = c.shape[1]
    hi = lo + out.shape[0] - 1
    values = np.empty(k + 1)
    left = np.empty(k + 1)
    right = np.empty(k + 1)
    w = np.empty(k + 2)
    l = k
    for p in range(x.shape[0]):
        xp = x[p]
        if xp < t[l]:
            l = k
        while l < nt - 1 and t[l + 1] <= xp:
            l += 1
        values[0] = 1.0
        for deg in range(0, k - lo + 1):
            if deg > 0:
                left[deg] = xp - t[l + 1 - deg]
                right[deg] = t[l + deg] - xp
                saved = 0.0
                for r in range(deg):
                    temp = values[r] / (right[r + 1] + left[deg - r])
                    values[r] = saved + right[r + 1] * temp
                    saved = left[deg - r] * temp
                values[deg] = saved
            nu = k - deg
            if nu > hi:
                continue
            # w[r + 1] ↔ the degree-d B-spline N_l−d+r (w[0] = 0 below the first): raise d from deg to k
            w[0] = 0.0
            for r in range(deg + 1):
                w[r + 1] = values[r]
            for d in range(deg + 1, k + 1):
                w[d + 1] = 0.0
                for r in range(d, -1, -1):  # N_l−d+r,d: from N_l−d+r,d−1 (w[r]) and N_l−d+r+1,d−1 (w[r + 1])
                    i = l - d + r
                    a = w[r] / (t[i + d] - t[i]) if r > 0 else 0.0
                    b = w[r + 1] / (t[i + d + 1] - t[i + 1]) if r < d else 0.0
                    w[r + 1] = d * (a - b)
            row = out[nu - lo, p]
            base = l - k
            w1 = w[1]
            for j in range(width):
                row[j] = w1 * c[base, j]
            for r in range(1, k + 1):
                wr = w[r + 1]
                for j in range(width):
                    row[j] += wr * c[base + r, j]


def _chain_kernel(R_parent, p_parent, pre, shift, axis_index, prismatic, theta, cos, sin, F, M, loaded, tau, R_out, p_out,
                  want_R):
    """One joint of the batched kinematics for every frame n (component-first: R (3, 3, N), p (3, N)):
    the aligned frame R′ = R_parent · pre, p = p_parent + R_parent · shift; the axis u = R′[:, i];
    if ``loaded``, τ_n = u · (M − p × F) (revolute) or u · F (prismatic); a prismatic joint moves p
    by u θ; with ``want_R`` R_out = R′ · R_i(θ) (revolute: the two other columns mix with cos, sin)
    or R′ (prismatic). p_out = the joint origin. As pipeline.dynamics' _aligned_frame,
    _times_rotation and the torque there, one frame at a time."""
    n = theta.shape[0]
    i = axis_index
    j, k = (i + 1) % 3, (i + 2) % 3
    A = np.empty((3, 3))
    for f in range(n):
        px, py, pz = p_parent[0, f], p_parent[1, f], p_parent[2, f]
        for r in range(3):
            r0, r1, r2 = R_parent[r, 0, f], R_parent[r, 1, f], R_parent[r, 2, f]
            if r == 0:
                px += r0 * shift[0] + r1 * shift[1] + r2 * shift[2]
            elif r == 1:
                py += r0 * shift[0] + r1 * shift[1] + r2 * shift[2]
            else:
                pz += r0 * shift[0] + r1 * shift[1] + r2 * shift[2]
            for c in range(3):
                A[r, c] = r0 * pre[0, c] + r1 * pre[1, c] + r2 * pre[2, c]
        ux, uy, uz = A[0, i], A[1, i], A[2, i]
        if loaded:
            fx, fy, fz = F[0, f], F[1, f], F[2, f]
            if prismatic:
                tau[f] = ux * fx + uy * fy + uz * fz
            else:
                ax = M[0, f] - (py * fz - pz * fy)
                ay = M[1, f] - (pz * fx - px * fz)
                az = M[2, f] - (px * fy - py * fx)
                tau[f] = ux * ax + uy * ay + uz * az
        if prismatic:
            th = theta[f]
            px += ux * th
            py += uy * th
            pz += uz * th
        p_out[0, f] = px
        p_out[1, f] = py
        p_out[2, f] = pz
        if want_R:
            if prismatic:
                for r in range(3):
                    for c in range(3):
                        R_out[r, c, f] = A[r, c]
            else:
                cf, sf = cos[f], sin[f]
                for r in range(3):
                    R_out[r, i, f] = A[r, i]
                    R_out[r, j, f] = A[r, j] * cf + A[r, k] * sf
                    R_out[r, k, f] = A[r, k] * cf - A[r, j] * sf


def _gather_kernel(values, source, out):
    """out[i, j] = values[i, source[j]], or 0 where source[j] is past the last column."""
    n, width = values.shape
    for i in range(n):
        for j in range(source.shape[0]):
            c = source[j]
            out[i, j] = values[i, c] if c < width else 0.0


def _gbsv_kernel(ab, kl, ku, rhs):
    """LAPACK ``dgbsv`` (``dgbtf2``'s LU with partial pivoting of the band, then ``dgbtrs``) of every column
    of rhs (n, C) at once, in place; ab (2kl+ku+1, n) in dgbtrf's layout (A[r, c] at row kl+ku+r−c)
    is overwritten by the factor. Row j's elimination is applied to the right-hand sides as soon
    as column j is factored (one pass down the rows), U's back substitution as in ``dgbtrs``.
    Returns 0, or the 1-based index of a zero pivot."""
    n, c = rhs.shape
    kv = kl + ku
    for j in range(ku + 1, min(kv, n)):  # dgbtf2: the fill-in rows of the first columns start at zero
        for i in range(kv - j, kl):
            ab[i, j] = 0.0
    ju = 0
    for j in range(n):
        if j + kv < n:
            for i in range(kl):
                ab[i, j + kv] = 0.0
        km = min(kl, n - 1 - j)
        jp = 0
        best = abs(ab[kv, j])
        for i in range(1, km + 1):
            if abs(ab[kv + i, j]) > best:
                best = abs(ab[kv + i, j])
                jp = i
        if ab[kv + jp, j] == 0.0:
            return j + 1
        ju = max(ju, min(j + ku + jp, n - 1))
        if jp != 0:
            for col in range(j, ju + 1):  # swap rows j and j + jp of A in columns j … ju
                tmp = ab[kv + jp + j - col, col]
                ab[kv + jp + j - col, col] = ab[kv + j - col, col]
                ab[kv + j - col, col] = tmp
            for k in range(c):
                tmp = rhs[j + jp, k]
                rhs[j + jp, k] = rhs[j, k]
                rhs[j, k] = tmp
        if km > 0:
            r = 1.0 / ab[kv, j]
            for i in range(1, km + 1):
                ab[kv + i, j] *= r
            for col in range(j + 1, ju + 1):
                u = ab[kv + j - col, col]
                if u != 0.0:
                    for i in range(1, km + 1):
                        ab[kv + j + i - col, col] = ab[kv + j + i - col, col] - ab[kv + i, j] * u
            for i in range(1, km + 1):  # dgbtrs' forward step for row j
                f = ab[kv + i, j]
                for k in range(c):
                    rhs[j + i, k] = rhs[j + i, k] - f * rhs[j, k]
    for jrow in range(n - 1, -1, -1):
        dj = ab[kv, jrow]
        for k in range(c):
            rhs[jrow, k] = rhs[jrow, k] / dj
        for i in range(jrow - 1, max(0, jrow - kv) - 1, -1):
            f = ab[kv + i - jrow, jrow]
            for k in range(c):
                rhs[i, k] = rhs[i, k] - rhs[jrow, k] * f
    return 0


# --------------------------------------------------------------------------- entry points


def natural_cubic_blocks(time: np.ndarray, series, at: np.ndarray, blocks: np.ndarray, out: np.ndarray) -> int:
    """:func:`pipeline.dynamics.natural_cubic_window`'s blocks in one compiled call: for each row
    (a0, a1, i0, i1) of ``blocks`` the values at ``at[a0:a1]`` of the natural cubic splines through
    samples i0:i1 of every column of ``series`` (arrays (M, c) at ``time``) into ``out[a0:a1]``
    (P, Σc). Every block needs at least 4 samples. Equal to natural_cubic_rows to rounding
    (reciprocals instead of divisions). Returns 0, or dpttrf's info of a block whose system is
    not positive definite."""
    ys = tuple(np.asarray(x, dtype=float) for x in series)
    if len({(y.ndim, y.flags.c_contiguous, y.flags.f_contiguous) for y in ys}) > 1:
        # one array type for the kernel's tuple (numba types a strided view and a contiguous array apart)
        ys = tuple(np.ascontiguousarray(y) for y in ys)
    # the series as they are otherwise: a GRF table's column views are read in place, block by block
    # (the kernel copies each block's samples anyway), not copied whole first (~15 MB for 600 Hz, 10,000 frames)
    return int(_compiled("cubic")(time, ys, at, np.ascontiguousarray(blocks, dtype=np.int64), out))


def iir_pass(b: np.ndarray, a: np.ndarray, x: np.ndarray, reverse: bool = False) -> np.ndarray:
    """:func:`pipeline.filtering._one_pass` of a 3rd-order filter on the columns of ``x`` (n, C), C-contiguous;
    with ``reverse`` on the rows in reverse order (``_one_pass(b, a, x[::-1])[::-1]``). Returns (n, C)."""
    b, a = np.asarray(b, dtype=float), np.asarray(a, dtype=float)
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    y = np.empty(x.shape)
    _compiled("iir")(b, a, np.ascontiguousarray(x, dtype=float), y, reverse)
    return y


def collocation_rows(x: np.ndarray, knots: np.ndarray, k: int, band: np.ndarray, offset: int) -> None:
    """Fill the rows ``offset …`` of a collocation band (dgbtrf layout, kl = ku = k) with the B-spline
    values at the samples ``x`` (knots: x0 ×k, x, x_n−1 ×k); scipy's ``_coloc`` in public terms."""
    _compiled("coloc")(x, knots, k, band, offset)


def bspline_derivatives(spline, x: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Derivatives ``lo`` … ``hi`` at the sorted points ``x`` (P,) of a scipy ``BSpline`` with 2-D coefficients
    (nt, C): (hi − lo + 1, P, C), by the compiled recurrence in one pass over the points; equal to
    ``spline(x, nu)`` to rounding for every x within the knots."""
    c = np.ascontiguousarray(spline.c, dtype=float)
    out = np.empty((hi - lo + 1, len(x), c.shape[1]))
    _compiled("bspline")(np.asarray(spline.t, dtype=float), c, int(spline.k), int(lo),
                         np.ascontiguousarray(x, dtype=float), out)
    return out


def chain_step(R_parent, p_parent, pre, shift, axis_index: int, prismatic: bool, theta, load, tau_row, want_R: bool):
    """:func:`_chain_kernel` for one joint: R_parent (3, 3, N) and p_parent (3, N) C-contiguous (the world's:
    identity and zeros), ``pre`` (3, 3) and ``shift`` (3,) the joint's constant placement in its
    parent's aligned frame, ``theta`` (N,) its coordinate, ``load`` None or the (F, M) (3, N) on its
    subtree, τ written into ``tau_row`` (N,). Returns (R (3, 3, N) or None, p (3, N))."""
    n = len(theta)
    theta = np.ascontiguousarray(theta, dtype=float)
    if prismatic or not want_R:  # the joint's own rotation only where a child or the caller needs it
        cos = sin = theta
    else:
        cos, sin = np.cos(theta), np.sin(theta)
    F, M = load if load is not None else (p_parent, p_parent)
    R_out = np.empty((3, 3, n)) if want_R else R_parent
    p_out = np.empty((3, n))
    _compiled("chain")(R_parent, p_parent, pre, shift, int(axis_index), bool(prismatic), theta, cos, sin, F, M,
                       load is not None, tau_row, R_out, p_out, bool(want_R))
    return (R_out if want_R else None), p_out


def take_columns(values: np.ndarray, source: np.ndarray) -> np.ndarray | None:
    """``np.take(values, source, axis=1)`` (N, len(source)) row-major, with 0 where ``source[j]`` ≥ the number of
    columns, in one compiled pass (numpy's take on a long (N, ~30) array costs ~4 ns a value); None
    when the kernels are not :func:`wanted` for N rows (the caller takes numpy's path)."""
    if values.ndim != 2 or not wanted(values.shape[0]):
        return None
    out = np.empty((values.shape[0], len(source)))
    _compiled("gather")(np.asarray(values, dtype=float), np.asarray(source, dtype=np.int64), out)
    return out


def banded_solve(ab: np.ndarray, kl: int, ku: int, rhs: np.ndarray) -> int:
    """``dgbsv`` of every column of ``rhs`` (n, C) C-contiguous, in place (:func:`_gbsv_kernel`); ``ab`` (F or C
    order, (2kl+ku+1, n)) is overwritten by the factor. Returns 0 or the index of a zero pivot."""
    return int(_compiled("gbsv")(ab, int(kl), int(ku), rhs))


