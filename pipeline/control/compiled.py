"""The control stage's loops compiled (numba): the vectorised closed loop, the scalar (ABA) loop, the settling.

- :func:`run` — :func:`pipeline.control.simulate.simulate_batch`'s closed loop, row by row;
- :func:`run_scalar` — :func:`pipeline.control.simulate.simulate_aba_python` step for step;
- :func:`knee_torque`, :func:`settle`, :func:`bisect_settle`, :func:`box_bounds` — the knee's
  settling and torque per element, and the robust bounds over the uncertainty box.

Each does the floating-point operations of the path it replaces in the same order: the
scalar loop, the settling, the torques and the bounds equal theirs to the bit, the batch loop
the numpy path's to rounding (its sums of squares run in another order); tests compare them.

The rows of a batch are independent, so the compiled loop runs each row through all steps
with plain floats: the same operations in the same order as the numpy path (controller,
saturation, knee step with one warm-started Newton iteration, semi-implicit Euler, hard
stops; metrics accumulated step by step), without a numpy call per step. ``numba`` is
optional: :func:`available` says whether this path can run; the numpy path is the reference
and tests compare both.

Array conventions (SI): per-step arrays are time-major (n, X) with X = 1 (shared by every
row) or X = B (one column per row); per-row parameters are (B,) arrays.
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np

_KERNEL = None


def available() -> bool:
    """True when numba is installed and not disabled (UNLOADER_NUMBA=0)."""
    if os.environ.get("UNLOADER_NUMBA", "1") == "0":
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _column(a, n: int) -> np.ndarray:
    """A per-step quantity as a C-contiguous (n, X) float array."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        a = np.full((n, 1), float(a))
    elif a.ndim == 1:
        a = a[:, None]
    return np.ascontiguousarray(a)


def _row(a, B: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), (B,)))


