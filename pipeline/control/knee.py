"""The knee the brace turns: the compartment contact moment that opposes the frontal rotation.

The brace rotates the femur on the tibia in the frontal plane. With θ the adduction angle and
θ_n(t) the natural (unbraced) one, the separation s = θ_n − θ (rad, toward abduction) opens the
medial compartment and closes the lateral one (:mod:`pipeline.load_shift`, the unloading
stage's physics):

    δ_M' = δ_M − s r_MA + u,   δ_L' = δ_L + s r_LA + u,
    MCF' = F(δ_M'),  LCF' = F(δ_L')       (two-layer law, paper Eq. 2, quasi-static)

with the axial settling u that keeps MCF' + LCF' = F_axial (``total_load = "conserved"``, the
default) or u = 0 (``"law"``). The contact moment about the knee point, M_c = MCF' r_MA −
LCF' r_LA, falls as s grows; the knee pushes back on the frontal DOF with

    τ_knee(θ, t) = M_c(0, t) − M_c(s, t) + k_lig s        (N·m, + in adduction)

so that τ_knee = 0 in the unbraced posture and holding a correction s takes a brace torque
−τ_knee (the unloading stage's "abduction torque" when k_lig = 0). ``k_lig`` is the frontal
(varus–valgus) restoring stiffness of the collateral ligaments and capsule, a linear spring
about the natural angle ([control] ligament_stiffness_nm_per_deg, 0 = off).

The state of the unbraced knee per frame (δ_M, δ_L, r_MA, r_LA, F_axial, M_add) comes from the
contact stage and is put on the gait cycle (:func:`knee_cycle`), then on the simulation grid
(:func:`knee_grid`, linear in time). Per simulation step the settling u is found by Newton's
method on MCF' + LCF' = F_axial inside the bracket u ∈ [−s r_LA, s r_MA] (for s > 0; the
rotation cannot settle the femur further than it moved either condyle): to convergence on
the scalar (Pinocchio) path, one warm-started iteration per step on the vectorised path
(quadratic convergence from the previous step's u; tests compare both with the unloading
stage's own bisection).

Uncertainty (:func:`perturbed_cycle`, :func:`model_error_bound`): the contact stiffnesses K1,
K2 (factors of [control.uncertainty]), the arms (± arm_m each) and the axial load (± a
fraction) change the plant; the controller keeps the nominal model, and its robust term
must cover the difference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from pipeline.contact import distribute, elastic_force, penetration_from_force
from pipeline.errors import UnloaderError
from pipeline.params import quantity


@dataclass
class KneeCycle:
    """The unbraced knee over one gait cycle (end point repeated): contact state and law parameters (SI)."""

    time: np.ndarray = quantity("s", "cycle time (trial clock), first and last sample one period apart")
    theta_natural: np.ndarray = quantity("rad", "natural (unbraced) adduction angle θ_n")
    delta_M: np.ndarray = quantity("m", "medial penetration, unbraced")
    delta_L: np.ndarray = quantity("m", "lateral penetration, unbraced")
    r_MA: np.ndarray = quantity("m", "medial arm")
    r_LA: np.ndarray = quantity("m", "lateral arm")
    F_axial: np.ndarray = quantity("N", "compressive tibiofemoral force")
    M_add: np.ndarray = quantity("N·m", "frontal moment (+ loads medial)")
    K1: float = quantity("N/m^1.5", "cartilage stiffness")
    K2: float = quantity("N/m^1.5", "bone stiffness")
    n: float = quantity("", "force-law exponent")
    h_medial: float = quantity("m", "medial critical depth h_s1")
    h_lateral: float = quantity("m", "lateral cartilage layer")
    conserve: bool = quantity("", "total load conserved by axial settling (else the paper's literal law)")
    ligament_stiffness: float = quantity("N·m/rad", "collateral-ligament restoring stiffness k_lig")


def knee_cycle(contact, cycle_time, theta_natural, *, taper_s: float, total_load: str = "conserved",
               ligament_stiffness: float = 0.0) -> KneeCycle:
    """The contact stage's per-frame knee state on the gait cycle ``cycle_time`` (s; 0 where not covered).

    ``theta_natural`` (rad) on ``cycle_time``: the natural adduction angle the brace corrects from.
    Outside the trial's window the loads taper to zero (no contact, no contact moment).

    Example
    -------
    >>> from pipeline.contact import contact_stage
    >>> c = contact_stage([0.0, 1.0], [2000.0, 2000.0], [10.0, 10.0])
    >>> kc = knee_cycle(c, np.linspace(0.0, 1.0, 5), np.zeros(5), taper_s=0.0)
    >>> round(float(kc.F_axial[2]), 1), kc.conserve
    (2000.0, True)
    """
    from pipeline.control_cycle import on_cycle

    if total_load not in ("conserved", "law"):
        raise UnloaderError(f"total_load must be 'conserved' or 'law', not {total_load!r}")
    cfg = contact.config
    put = lambda values: on_cycle(cycle_time, contact.time, values, taper_s)  # noqa: E731
    arms = lambda values: np.interp(cycle_time, contact.time, values)  # noqa: E731  (never zero)
    return KneeCycle(
        time=np.asarray(cycle_time, dtype=float), theta_natural=np.asarray(theta_natural, dtype=float),
        delta_M=put(contact.delta_M), delta_L=put(contact.delta_L), r_MA=arms(contact.r_MA), r_LA=arms(contact.r_LA),
        # the load the condyles carry: F_axial plus any soft-tissue tension at lift-off (as the unloading stage)
        F_axial=put(contact.MCF + contact.LCF), M_add=put(contact.M_add), K1=float(cfg.K1), K2=float(cfg.K2), n=float(cfg.n),
        h_medial=float(cfg.h_s1), h_lateral=float(cfg.h_lateral), conserve=total_load == "conserved",
        ligament_stiffness=float(ligament_stiffness),
    )


def _law(K1, K2, n):
    return SimpleNamespace(K1=K1, K2=K2, n=n)


def settle_newton(d_m, d_l, total, law, h_m, h_l, tol: float = 1e-13, iterations: int = 60) -> np.ndarray:
    """Axial settling u (m) with F(d_m + u) + F(d_l + u) = total, vectorised safeguarded Newton.

    The same root as :func:`pipeline.load_shift.settle` (the unloading stage's bisection, 80
    halvings), found in a few Newton steps kept inside a shrinking bracket; 0 where total ≤ 0.
    Each element stops on its own once its step is below ``tol`` (only the unconverged ones
    are iterated, so the result of an element does not depend on the others in the batch);
    elements with total ≤ 0 are not iterated at all (their answer is 0).
    """
    d_m, d_l, total = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (d_m, d_l, total)))
    shape = d_m.shape
    F = np.maximum(total, 0.0).ravel()
    d_m, d_l = d_m.ravel(), d_l.ravel()
    K1, K2 = (np.broadcast_to(np.asarray(k, dtype=float), shape).ravel() for k in (law.K1, law.K2))
    h_m = np.broadcast_to(np.asarray(h_m, dtype=float), shape).ravel()
    h_l = np.broadcast_to(np.asarray(h_l, dtype=float), shape).ravel()
    from pipeline.control import compiled

    if compiled.available():  # the same iteration per element, compiled
        return compiled.settle(d_m, d_l, F, K1, K2, h_m, h_l, law.n, tol, iterations).reshape(shape)
    out = np.zeros(F.size)
    idx = np.flatnonzero(F > 0)
    dm, dl, f, k1, k2, hm, hl = (a[idx] for a in (d_m, d_l, F, K1, K2, h_m, h_l))
    lo = -np.maximum(dm, dl)
    hi = lo + np.abs(dm - dl) + 2.0 * (hm + hl) + (f / k2) ** (1.0 / law.n) + (f / k1) ** (1.0 / law.n)
    u = np.minimum(np.maximum(np.zeros_like(f), lo), hi)
    for _ in range(iterations):
        f_m, g_m = _force_slope(dm + u, k1, k2, law.n, hm)
        f_l, g_l = _force_slope(dl + u, k1, k2, law.n, hl)
        r = f_m + f_l - f
        above = r > 0
        hi = np.where(above, u, hi)
        lo = np.where(above, lo, u)
        slope = g_m + g_l
        with np.errstate(divide="ignore", invalid="ignore"):
            step = u - r / slope
        bad = ~((step > lo) & (step < hi)) | (slope <= 0)
        new = np.where(bad, 0.5 * (lo + hi), step)
        done = np.abs(new - u) < tol
        u = new
        if done.any():
            out[idx[done]] = u[done]
            keep = ~done
            idx, u, lo, hi, dm, dl, f, k1, k2, hm, hl = (a[keep] for a in (idx, u, lo, hi, dm, dl, f, k1, k2, hm, hl))
            if idx.size == 0:
                break
    out[idx] = u
    return out.reshape(shape)


def knee_torque(kc, s) -> dict[str, np.ndarray]:
    """Exact τ_knee (N·m), MCF', LCF' (N), u (m) at separation ``s`` (rad) on every sample of ``kc``.

    ``kc`` is a :class:`KneeCycle` or a :class:`KneeGrid`; ``s`` broadcasts against its arrays.
    The settling solves the unloading stage's equation (:func:`settle_newton`).
    """
    from pipeline.control import compiled

    s = np.asarray(s, dtype=float)
    if compiled.available() and np.ndim(kc.h_medial) == 0 and np.ndim(kc.h_lateral) == 0:  # the same steps, compiled
        return compiled.knee_torque(kc, s, *_unbraced(kc))
    law = _law(np.asarray(kc.K1), np.asarray(kc.K2), kc.n)
    f_m0 = elastic_force(kc.delta_M, law, kc.h_medial)
    f_l0 = elastic_force(kc.delta_L, law, kc.h_lateral)
    d_m = kc.delta_M - s * kc.r_MA
    d_l = kc.delta_L + s * kc.r_LA
    if kc.conserve:
        total = np.broadcast_to(f_m0 + f_l0, d_m.shape)
        u = settle_newton(d_m, d_l, total, law, kc.h_medial, kc.h_lateral)
    else:
        u = np.zeros_like(d_m)
    mcf = elastic_force(d_m + u, law, kc.h_medial)
    lcf = elastic_force(d_l + u, law, kc.h_lateral)
    moment0 = f_m0 * kc.r_MA - f_l0 * kc.r_LA
    torque = moment0 - (mcf * kc.r_MA - lcf * kc.r_LA) + np.asarray(kc.ligament_stiffness) * s
    return {"torque": torque, "MCF": mcf, "LCF": lcf, "settling": u}


# --------------------------------------------------------------------------- uncertainty


@dataclass(frozen=True)
class Perturbation:
    """Per-sample changes of the knee (arrays of one length B): factors on K1, K2 and F_axial, arm offsets (m)."""

    k1_factor: np.ndarray
    k2_factor: np.ndarray
    load_factor: np.ndarray
    d_r_MA: np.ndarray
    d_r_LA: np.ndarray

    @property
    def size(self) -> int:
        return int(np.size(self.k1_factor))


def corners_and_samples(unc, n_random: int, seed: int = 0) -> Perturbation:
    """The 32 corners of the uncertainty box and ``n_random`` uniform points inside it (K factors log-uniform)."""
    lo = np.array([unc.k1_factor_low, unc.k2_factor_low, 1 - unc.axial_load_fraction, -unc.arm_m, -unc.arm_m])
    hi = np.array([unc.k1_factor_high, unc.k2_factor_high, 1 + unc.axial_load_fraction, unc.arm_m, unc.arm_m])
    bits = (np.arange(32)[:, None] >> np.arange(5)) & 1
    corners = np.where(bits == 1, hi, lo)
    inside = sample_box(unc, n_random, seed)
    stack = lambda a, b: np.concatenate([a, b])  # noqa: E731
    return Perturbation(stack(corners[:, 0], inside.k1_factor), stack(corners[:, 1], inside.k2_factor),
                        stack(corners[:, 2], inside.load_factor), stack(corners[:, 3], inside.d_r_MA),
                        stack(corners[:, 4], inside.d_r_LA))


def sample_box(unc, n: int, seed: int) -> Perturbation:
    """``n`` points of the uncertainty box: K1, K2 factors log-uniform, load factor and arm offsets uniform."""
    rng = np.random.default_rng(seed)
    log_uniform = lambda a, b: np.exp(rng.uniform(math.log(a), math.log(b), n))  # noqa: E731
    return Perturbation(
        k1_factor=log_uniform(unc.k1_factor_low, unc.k1_factor_high),
        k2_factor=log_uniform(unc.k2_factor_low, unc.k2_factor_high),
        load_factor=rng.uniform(1 - unc.axial_load_fraction, 1 + unc.axial_load_fraction, n),
        d_r_MA=rng.uniform(-unc.arm_m, unc.arm_m, n),
        d_r_LA=rng.uniform(-unc.arm_m, unc.arm_m, n),
    )


def perturbed_cycle(kc: KneeCycle, p: Perturbation) -> KneeCycle:
    """The knee of each perturbation as one :class:`KneeCycle` of (B, n_cycle) arrays.

    The axial load scales, the arms shift, the frontal moment M_add stays (it is the limb's);
    the compartment forces follow by force and moment balance (:func:`pipeline.contact.distribute`)
    and the depths by inverting the perturbed law.
    """
    col = lambda a: np.asarray(a, dtype=float)[:, None]  # noqa: E731
    r_m = kc.r_MA[None, :] + col(p.d_r_MA)
    r_l = kc.r_LA[None, :] + col(p.d_r_LA)
    if np.any(r_m <= 0) or np.any(r_l <= 0):
        raise UnloaderError("an arm perturbation makes a contact arm non-positive: reduce [control.uncertainty] arm_m")
    F = kc.F_axial[None, :] * col(p.load_factor)
    mcf, lcf = distribute(F, np.broadcast_to(kc.M_add, F.shape), r_m, r_l)
    law = _law(kc.K1 * col(p.k1_factor), kc.K2 * col(p.k2_factor), kc.n)
    return KneeCycle(
        time=kc.time, theta_natural=kc.theta_natural,
        delta_M=penetration_from_force(mcf, law, kc.h_medial), delta_L=penetration_from_force(lcf, law, kc.h_lateral),
        r_MA=r_m, r_LA=r_l, F_axial=F, M_add=np.broadcast_to(kc.M_add, F.shape).copy(),
        K1=law.K1, K2=law.K2, n=kc.n, h_medial=kc.h_medial, h_lateral=kc.h_lateral, conserve=kc.conserve,
        ligament_stiffness=kc.ligament_stiffness,
    )


def model_error_bound(kc: KneeCycle, s_des, unc, n_random: int = 256, *, box: KneeCycle | None = None) -> float:
    """max over the cycle and the uncertainty box of |τ_true(s_des) − τ_nominal(s_des)| (N·m).

    Evaluated exactly on the 32 corners of the box and ``n_random`` points inside it, at the
    desired separation ``s_des`` (rad, on ``kc.time``): what the nominal feedforward can get
    wrong, which the robust term has to cover.
    """
    nominal = knee_torque(kc, s_des)["torque"]
    box = perturbed_cycle(kc, corners_and_samples(unc, n_random)) if box is None else box  # ``box``: that, precomputed
    true = knee_torque(box, s_des)["torque"]
    return float(np.max(np.abs(true - nominal[None, :])))


def tracking_margin(kc: KneeCycle, s_des, error_rad: float) -> float:
    """max over the cycle of |τ_knee(s_des ± e) − τ_knee(s_des)| (N·m) for the accepted tracking error e.

    A controller within its tracking acceptance may deliver this much less than the contact
    moment change of the correction: the margin of the required-torque check.
    """
    s_des = np.asarray(s_des, dtype=float)
    shape = (3,) + (1,) * max(np.ndim(kc.delta_M) - s_des.ndim, 0) + s_des.shape
    s_all = np.stack([s_des, s_des + error_rad, s_des - error_rad]).reshape(shape)  # one evaluation, three separations
    base, plus, minus = knee_torque(kc, s_all)["torque"]
    return float(max(np.max(np.abs(plus - base)), np.max(np.abs(minus - base))))


def robust_bounds(kc: KneeCycle, box: KneeCycle, s_des, error_rad: float) -> tuple[float, float, float]:
    """(tracking_margin(kc), model_error_bound over ``box``, tracking_margin(box)) at ``s_des`` (N·m).

    The same numbers as :func:`tracking_margin` and :func:`model_error_bound` (``box`` the
    perturbed knee of the latter), from one evaluation of the nominal and one of the perturbed
    knee at the three separations s_des, s_des ± e (each separation's τ is shared by both bounds).
    """
    from pipeline.control import compiled

    s_des = np.asarray(s_des, dtype=float)
    if not (compiled.available() and s_des.ndim == 1 and np.ndim(box.delta_M) == 2 and np.ndim(box.h_medial) == 0
            and np.ndim(box.h_lateral) == 0):
        return robust_bounds_arrays(kc, box, s_des, error_rad)
    # the same τ per element as knee_torque, compiled, without the (3, B, n) arrays
    s3 = np.stack([s_des, s_des + error_rad, s_des - error_rad])
    base, plus, minus = knee_torque(kc, s3)["torque"]
    margin = float(max(np.max(np.abs(plus - base)), np.max(np.abs(minus - base))))
    model_bound, box_margin = compiled.box_bounds(box, s3, base, *_unbraced(box))
    return margin, float(model_bound), float(box_margin)


def robust_bounds_arrays(kc: KneeCycle, box: KneeCycle, s_des, error_rad: float) -> tuple[float, float, float]:
    """:func:`robust_bounds` from :func:`knee_torque` on the whole (3, B, n) box (the reference path)."""
    s_des = np.asarray(s_des, dtype=float)
    s3 = np.stack([s_des, s_des + error_rad, s_des - error_rad])
    base, plus, minus = knee_torque(kc, s3)["torque"]
    margin = float(max(np.max(np.abs(plus - base)), np.max(np.abs(minus - base))))
    shape = (3,) + (1,) * max(np.ndim(box.delta_M) - s_des.ndim, 0) + s_des.shape
    box_base, box_plus, box_minus = knee_torque(box, s3.reshape(shape))["torque"]
    model_bound = float(np.max(np.abs(box_base - base[None, :])))
    box_margin = float(max(np.max(np.abs(box_plus - box_base)), np.max(np.abs(box_minus - box_base))))
    return margin, model_bound, box_margin


_UNBRACED: list = []  # (knee, F(δ_M) + F(δ_L), F(δ_M) r_MA − F(δ_L) r_LA), the newest first


def _unbraced(kc) -> tuple[np.ndarray, np.ndarray]:
    """The unbraced compartment load and moment of a :class:`KneeCycle` or :class:`KneeGrid` as
    :func:`knee_torque` forms them. The last few knees' are kept: a trial's nominal knee, its grid and
    its uncertainty box are the same for every correction."""
    for knee, total, moment in list(_UNBRACED):
        if knee is kc:
            return total, moment
    law = _law(np.asarray(kc.K1), np.asarray(kc.K2), kc.n)
    f_m0 = elastic_force(kc.delta_M, law, kc.h_medial)
    f_l0 = elastic_force(kc.delta_L, law, kc.h_lateral)
    total, moment = f_m0 + f_l0, f_m0 * kc.r_MA - f_l0 * kc.r_LA
    _UNBRACED.insert(0, (kc, total, moment))
    del _UNBRACED[4:]
    return total, moment


# --------------------------------------------------------------------------- simulation grid


@dataclass
class KneeGrid:
    """The knee on the simulation grid, time-major: arrays (n,) or (n, B); law parameters scalars or (B,)."""

    theta_natural: np.ndarray
    delta_M: np.ndarray
    delta_L: np.ndarray
    r_MA: np.ndarray
    r_LA: np.ndarray
    F_total: np.ndarray  # F(δ_M) + F(δ_L): the load the compartments carry unbraced
    moment0: np.ndarray  # F(δ_M) r_MA − F(δ_L) r_LA
    K1: float | np.ndarray
    K2: float | np.ndarray
    n: float
    h_medial: float
    h_lateral: float
    conserve: bool
    ligament_stiffness: float
    depth: np.ndarray | None = None  # (n, 2, B or 1): [δ_M, δ_L] stacked for the vectorised step
    arm_sign: np.ndarray | None = None  # (n, 2, B or 1): [−r_MA, +r_LA]: x = depth + s·arm_sign + u
    layer: np.ndarray | None = None  # (2, 1): [h_medial, h_lateral]

    def __post_init__(self):
        column = (lambda a: a[:, None]) if self.delta_M.ndim == 1 else (lambda a: a)  # noqa: E731
        self.depth = np.ascontiguousarray(np.stack([column(self.delta_M), column(self.delta_L)], axis=1))
        self.arm_sign = np.ascontiguousarray(np.stack([-column(self.r_MA), column(self.r_LA)], axis=1))
        self.layer = np.array([[self.h_medial], [self.h_lateral]])

    @property
    def batch(self) -> int | None:
        return self.delta_M.shape[1] if self.delta_M.ndim == 2 else None


def knee_grid(kc: KneeCycle, grid_time) -> KneeGrid:
    """``kc`` on the absolute times ``grid_time`` (s), repeated periodically, linear in time.

    Example
    -------
    >>> from pipeline.contact import contact_stage
    >>> c = contact_stage([0.0, 1.0], [2000.0, 2000.0], [10.0, 10.0])
    >>> kg = knee_grid(knee_cycle(c, np.linspace(0.0, 1.0, 5), np.zeros(5), taper_s=0.0), np.arange(4) * 0.25)
    >>> bool(np.allclose(kg.F_total, 2000.0)), round(float(kg.moment0[0]), 6)
    (True, 10.0)
    """
    t_c = kc.time - kc.time[0]
    period = float(t_c[-1])
    phase = np.mod(np.asarray(grid_time, dtype=float) - kc.time[0], period)
    pos = np.interp(phase, t_c, np.arange(t_c.size, dtype=float))
    i0 = np.minimum(pos.astype(int), t_c.size - 2)
    w = pos - i0

    def put(values):
        values = np.asarray(values, dtype=float)
        out = values[..., i0] * (1 - w) + values[..., i0 + 1] * w
        return np.ascontiguousarray(out.T) if out.ndim == 2 else out

    d_m, d_l, r_m, r_l = put(kc.delta_M), put(kc.delta_L), put(kc.r_MA), put(kc.r_LA)
    per_row = d_m.ndim == 2
    K1 = np.ravel(kc.K1) if per_row else float(kc.K1)
    K2 = np.ravel(kc.K2) if per_row else float(kc.K2)
    law = _law(K1, K2, kc.n)
    f_m = elastic_force(d_m, law, kc.h_medial)
    f_l = elastic_force(d_l, law, kc.h_lateral)
    return KneeGrid(
        theta_natural=np.interp(phase, t_c, kc.theta_natural), delta_M=d_m, delta_L=d_l, r_MA=r_m, r_LA=r_l,
        F_total=f_m + f_l, moment0=f_m * r_m - f_l * r_l, K1=K1, K2=K2,
        n=kc.n, h_medial=kc.h_medial, h_lateral=kc.h_lateral, conserve=kc.conserve,
        ligament_stiffness=kc.ligament_stiffness,
    )


# --------------------------------------------------------------------------- per-step evaluation


def _force_slope(x, K1, K2, n, h):
    """F(x) and dF/dx of the two-layer law, arrays (h broadcasts against x)."""
    c = np.minimum(np.maximum(x, 0.0), h)  # np.clip costs several µs more per call
    b = np.maximum(x - h, 0.0)
    if n == 1.5:
        sc, sb = np.sqrt(c), np.sqrt(b)
        return K1 * c * sc + K2 * b * sb, 1.5 * (K1 * sc + K2 * sb)
    return K1 * c**n + K2 * b**n, n * (K1 * c ** (n - 1) + K2 * b ** (n - 1))


def knee_step_batch(kg: KneeGrid, k: int, theta, u):
    """τ_knee (N·m), MCF', LCF' (N) and the new settling u (m) at step ``k`` for states ``theta`` (B,).

    Both compartments as one (2, B) array. One Newton iteration from the previous step's ``u``,
    clipped to the bracket; the forces are linearised about it (second-order error in the
    step, total load exact when unclipped).
    """
    s = kg.theta_natural[k] - theta
    shift = s * kg.arm_sign[k]  # (2, B): [−s r_MA, +s r_LA]
    x = kg.depth[k] + shift + u
    force, slope = _force_slope(x, kg.K1, kg.K2, kg.n, kg.layer)
    if kg.conserve:
        du = (kg.F_total[k] - force[0] - force[1]) / np.maximum(slope[0] + slope[1], 1e-3)
        new_u = np.minimum(np.maximum(u + du, -np.maximum(shift[0], shift[1])), -np.minimum(shift[0], shift[1]))
        force = np.maximum(force + slope * (new_u - u), 0.0)
        u = new_u
    moment = force * kg.arm_sign[k]
    torque = kg.moment0[k] + moment[0] + moment[1] + kg.ligament_stiffness * s
    return torque, force[0], force[1], u


class KneeFloat:
    """The knee of a :class:`KneeGrid` (1-D) as Python lists, for the scalar (Pinocchio) path."""

    def __init__(self, kg: KneeGrid):
        if kg.batch is not None:
            raise UnloaderError("the scalar path simulates one knee, not a batch")
        self.theta_natural = kg.theta_natural.tolist()
        self.delta_M, self.delta_L = kg.delta_M.tolist(), kg.delta_L.tolist()
        self.r_MA, self.r_LA = kg.r_MA.tolist(), kg.r_LA.tolist()
        self.F_total, self.moment0 = kg.F_total.tolist(), kg.moment0.tolist()
        self.K1, self.K2, self.n = float(kg.K1), float(kg.K2), float(kg.n)
        self.h_m, self.h_l = float(kg.h_medial), float(kg.h_lateral)
        self.cap_m = self.K1 * self.h_m**self.n
        self.cap_l = self.K1 * self.h_l**self.n
        self.conserve, self.k_lig = kg.conserve, float(kg.ligament_stiffness)

    def _f(self, x: float, h: float, cap: float) -> tuple[float, float]:
        if x <= 0.0:
            return 0.0, 0.0
        n = self.n
        if x <= h:
            p = x ** (n - 1.0)
            return self.K1 * p * x, n * self.K1 * p
        b = x - h
        p = b ** (n - 1.0)
        return cap + self.K2 * p * b, n * self.K2 * p

    def step(self, k: int, theta: float, u: float) -> tuple[float, float, float, float]:
        """τ_knee, MCF', LCF', u at step ``k`` (Newton to 1e-12 m inside the bracket, bisection fallback)."""
        s = self.theta_natural[k] - theta
        open_m, close_l = s * self.r_MA[k], s * self.r_LA[k]
        d_m, d_l = self.delta_M[k] - open_m, self.delta_L[k] + close_l
        if self.conserve:
            lo, hi = (-close_l, open_m) if -close_l < open_m else (open_m, -close_l)
            u = min(max(u, lo), hi)
            target = self.F_total[k]
            h_m, h_l, cap_m, cap_l = self.h_m, self.h_l, self.cap_m, self.cap_l
            for _ in range(60):
                f_m, g_m = self._f(d_m + u, h_m, cap_m)
                f_l, g_l = self._f(d_l + u, h_l, cap_l)
                r = f_m + f_l - target
                if r > 0.0:
                    hi = u
                else:
                    lo = u
                slope = g_m + g_l
                nxt = u - r / slope if slope > 0.0 else 0.5 * (lo + hi)
                if not lo <= nxt <= hi:
                    nxt = 0.5 * (lo + hi)
                if abs(nxt - u) < 1e-13 or hi - lo < 1e-13:
                    u = nxt
                    break
                u = nxt
        else:
            u = 0.0
        f_m = self._f(d_m + u, self.h_m, self.cap_m)[0]
        f_l = self._f(d_l + u, self.h_l, self.cap_l)[0]
        torque = self.moment0[k] - (f_m * self.r_MA[k] - f_l * self.r_LA[k]) + self.k_lig * s
        return torque, f_m, f_l, u