def _loop(theta0, omega0, r0, r1, base, src_r, src_b, drive, t_max, rho, inv_eps, use_layer, kp, kd, lam, dt, inv_I,
          grav_coef, inertia, stop, mask, has_knee, tn, dep_m, dep_l, r_m, r_l, f_total, moment0, K1, K2,
          law_n, h_m, h_l, conserve, k_lig, keep_from, kept_theta, kept_m, kept_l, fail_max, fail_sum_sq, fail_rms,
          n_mask, max_err, sum_sq, peak, sat_steps, group, group_passed, pass_max):
    n = r0.shape[0]
    B = theta0.shape[0]
    for j in range(B):
        if group[j] >= 0 and group_passed[group[j]]:  # a lower level of its group passed: not simulated
            max_err[j], sum_sq[j], peak[j], sat_steps[j] = math.nan, math.nan, math.nan, math.nan
            if keep_from >= 0:
                kept_theta[j, :] = math.nan
                kept_m[j, :] = math.nan
                kept_l[j, :] = math.nan
            continue
        jr = src_r[j]  # the reference column row j follows
        jb = src_b[j]
        jd = j if drive.shape[1] > 1 else 0
        jk = j if dep_m.shape[1] > 1 else 0
        jK = j if K1.shape[0] > 1 else 0
        k1, k2 = K1[jK], K2[jK]
        theta, omega, u = theta0[j], omega0[j], 0.0
        tau_k, f_m, f_l = 0.0, 0.0, 0.0
        tm, rh, ie = t_max[j], rho[j], inv_eps[j]
        me, ss, pk, st = 0.0, 0.0, 0.0, 0.0
        for k in range(n):
            e = theta - r0[k, jr]
            ed = omega - r1[k, jr]
            if use_layer:
                x = (ed + lam * e) * ie
                v = rh * min(max(x, -1.0), 1.0)
            else:
                sg = ed + lam * e
                v = rh * (1.0 if sg > 0.0 else (-1.0 if sg < 0.0 else 0.0))
            command = base[k, jb] - kp * e - kd * ed - v
            if grav_coef != 0.0:
                command = command + grav_coef * math.sin(theta)
            torque = min(max(command, -tm), tm)
            if mask[k]:
                ae = abs(e)
                if ae > me:
                    me = ae
                ss += ae * ae
                # rejected whatever follows (max |e| and the sum of squares only grow): stop the row
                if me > fail_max[j] or (ss > fail_sum_sq[j] and math.sqrt(ss / n_mask) > fail_rms):
                    if keep_from >= 0:
                        kept_theta[j, :] = math.nan
                        kept_m[j, :] = math.nan
                        kept_l[j, :] = math.nan
                    break
            ac = abs(command)
            if ac > pk:
                pk = ac
            if ac > tm:
                st += 1.0
            if has_knee:
                s = tn[k] - theta
                shift_m = s * (-r_m[k, jk])
                shift_l = s * r_l[k, jk]
                x_m = dep_m[k, jk] + shift_m + u
                x_l = dep_l[k, jk] + shift_l + u
                c = min(max(x_m, 0.0), h_m)
                b = max(x_m - h_m, 0.0)
                if law_n == 1.5:
                    sc, sb = math.sqrt(c), math.sqrt(b)
                    fm, gm = k1 * c * sc + k2 * b * sb, 1.5 * (k1 * sc + k2 * sb)
                else:
                    fm, gm = k1 * c**law_n + k2 * b**law_n, law_n * (k1 * c ** (law_n - 1) + k2 * b ** (law_n - 1))
                c = min(max(x_l, 0.0), h_l)
                b = max(x_l - h_l, 0.0)
                if law_n == 1.5:
                    sc, sb = math.sqrt(c), math.sqrt(b)
                    fl, gl = k1 * c * sc + k2 * b * sb, 1.5 * (k1 * sc + k2 * sb)
                else:
                    fl, gl = k1 * c**law_n + k2 * b**law_n, law_n * (k1 * c ** (law_n - 1) + k2 * b ** (law_n - 1))
                if conserve:
                    du = (f_total[k, jk] - fm - fl) / max(gm + gl, 1e-3)
                    new_u = min(max(u + du, -max(shift_m, shift_l)), -min(shift_m, shift_l))
                    fm = max(fm + gm * (new_u - u), 0.0)
                    fl = max(fl + gl * (new_u - u), 0.0)
                    u = new_u
                tau_k = moment0[k, jk] + fm * (-r_m[k, jk]) + fl * r_l[k, jk] + k_lig * s
                f_m, f_l = fm, fl
            if keep_from >= 0 and k >= keep_from:
                kept_theta[j, k - keep_from] = theta
                kept_m[j, k - keep_from] = f_m
                kept_l[j, k - keep_from] = f_l
            if grav_coef != 0.0:
                omega = omega + dt * ((torque + drive[k, jd] + tau_k - grav_coef * math.sin(theta)) / inertia)
            else:
                omega = omega + (dt * inv_I) * (torque + drive[k, jd] + tau_k)
            theta = theta + dt * omega
            if stop > 0.0:
                if theta > stop:
                    theta = stop
                    if omega > 0.0:
                        omega = 0.0
                elif theta < -stop:
                    theta = -stop
                    if omega < 0.0:
                        omega = 0.0
        max_err[j], sum_sq[j], peak[j], sat_steps[j] = me, ss, pk, st
        if group[j] >= 0 and me <= pass_max and math.sqrt(ss / n_mask) <= fail_rms:  # the acceptance of accepted()
            group_passed[group[j]] = True


def _kernel():
    global _KERNEL
    if _KERNEL is None:
        import numba

        _KERNEL = numba.njit(cache=True, nogil=True)(_loop)
    return _KERNEL


def _sources(columns: int, B: int, row_source) -> np.ndarray:
    """Per row the column of a per-step (n, columns) array it reads: shared, one per row, or ``row_source``."""
    if columns == 1:
        return np.zeros(B, dtype=np.int64)
    if row_source is not None and columns != B:
        return np.ascontiguousarray(row_source, dtype=np.int64)
    return np.arange(B, dtype=np.int64)


def run(setup, drive, theta, omega, t_max, rho, eps, use_layer: bool, keep_from, stop_failed=False,
        first_pass=None) -> dict:
    """The batch's metrics (and kept last-cycle θ, MCF, LCF) from the compiled loop; see simulate_batch.

    ``stop_failed`` rows end at the step they fail the acceptance (:func:`pipeline.control.simulate.accepted`).
    ``first_pass`` (B,) int: the rows run in order, and a row whose group (≥ 0) already has an
    accepted row is not simulated (nan metrics and kept cycle); −1: always simulated.
    """
    cfg, gains, I = setup.cfg, setup.gains, setup.inertia
    n, B = setup.time.size, theta.size
    ref, knee = setup.ref, setup.knee
    ff = np.asarray(setup.feedforward, dtype=float)
    column = lambda a: a[:, None] if a.ndim == 1 else a  # noqa: E731
    base = column(gains.inertia * ref[2]) + setup.nonlinear[:, None]
    base = base + (column(ff) if ff.ndim else ff)
    g = setup.gravity
    grav_coef = float(-I.mass * g * I.com_height) if g else 0.0
    inv_eps = 1.0 / eps if use_layer else np.ones(B)
    if knee is not None:
        kn = (knee.theta_natural, _column(knee.delta_M, n), _column(knee.delta_L, n), _column(knee.r_MA, n),
              _column(knee.r_LA, n), _column(knee.F_total, n), _column(knee.moment0, n),
              np.atleast_1d(np.asarray(knee.K1, dtype=float)), np.atleast_1d(np.asarray(knee.K2, dtype=float)),
              float(knee.n), float(knee.h_medial), float(knee.h_lateral), bool(knee.conserve), float(knee.ligament_stiffness))
    else:
        z = np.zeros((n, 1))
        kn = (np.zeros(n), z, z, z, z, z, z, np.ones(1), np.ones(1), 1.5, 0.0, 0.0, False, 0.0)
    keep = -1 if keep_from is None else int(keep_from)
    kept = {k: np.empty((B, n - keep if keep >= 0 else 0)) for k in ("theta", "MCF", "LCF")}
    max_err, sum_sq, peak, sat = np.zeros(B), np.zeros(B), np.zeros(B), np.zeros(B)
    mask = setup.metric_mask
    n_mask = max(int(mask.sum()), 1)
    max_rad, rms_rad = math.radians(cfg.max_error_deg), math.radians(cfg.rms_error_deg)
    stopping = np.broadcast_to(np.asarray(stop_failed, dtype=bool), (B,))
    fail_max = np.where(stopping, max_rad, math.inf)
    # a cheap pre-check of the sum of squares; the exact test is the acceptance's sqrt(ss / n) > rms
    fail_sum_sq = np.where(stopping, rms_rad * rms_rad * n_mask * (1.0 - 1e-9), math.inf)
    group = np.full(B, -1, dtype=np.int64) if first_pass is None else np.ascontiguousarray(first_pass, dtype=np.int64)
    r0, r1, base = _column(ref[0], n), _column(ref[1], n), _column(base, n)
    src_r = _sources(r0.shape[1], B, setup.row_source)
    src_b = _sources(base.shape[1], B, setup.row_source)
    _kernel()(
        np.ascontiguousarray(theta, dtype=float), np.ascontiguousarray(omega, dtype=float),
        r0, r1, base, src_r, src_b, _column(drive, n),
        _row(t_max, B), _row(rho, B), _row(inv_eps, B), bool(use_layer), float(gains.kp), float(gains.kd),
        float(gains.lam), float(setup.dt), float(1.0 / I.frontal), grav_coef, float(I.frontal), float(setup.hard_stop),
        np.ascontiguousarray(mask), knee is not None, np.ascontiguousarray(kn[0], dtype=float), *kn[1:],
        keep, kept["theta"], kept["MCF"], kept["LCF"], fail_max, fail_sum_sq, rms_rad, float(n_mask),
        max_err, sum_sq, peak, sat, group, np.zeros(int(group.max(initial=-1)) + 1, dtype=np.bool_), max_rad,
    )
    out = dict(max_abs_error_rad=max_err, rms_error_rad=np.sqrt(sum_sq / n_mask),
               saturated_time_s=sat * setup.dt, peak_command_nm=peak)
    if keep_from is not None:
        out["kept"] = kept
    return out


def _settle_loop(dm, dl, F, K1, K2, hm, hl, law_n, tol, iterations, out):
    """Per element the safeguarded Newton of :func:`pipeline.control.knee.settle_newton` (same steps)."""
    for i in range(dm.shape[0]):
        out[i] = _newton_settle(dm[i], dl[i], F[i], K1[i], K2[i], hm[i], hl[i], law_n, tol, iterations)


def _force_and_slope(x, k1, k2, law_n, h):
    """The two-layer law's elastic force (N) at depth ``x`` (m) and its slope dF/dx (N/m)."""
    c = min(max(x, 0.0), h)
    b = max(x - h, 0.0)
    if law_n == 1.5:
        sc, sb = math.sqrt(c), math.sqrt(b)
        return k1 * c * sc + k2 * b * sb, 1.5 * (k1 * sc + k2 * sb)
    return k1 * c**law_n + k2 * b**law_n, law_n * (k1 * c ** (law_n - 1) + k2 * b ** (law_n - 1))


def _newton_settle(dm, dl, f, k1, k2, h_m, h_l, law_n, tol, iterations):
    """One element of :func:`_settle_loop`: u (m) with F(dm + u) + F(dl + u) = f (0 for f ≤ 0)."""
    if not f > 0.0:
        return 0.0
    inv_n = 1.0 / law_n
    lo = -max(dm, dl)
    hi = lo + abs(dm - dl) + 2.0 * (h_m + h_l) + (f / k2) ** inv_n + (f / k1) ** inv_n
    u = min(max(0.0, lo), hi)
    for _ in range(iterations):
        f_m, g_m = _force_and_slope(dm + u, k1, k2, law_n, h_m)
        f_l, g_l = _force_and_slope(dl + u, k1, k2, law_n, h_l)
        r = f_m + f_l - f
        if r > 0:
            hi = u
        else:
            lo = u
        slope = g_m + g_l
        step = u - r / slope if slope != 0.0 else math.nan
        if (not (step > lo and step < hi)) or slope <= 0:
            new = 0.5 * (lo + hi)
        else:
            new = step
        done = abs(new - u) < tol
        u = new
        if done:
            break
    return u


def _force(x, k1, k2, law_n, h):
    """The two-layer law's elastic force (N) at depth ``x`` (m): :func:`pipeline.contact.elastic_force`."""
    c = min(max(x, 0.0), h)
    b = max(x - h, 0.0)
    if law_n == 1.5:  # x^1.5 as x·√x: 5x cheaper than pow, equal to rounding
        return k1 * c * math.sqrt(c) + k2 * b * math.sqrt(b)
    return k1 * c**law_n + k2 * b**law_n


def _knee_torque_loop(d_M, d_L, r_MA, r_LA, s, K1, K2, f_total, moment0, law_n, h_m, h_l, k_lig, conserve, tol,
                      iterations, torque, mcf, lcf, settling):
    """Per element :func:`pipeline.control.knee.knee_torque` from the unbraced load and moment: settling,
    forces and τ_knee in one pass."""
    for i in range(d_M.shape[0]):
        k1, k2, si = K1[i], K2[i], s[i]
        dm = d_M[i] - si * r_MA[i]
        dl = d_L[i] + si * r_LA[i]
        u = _newton_settle(dm, dl, f_total[i], k1, k2, h_m, h_l, law_n, tol, iterations) if conserve else 0.0
        fm = _force(dm + u, k1, k2, law_n, h_m)
        fl = _force(dl + u, k1, k2, law_n, h_l)
        torque[i] = moment0[i] - (fm * r_MA[i] - fl * r_LA[i]) + k_lig * si
        mcf[i], lcf[i], settling[i] = fm, fl, u


_JIT: dict = {}
_JIT_LOCK = threading.Lock()  # threaded workers (dask) may ask for the loops at the same time


def _jit(name: str):
    """The compiled loop ``name``; the per-element helpers are compiled first and rebound here, so the loops call them."""
    if not _JIT:
        with _JIT_LOCK:
            if not _JIT:
                import numba

                jit = numba.njit(cache=True, nogil=True)
                g = globals()
                for helper in ("_force", "_force_and_slope", "_newton_settle"):  # callees before callers
                    g[helper] = jit(getattr(g[helper], "py_func", g[helper]))
                loops = {loop: jit(g[loop]) for loop in ("_settle_loop", "_knee_torque_loop", "_bisect_settle_loop")}
                _JIT.update(loops)  # filled in one step: another thread sees all of it or none
    return _JIT[name]


def settle(dm, dl, F, K1, K2, hm, hl, law_n: float, tol: float, iterations: int) -> np.ndarray:
    """Flat (N,) float arrays in, the settling u (m) per element out; see settle_newton."""
    out = np.empty(dm.shape[0])
    arrays = (np.ascontiguousarray(a, dtype=float) for a in (dm, dl, F, K1, K2, hm, hl))
    _jit("_settle_loop")(*arrays, float(law_n), float(tol), int(iterations), out)
    return out


def knee_torque(kc, s, f_total, moment0, tol: float = 1e-13, iterations: int = 60) -> dict:
    """:func:`pipeline.control.knee.knee_torque` compiled: τ_knee, MCF', LCF', u on the broadcast shape of ``kc`` and ``s``.

    ``f_total``, ``moment0``: F(δ_M) + F(δ_L) and F(δ_M) r_MA − F(δ_L) r_LA of the unbraced knee
    (numpy's, so that the settling solves exactly the numpy path's equation).
    """
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (kc.delta_M, kc.delta_L, kc.r_MA, kc.r_LA, s,
                                                                         kc.K1, kc.K2, f_total, moment0)))
    shape = arrays[0].shape
    flat = [np.ascontiguousarray(a).ravel() for a in arrays]
    out = {key: np.empty(flat[0].size) for key in ("torque", "MCF", "LCF", "settling")}
    _jit("_knee_torque_loop")(*flat, float(kc.n), float(kc.h_medial), float(kc.h_lateral), float(kc.ligament_stiffness),
                              bool(kc.conserve), float(tol), int(iterations), out["torque"], out["MCF"], out["LCF"],
                              out["settling"])
    return {key: value.reshape(shape) for key, value in out.items()}


def _bisect_settle_loop(dm, dl, F, K1, K2, law_n, h_m, h_l, iterations, out):
    """The bisection of :func:`pipeline.load_shift.settle` on every element (same bracket, same halvings).

    The elements are halved side by side, each halving a pass over all of them (``lo``, ``hi``
    arrays), as the numpy path does: every element takes all ``iterations`` halvings (a bracket
    at its fixed point stays there), and the pass has no branch the processor cannot turn into
    vector selects, so it runs several elements per instruction (about 3× the element-by-element
    loop that stopped each at its fixed point, with the same values: tests/control/test_compiled.py).
    """
    n = dm.shape[0]
    inv_n = 1.0 / law_n
    lo, hi = np.empty(n), np.empty(n)
    for i in range(n):
        f = F[i]
        start = -max(dm[i], dl[i])
        lo[i] = start
        hi[i] = start + abs(dm[i] - dl[i]) + 2.0 * (h_m + h_l) + (f / K2) ** inv_n + (f / K1) ** inv_n
    if law_n == 1.5:  # _force written out (x^1.5 as x·√x), so that the pass vectorises
        for _ in range(iterations):
            for i in range(n):
                mid = 0.5 * (lo[i] + hi[i])
                x = dm[i] + mid
                c, b = min(max(x, 0.0), h_m), max(x - h_m, 0.0)
                total = K1 * c * math.sqrt(c) + K2 * b * math.sqrt(b)
                x = dl[i] + mid
                c, b = min(max(x, 0.0), h_l), max(x - h_l, 0.0)
                below = total + (K1 * c * math.sqrt(c) + K2 * b * math.sqrt(b)) < F[i]
                lo[i] = mid if below else lo[i]
                hi[i] = hi[i] if below else mid
    else:
        for _ in range(iterations):
            for i in range(n):
                mid = 0.5 * (lo[i] + hi[i])
                below = _force(dm[i] + mid, K1, K2, law_n, h_m) + _force(dl[i] + mid, K1, K2, law_n, h_l) < F[i]
                lo[i] = mid if below else lo[i]
                hi[i] = hi[i] if below else mid
    for i in range(n):  # no load, no settling
        out[i] = 0.5 * (lo[i] + hi[i]) if F[i] > 0.0 else 0.0


def bisect_settle(d_m, d_l, F, K1: float, K2: float, law_n: float, h_m: float, h_l: float, iterations: int) -> np.ndarray:
    """The axial settling u (m) of :func:`pipeline.load_shift.settle`, compiled: arrays (any one shape) in, u out.

    ``F`` is the (clipped, ≥ 0) total load; the law's parameters are scalars.
    """
    d_m, d_l, F = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (d_m, d_l, F)))
    shape = d_m.shape
    out = np.empty(d_m.size)
    flat = (np.ascontiguousarray(a).ravel() for a in (d_m, d_l, F))
    _jit("_bisect_settle_loop")(*flat, float(K1), float(K2), float(law_n), float(h_m), float(h_l), int(iterations), out)
    return out.reshape(shape)


def _scalar_loop(theta, omega, r0s, r1s, r2s, nonlinear, ff, ds, t_max, rho, eps, inertia, wn, zeta, lam, dt, dinv,
                 stop, has_knee, tn, dM, dL, rM, rL, F_total, moment0, K1, K2, law_n, h_m, h_l, cap_m, cap_l, conserve,
                 k_lig, h_theta, h_omega, h_command, h_torque, h_robust, h_knee, h_mcf, h_lcf):
    """:func:`pipeline.control.simulate.simulate_aba_python` step for step (no gravity): the same floating-point
    operations in the same order (the controller of ``brace_command_float``, the knee of ``KneeFloat.step``,
    θ̈ = D⁻¹ τ, which is Pinocchio's ABA on the 1-DOF frontal model bit for bit, the hinge stops)."""
    u, tau_k, f_m, f_l = 0.0, 0.0, 0.0, 0.0
    e_n = law_n - 1.0
    for k in range(r0s.shape[0]):
        # brace_command_float with known = nonlinear + grav (0) + ff
        known = nonlinear[k] + 0.0 + ff[k]
        e = theta - r0s[k]
        ed = omega - r1s[k]
        sigma = ed + lam * e
        if eps > 0.0:
            x = sigma / eps
            v = rho * (1.0 if x > 1.0 else (-1.0 if x < -1.0 else x))
        else:
            v = rho if sigma > 0.0 else (-rho if sigma < 0.0 else 0.0)
        command = inertia * (r2s[k] - wn * wn * e - 2.0 * zeta * wn * ed) + known - v
        torque = t_max if command > t_max else (-t_max if command < -t_max else command)
        if has_knee:
            tau_k, f_m, f_l, u = _knee_float_step(k, theta, u, tn, dM, dL, rM, rL, F_total, moment0, K1, K2, law_n, e_n,
                                                  h_m, h_l, cap_m, cap_l, conserve, k_lig)
        h_theta[k], h_omega[k], h_command[k], h_torque[k] = theta, omega, command, torque
        h_robust[k], h_knee[k], h_mcf[k], h_lcf[k] = v, tau_k, f_m, f_l
        # FrontalPlant.step: semi-implicit Euler on ABA's θ̈
        omega = omega + dt * ((torque + ds[k] - nonlinear[k] + tau_k) * dinv)
        theta = theta + dt * omega
        if stop > 0.0:  # hard_stop_float
            if theta > stop:
                theta, omega = stop, (omega if omega < 0.0 else 0.0)
            elif theta < -stop:
                theta, omega = -stop, (omega if omega > 0.0 else 0.0)


def _knee_float(x, h, cap, K1, K2, law_n, e_n):
    """``KneeFloat._f``: the two-layer force (N) at depth ``x`` and its slope."""
    if x <= 0.0:
        return 0.0, 0.0
    if x <= h:
        p = x**e_n
        return K1 * p * x, law_n * K1 * p
    b = x - h
    p = b**e_n
    return cap + K2 * p * b, law_n * K2 * p


def _knee_float_step(k, theta, u, tn, dM, dL, rM, rL, F_total, moment0, K1, K2, law_n, e_n, h_m, h_l, cap_m, cap_l,
                     conserve, k_lig):
    """``KneeFloat.step``: τ_knee, MCF', LCF', u at step ``k`` (Newton to 1e-13 m inside the bracket)."""
    s = tn[k] - theta
    open_m, close_l = s * rM[k], s * rL[k]
    d_m, d_l = dM[k] - open_m, dL[k] + close_l
    if conserve:
        if -close_l < open_m:
            lo, hi = -close_l, open_m
        else:
            lo, hi = open_m, -close_l
        u = min(max(u, lo), hi)
        target = F_total[k]
        for _ in range(60):
            f_m, g_m = _knee_float(d_m + u, h_m, cap_m, K1, K2, law_n, e_n)
            f_l, g_l = _knee_float(d_l + u, h_l, cap_l, K1, K2, law_n, e_n)
            r = f_m + f_l - target
            if r > 0.0:
                hi = u
            else:
                lo = u
            slope = g_m + g_l
            nxt = u - r / slope if slope > 0.0 else 0.5 * (lo + hi)
            if not (lo <= nxt and nxt <= hi):
                nxt = 0.5 * (lo + hi)
            if abs(nxt - u) < 1e-13 or hi - lo < 1e-13:
                u = nxt
                break
            u = nxt
    else:
        u = 0.0
    f_m = _knee_float(d_m + u, h_m, cap_m, K1, K2, law_n, e_n)[0]
    f_l = _knee_float(d_l + u, h_l, cap_l, K1, K2, law_n, e_n)[0]
    torque = moment0[k] - (f_m * rM[k] - f_l * rL[k]) + k_lig * s
    return torque, f_m, f_l, u


_SCALAR: list = []


def _scalar_kernel():
    if not _SCALAR:
        with _JIT_LOCK:
            if not _SCALAR:
                import numba

                jit = numba.njit(cache=True, nogil=True)
                g = globals()
                for helper in ("_knee_float", "_knee_float_step"):  # callees before callers
                    g[helper] = jit(getattr(g[helper], "py_func", g[helper]))
                _SCALAR.append(jit(_scalar_loop))
    return _SCALAR[0]


def run_scalar(setup, d, *, t_max: float, rho: float, eps: float, theta: float, omega: float, dinv: float, knee) -> dict:
    """The histories of :func:`pipeline.control.simulate.simulate_aba` (no gravity) from the compiled loop.

    ``dinv``: Pinocchio's ABA of the frontal model for τ = 1 (1/s² per N·m); ``knee`` the plant's
    :class:`pipeline.control.knee.KneeGrid` (1-D) or None. The law's scalars are formed as
    :class:`pipeline.control.knee.KneeFloat` forms them.
    """
    gains = setup.gains
    n = setup.time.size
    out = {key: np.empty(n) for key in ("theta", "omega", "command", "torque", "robust", "knee_torque", "MCF", "LCF")}
    vec = lambda a: np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), (n,)))  # noqa: E731
    if knee is not None:
        K1, K2, law_n = float(knee.K1), float(knee.K2), float(knee.n)
        h_m, h_l = float(knee.h_medial), float(knee.h_lateral)
        kn = (vec(knee.theta_natural), vec(knee.delta_M), vec(knee.delta_L), vec(knee.r_MA), vec(knee.r_LA),
              vec(knee.F_total), vec(knee.moment0), K1, K2, law_n, h_m, h_l, K1 * h_m**law_n, K1 * h_l**law_n,
              bool(knee.conserve), float(knee.ligament_stiffness))
    else:
        z = np.zeros(n)
        kn = (z, z, z, z, z, z, z, 1.0, 1.0, 1.5, 0.0, 0.0, 0.0, 0.0, False, 0.0)
    ref = setup.ref
    _scalar_kernel()(
        float(theta), float(omega), vec(ref[0]), vec(ref[1]), vec(ref[2]), vec(setup.nonlinear), vec(setup.feedforward),
        vec(d), float(t_max), float(rho), float(eps), float(gains.inertia), float(gains.wn), float(gains.zeta),
        float(gains.lam), float(setup.dt), float(dinv), float(setup.hard_stop), knee is not None, *kn, *out.values(),
    )
    return out


def _settle_start(dm, dl, f, k1, k2, h_m, h_l, law_n):
    """The start of :func:`_newton_settle`: (u, lo, hi, exact, active); not active (u = 0) for f ≤ 0.

    The bracket's upper end ``hi`` = (lo + |dm − dl| + 2(h_m + h_l)) + (f/k2)^(1/n) + (f/k1)^(1/n)
    costs two powers; as long as ``exact`` is False ``hi`` holds only the first sum, a lower
    bound of it (rounding is monotone and the powers are ≥ 0), and the powers are taken only
    when a comparison or a bisection needs the exact value: the steps are those of
    :func:`_newton_settle`.
    """
    if not f > 0.0:
        return 0.0, 0.0, 0.0, True, False
    lo = -max(dm, dl)
    hi = lo + abs(dm - dl) + 2.0 * (h_m + h_l)
    u = max(0.0, lo)
    if u > hi:
        hi = _exact_hi(hi, f, k1, k2, law_n)
        return min(u, hi), lo, hi, True, True
    return u, lo, hi, False, True


def _exact_hi(partial, f, k1, k2, law_n):
    inv_n = 1.0 / law_n
    return partial + (f / k2) ** inv_n + (f / k1) ** inv_n


def _settle_iteration(u, lo, hi, exact, dm, dl, f, k1, k2, h_m, h_l, law_n, tol):
    """One iteration of :func:`_newton_settle`'s loop: (u, lo, hi, exact, active)."""
    f_m, g_m = _force_and_slope(dm + u, k1, k2, law_n, h_m)
    f_l, g_l = _force_and_slope(dl + u, k1, k2, law_n, h_l)
    r = f_m + f_l - f
    if r > 0:
        hi, exact = u, True
    else:
        lo = u
    slope = g_m + g_l
    step = u - r / slope if slope != 0.0 else math.nan
    if not exact and not (step < hi):  # the comparison with the bracket's exact end decides: take the powers
        hi, exact = _exact_hi(hi, f, k1, k2, law_n), True
    if (not (step > lo and step < hi)) or slope <= 0:
        if not exact:
            hi, exact = _exact_hi(hi, f, k1, k2, law_n), True
        new = 0.5 * (lo + hi)
    else:
        new = step
    return new, lo, hi, exact, not abs(new - u) < tol


def _three_torques(d_M, d_L, r_MA, r_LA, s0, s1, s2, k1, k2, f_total, moment0, law_n, h_m, h_l, k_lig, conserve, tol,
                   iterations):
    """τ_knee of :func:`_knee_torque_loop` at three separations of one knee sample, the three settlings
    iterated side by side (independent chains the processor overlaps; each the same steps as alone)."""
    dm0, dl0 = d_M - s0 * r_MA, d_L + s0 * r_LA
    dm1, dl1 = d_M - s1 * r_MA, d_L + s1 * r_LA
    dm2, dl2 = d_M - s2 * r_MA, d_L + s2 * r_LA
    u0 = u1 = u2 = 0.0
    if conserve:
        u0, lo0, hi0, x0, a0 = _settle_start(dm0, dl0, f_total, k1, k2, h_m, h_l, law_n)
        u1, lo1, hi1, x1, a1 = _settle_start(dm1, dl1, f_total, k1, k2, h_m, h_l, law_n)
        u2, lo2, hi2, x2, a2 = _settle_start(dm2, dl2, f_total, k1, k2, h_m, h_l, law_n)
        for _ in range(iterations):
            if not (a0 or a1 or a2):
                break
            if a0:
                u0, lo0, hi0, x0, a0 = _settle_iteration(u0, lo0, hi0, x0, dm0, dl0, f_total, k1, k2, h_m, h_l, law_n, tol)
            if a1:
                u1, lo1, hi1, x1, a1 = _settle_iteration(u1, lo1, hi1, x1, dm1, dl1, f_total, k1, k2, h_m, h_l, law_n, tol)
            if a2:
                u2, lo2, hi2, x2, a2 = _settle_iteration(u2, lo2, hi2, x2, dm2, dl2, f_total, k1, k2, h_m, h_l, law_n, tol)
    t0 = moment0 - (_force(dm0 + u0, k1, k2, law_n, h_m) * r_MA - _force(dl0 + u0, k1, k2, law_n, h_l) * r_LA) + k_lig * s0
    t1 = moment0 - (_force(dm1 + u1, k1, k2, law_n, h_m) * r_MA - _force(dl1 + u1, k1, k2, law_n, h_l) * r_LA) + k_lig * s1
    t2 = moment0 - (_force(dm2 + u2, k1, k2, law_n, h_m) * r_MA - _force(dl2 + u2, k1, k2, law_n, h_l) * r_LA) + k_lig * s2
    return t0, t1, t2


def _robust_bounds_loop(d_M, d_L, r_MA, r_LA, K1, K2, f_total, moment0, s3, base, law_n, h_m, h_l, k_lig, conserve, tol,
                        iterations):
    """max |τ_b(s) − base(s)| and max |τ_b(s ± e) − τ_b(s)| over the rows b and samples of a (B, n) knee."""
    model_bound, margin, finite = 0.0, 0.0, True
    for b in range(d_M.shape[0]):
        k1, k2 = K1[b], K2[b]
        for j in range(d_M.shape[1]):
            t0, t1, t2 = _three_torques(d_M[b, j], d_L[b, j], r_MA[b, j], r_LA[b, j], s3[0, j], s3[1, j], s3[2, j], k1, k2,
                                        f_total[b, j], moment0[b, j], law_n, h_m, h_l, k_lig, conserve, tol, iterations)
            finite = finite and math.isfinite(t0 - base[j]) and math.isfinite(t1 - t0) and math.isfinite(t2 - t0)
            model_bound = max(model_bound, abs(t0 - base[j]))
            margin = max(margin, abs(t1 - t0), abs(t2 - t0))
    return (model_bound, margin) if finite else (math.nan, math.nan)


_BOUNDS: list = []


def _bounds_kernel():
    if not _BOUNDS:
        _jit("_settle_loop")  # the shared helpers compiled and rebound first
        with _JIT_LOCK:
            if not _BOUNDS:
                import numba

                jit = numba.njit(cache=True, nogil=True)
                g = globals()
                for helper in ("_exact_hi", "_settle_start", "_settle_iteration", "_three_torques"):  # callees before callers
                    g[helper] = jit(getattr(g[helper], "py_func", g[helper]))
                _BOUNDS.append(jit(_robust_bounds_loop))
    return _BOUNDS[0]


def box_bounds(box, s3, base, f_total, moment0, tol: float = 1e-13, iterations: int = 60) -> tuple[float, float]:
    """(model-error bound, stiffness margin) of :func:`pipeline.control.knee.robust_bounds` over a (B, n) ``box``.

    ``s3`` (3, n): s_des, s_des + e, s_des − e; ``base`` (n,) the nominal τ_knee at s_des;
    ``f_total``, ``moment0`` (B, n) the box's unbraced F(δ_M) + F(δ_L) and moment (numpy's).
    Every τ is the one :func:`knee_torque` gives, element for element; the maxima are exact.
    """
    arr = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    B, n = np.shape(box.delta_M)
    per_row = lambda k: np.ascontiguousarray(np.broadcast_to(np.ravel(np.asarray(k, dtype=float)), (B,)))  # noqa: E731
    return _bounds_kernel()(
        arr(box.delta_M), arr(box.delta_L), arr(box.r_MA), arr(box.r_LA), per_row(box.K1), per_row(box.K2),
        arr(f_total), arr(moment0), arr(s3), arr(base), float(box.n), float(box.h_medial), float(box.h_lateral),
        float(box.ligament_stiffness), bool(box.conserve), float(tol), int(iterations))
