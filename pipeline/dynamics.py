"""Dynamics stage: inverse dynamics of a gait trial with Pinocchio's RNEA, like OpenSim's ID tool.

For every kinematic frame the generalized forces solve

    τ = M(q) q̈ + C(q, q̇) q̇ − G(q) − Σ_b J_b(q)ᵀ f_b

with f_b the ground reaction wrenches (force, centre of pressure, free torque, in ground)
applied to the bodies the ExternalLoads file names. Muscles are absent, as in OpenSim's
InverseDynamicsTool with ``forces_to_exclude = Muscles``. Coordinates are processed by
:mod:`pipeline.filtering` (OpenSim's padding, Butterworth and quintic spline by default);
GRF are interpolated in time with natural cubic splines (OpenSim ExternalForce:
``GCVSpline(3, …)``, zero error variance) and not filtered.

Conventions (right knee, OpenSim axes: X anterior, Y superior, Z to the right):

- ``f_knee``, ``n_knee``: the intersegmental force and moment the femur applies to the tibia
  (RNEA's transmitted joint wrench), moment about the tibia frame origin, expressed in the
  tibia frame (``*_tibia``) or in ground (``*_ground``, same point, axes of ground).
- ``f_hip``, ``n_hip``: the same for the pelvis acting on the femur, about the femur origin.
- the *external* knee moment is −n_knee (the load of GRF, gravity and inertia that the knee
  resists), taken about the model's knee reference point on the knee frame axes ζ
  (antero-posterior, = tibia x for both shipped models) and ξ (medio-lateral, = tibia z),
  or about the tibia origin on the tibia axes when the model has no knee frame.
  ``kam`` = external adduction moment = −n·ζ for the right knee (+n·ζ for the left): positive
  when the load rotates the shank toward the midline (varus), i.e. loads the medial
  compartment. ``kfm`` = external flexion moment = n·ξ (knee flexion is a negative knee
  angle, a rotation about −ξ; an internal extensor moment balances it).
- ``*_per_kg`` divide by the subject mass (N·m/kg).
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dpttrf, dpttrs

from pipeline import dynamics_kernels as kernels
from pipeline.errors import UnloaderError
from pipeline.filtering import FilterConfig, Kinematics, process_coordinates
from pipeline.model.simbody_term import simbody_extra_accelerations
from pipeline.params import param, quantity


@dataclass(frozen=True)
class DynamicsConfig:
    """Settings of the dynamics stage.

    Example
    -------
    >>> DynamicsConfig().filter.cutoff_hz
    6.0
    """

    filter: FilterConfig = dataclasses.field(default_factory=FilterConfig)
    start_time: float = param(float("-inf"), "s", "first time analysed (clipped to the data)", "ID setup time_range")
    end_time: float = param(float("inf"), "s", "last time analysed (clipped to the data)", "ID setup time_range")
    knee_body: str = param("", "", "the knee's child body (distal segment); '' = the model's knee (tibia)",
                           "model sidecar knee")
    hip_body: str = param("", "", "the hip's child body; '' = femur_<side of the knee>, else the knee's parent body", "Gait2354 hip_r")
    rotation_accelerations: str = param(
        "opensim", "", "a one-coordinate CustomJoint whose three rotations move with its coordinate (a walker knee): "
        "'opensim' adds Simbody's extra angular acceleration ω₃ × ω₂, as OpenSim's ID and JointReaction compute "
        "it; 'derivative' takes the exact time derivative of the kinematics (0.7–1.7 % of peak apart on the "
        "walker-knee models)", "pipeline/model/simbody_term.py; tests/dynamics/test_walker_knee.py",
    )

    def __post_init__(self):
        if self.rotation_accelerations not in ("opensim", "derivative"):
            raise UnloaderError("dynamics.rotation_accelerations must be 'opensim' or 'derivative', not "
                                f"{self.rotation_accelerations!r}")


@dataclass
class DynamicsResult:
    """Outputs of the dynamics stage (SI: s, rad, m, N, N·m; moments per kg in N·m/kg).

    Sign conventions are the module's: knee/hip loads act on the distal body (tibia, femur)
    from the proximal one; ``kam``/``kfm`` are external moments about the knee reference
    point. ``settings`` records the filter (method, cutoff, order, padding), the window and
    the bodies used.
    """

    time: np.ndarray = quantity("s", "time stamps of the processed coordinates")
    coordinate_names: list[str] = quantity("", "OpenSim coordinates, the columns of q, qd, qdd")
    q: np.ndarray = quantity("rad or m", "coordinates (N, C): rad for rotational, m for translational")
    qd: np.ndarray = quantity("rad/s or m/s", "coordinate speeds (N, C)")
    qdd: np.ndarray = quantity("rad/s^2 or m/s^2", "coordinate accelerations (N, C)")
    generalized_forces: np.ndarray = quantity("N·m or N", "generalized forces (N, C), columns force_names")
    force_names: list[str] = quantity("", "OpenSim ID column names: knee_angle_r_moment, pelvis_tx_force, ...")
    f_knee_tibia: np.ndarray = quantity("N", "knee force on the tibia from the femur (N, 3)", frame="tibia")
    n_knee_tibia: np.ndarray = quantity("N·m", "knee moment on the tibia, about its origin (N, 3)", frame="tibia")
    f_knee_ground: np.ndarray = quantity("N", "knee force on the tibia from the femur (N, 3)", frame="ground")
    n_knee_ground: np.ndarray = quantity("N·m", "knee moment about the tibia origin (N, 3)", frame="ground")
    f_hip_femur: np.ndarray = quantity("N", "hip force on the femur from the pelvis (N, 3)", frame="femur")
    n_hip_femur: np.ndarray = quantity("N·m", "hip moment about the femur origin (N, 3)", frame="femur")
    f_hip_ground: np.ndarray = quantity("N", "hip force on the femur from the pelvis (N, 3)", frame="ground")
    n_hip_ground: np.ndarray = quantity("N·m", "hip moment about the femur origin (N, 3)", frame="ground")
    kam: np.ndarray = quantity("N·m", "external knee adduction moment (+ loads the medial side)", frame="knee")
    kfm: np.ndarray = quantity("N·m", "external knee flexion moment (+ = internal extensor moment)", frame="knee")
    kam_per_kg: np.ndarray = quantity("N·m/kg", "external knee adduction moment per body mass", frame="knee")
    kfm_per_kg: np.ndarray = quantity("N·m/kg", "external knee flexion moment per body mass", frame="knee")
    subject_mass: float = quantity("kg", "subject mass")
    settings: dict = field(default_factory=dict)
    f_knee_axial: np.ndarray | None = quantity(
        "N", "intersegmental axial force, −f_knee along the knee's axial direction (+ compresses): the tibia's y in "
        "OpenSim's models (pipeline.model.knee.axial_axis_in_tibia)", frame="knee",
        default=None)


    def force(self, name: str) -> np.ndarray:
        """One generalized force column by its OpenSim name, e.g. ``knee_angle_r_moment``."""
        return self.generalized_forces[:, self.force_names.index(name)]



def knee_axial_force(dynamics) -> np.ndarray:
    """The intersegmental axial force (N, + compresses) of a dynamics result: its ``f_knee_axial``, or −f_knee
    along the tibia's y for a result without it (written before it was stored; the axial direction of OpenSim's models)."""
    axial = getattr(dynamics, "f_knee_axial", None)
    return np.asarray(axial, dtype=float) if axial is not None else -np.asarray(dynamics.f_knee_tibia)[:, 1]

# --------------------------------------------------------------------------- external loads


@dataclass
class GroundWrench:
    """A ground reaction wrench at the kinematic frames, about the ground origin, in ground.

    ``wrench`` (N, 6) = [F (N), r_cop × F + T_free (N·m)]; ``joint`` the Pinocchio joint
    carrying the loaded body; ``body`` the OpenSim body name.
    """

    body: str
    joint: int
    wrench: np.ndarray


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (broadcasting); np.cross without its overhead on small arrays."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def wrench_about_origin(force: np.ndarray, point: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """[F, r × F + T] (N, 6): a force F applied at r plus a free torque T, moved to the origin.

    Example
    -------
    >>> w = wrench_about_origin(np.array([[0, 10.0, 0]]), np.array([[0.5, 0, 0]]), np.zeros((1, 3)))
    >>> w[0].tolist()
    [0.0, 10.0, 0.0, 0.0, 0.0, 5.0]
    """
    force, point, torque = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (force, point, torque))
    return np.hstack([force, cross(point, force) + torque])


def natural_cubic(time: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Values at ``at`` of the natural cubic interpolating spline (OpenSim GCVSpline(3), var 0).

    ``values`` (M, C) at ``time`` (M,). Natural ends: s″ = 0 at the first and last sample.
    The second derivatives m solve the tridiagonal system
    h₋ m₋ + 2 (h₋ + h₊) m + h₊ m₊ = 6 (Δy₊/h₊ − Δy₋/h₋); between samples
    s = m_k (t_k+1 − x)³/6h + m_k+1 (x − t_k)³/6h + (y_k/h − m_k h/6)(t_k+1 − x)
    + (y_k+1/h − m_k+1 h/6)(x − t_k). With fewer than four samples OpenSim uses a constant
    (1) or piecewise-linear (2–3) function; so does this.

    Example
    -------
    >>> t = np.array([0.0, 1.0, 2.0, 3.0]); y = (t**3)[:, None]
    >>> round(float(natural_cubic(t, y, np.array([1.5]))[0, 0]), 6)
    3.15
    """
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    return natural_cubic_rows(time, values.T, np.asarray(at, dtype=float)).T


def natural_cubic_rows(time: np.ndarray, rows: np.ndarray, at: np.ndarray) -> np.ndarray:
    """:func:`natural_cubic` with the samples as rows: ``rows`` (C, M) at ``time`` (M,); returns (C, len(at)).

    Each series is a contiguous row, so every step runs over contiguous memory and the
    right-hand side goes to LAPACK without a copy (column-major (M, C) is row-major (C, M)).
    The system matrix (h₋, 2(h₋ + h₊), h₊) is symmetric and strictly diagonally dominant with a
    positive diagonal, hence positive definite: it is factored once as L D Lᵀ (LAPACK
    ``dpttrf``, O(M)) and every series solved with that factor (``dpttrs``, one forward and
    one backward sweep per series), the tridiagonal solve of every column at once.
    When every point of ``at`` is a sample time, the spline's value there is the sample itself
    (an interpolating spline passes through its knots): no solve at all.
    """
    n = len(time)
    if n == 1:
        return np.repeat(rows[:, :1], len(at), axis=1)
    if _on_knots(time, at):  # every point is a knot: s(t_k) = y_k exactly
        return rows[:, np.searchsorted(time, at)]
    if n < 4:
        return np.stack([np.interp(at, time, row) for row in rows])
    h = np.diff(time)
    slope = np.diff(rows, axis=1)
    slope /= h
    rhs = np.diff(slope, axis=1)  # m / 6 solves the system with Δslope: the factor 6 goes to the weights below
    diag, off = _spline_factor(h)
    solution, info = dpttrs(diag, off, rhs.T, overwrite_b=1)
    if info != 0:  # pragma: no cover - only for an illegal argument
        raise UnloaderError(f"GRF spline: LAPACK dpttrs info={info}")
    inner = solution.T  # m / 6 at samples 1 … n − 2 (m = 0 at both ends)
    k, (w0, w1, w2, w3), (i2, i3) = _spline_weights(time, h, at)
    out = rows[:, k] * w0
    out += rows[:, k + 1] * w1
    out += inner[:, i2] * w2
    out += inner[:, i3] * w3
    return out


def _spline_factor(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """L D Lᵀ (LAPACK ``dpttrf``) of the natural cubic spline's system h₋ m₋ + 2 (h₋ + h₊) m + h₊ m₊
    for the inner knots, ``h`` (M − 1,) the knot steps: (d (M − 2,), e (M − 3,))."""
    diag, off, info = dpttrf(2.0 * (h[:-1] + h[1:]), h[1:-1])
    if info != 0:
        raise UnloaderError(f"GRF spline: the system is not positive definite (LAPACK dpttrf info={info}): "
                            "are the GRF time stamps strictly increasing?")
    return diag, off


def _spline_weights(time: np.ndarray, h: np.ndarray, at: np.ndarray):
    """Interval k (P,) of each point of ``at``, the weights of y_k, y_k+1, m_k/6, m_k+1/6 and the indices
    of m_k, m_k+1 among the inner knots' m (the natural ends' m = 0 folded in as zero weights):
    s = y_k L/h + y_k+1 R/h + m_k (L³/h − h L)/6 + m_k+1 (R³/h − h R)/6, L = t_k+1 − x, R = x − t_k."""
    n = len(time)
    k = np.minimum(np.maximum(np.searchsorted(time, at, side="right") - 1, 0), n - 2)  # np.clip's value, without its checks
    hk = h[k]
    left = time[k + 1] - at
    right = at - time[k]
    w_mk = np.where(k > 0, (left**3 / hk - hk * left), 0.0)
    w_mk1 = np.where(k + 1 < n - 1, (right**3 / hk - hk * right), 0.0)
    return k, (left / hk, right / hk, w_mk, w_mk1), (np.maximum(k - 1, 0), np.minimum(k, n - 3))


GRF_MARGIN = 40  # GRF samples kept beyond the window, and beyond each block, at each end (see natural_cubic_window)
GRF_BLOCK = 4096  # GRF samples per spline solve: a block's arrays (≈ 0.6 MB each for 18 series) stay in the L2 cache


def natural_cubic_window(time: np.ndarray, series: list[np.ndarray], at: np.ndarray) -> np.ndarray:
    """:func:`natural_cubic` of the columns of every array in ``series`` (each (M, c)) at ``at``
    (sorted): (len(at), Σc), all columns in one tridiagonal solve (:func:`natural_cubic_rows`)
    per block of ``GRF_BLOCK`` samples, each block with ``GRF_MARGIN`` samples either side.

    A natural cubic spline's dependence on a sample decays by 2 − √3 ≈ 0.27 per knot (also
    for uneven knots: the system is diagonally dominant by the same factor 2), so the 40
    knots beyond a block change its values by < 1e-22 of the data, below rounding
    (tests/dynamics/test_fext.py checks against the spline through every sample): a short
    window of a long GRF record is not solved whole, and a long record is solved block by
    block in cache (a 10,000-frame trial's 600 Hz GRF is 100,000 samples, 14 MB a series set).
    At ``pipeline.dynamics_kernels.COMPILED_FROM_FRAMES`` points or more, the same blocks are
    solved in one compiled call (:func:`pipeline.dynamics_kernels.natural_cubic_blocks`: every
    column of a row at once, equal to rounding).
    """
    idx = np.searchsorted(time, at)
    width = sum(x.shape[1] for x in series)
    out = np.empty((len(at), width))
    if len(at) == 0:
        return out
    inner_edges = np.arange(int(idx[0]) + GRF_BLOCK, int(idx[-1]) + 1, GRF_BLOCK)  # sample indices where a block ends
    bounds = np.unique(np.concatenate([[0], np.searchsorted(idx, inner_edges), [len(at)]]))
    blocks = []
    for a0, a1 in zip(bounds[:-1], bounds[1:]):
        if a0 < a1:
            blocks.append((a0, a1, max(int(idx[a0]) - GRF_MARGIN, 0), min(int(idx[a1 - 1]) + GRF_MARGIN, len(time))))
    if len(time) >= 4 and kernels.wanted(len(at)) and not _on_knots(time, at):
        info = kernels.natural_cubic_blocks(time, series, at, np.array(blocks), out)
        if info != 0:
            raise UnloaderError(f"GRF spline: the system is not positive definite (dpttrf info={info}): "
                                "are the GRF time stamps strictly increasing?")
        return out
    for a0, a1, i0, i1 in blocks:
        rows = np.empty((width, i1 - i0))
        c = 0
        for x in series:
            rows[c : c + x.shape[1]] = np.asarray(x[i0:i1], dtype=float).T
            c += x.shape[1]
        out[a0:a1] = natural_cubic_rows(time[i0:i1], rows, at[a0:a1]).T
    return out


def _on_knots(time: np.ndarray, at: np.ndarray) -> bool:
    """Whether every point of ``at`` is a knot of ``time`` (the spline's values there: the samples)."""
    return np.array_equal(time[np.minimum(np.searchsorted(time, at), len(time) - 1)], at)


def resample_loads(loads, time: np.ndarray, kmodel, q: np.ndarray | None = None) -> list[GroundWrench]:
    """External loads (trial.external_loads) at the kinematic ``time`` (N,), about the ground origin.

    Force, point and torque are each interpolated in time (natural cubic spline through
    every GRF sample, like OpenSim's ExternalForce), then combined. Only the GRF samples in
    the window plus ``GRF_MARGIN`` on each side are used (:func:`natural_cubic_window`): a
    cubic spline's dependence on a sample decays by 2 − √3 ≈ 0.27 per knot, so 40 knots
    change the values by < 1e-22 of the data (below rounding). A force (and its torque) or a
    point expressed in a body is taken to ground with that body's pose at each frame, from the
    Pinocchio configurations ``q`` (N, nq) of the frames, as OpenSim's ExternalForce does with the
    state's kinematics (``expressVectorInGround``, ``findStationLocationInGround``).
    """
    groups: list[tuple[np.ndarray, None, list]] = []  # loads sharing one time base share one spline solve
    # OpenSim's resampling grid (uneven, rounded IK time stamps: the smallest step, from the padded
    # start) may put the first or last frame up to one kinematic step outside the IK's own samples,
    # and so outside a GRF cut to the same window; OpenSim continues the GRF's spline along its end
    # tangent there, as we do (see _beyond)
    for load in loads:
        if q is None and (load.force_expressed_in != "ground" or load.point_expressed_in != "ground"):
            raise UnloaderError(f"external load {load.name!r} is expressed in a body: its frames' configurations are needed")
        lt = np.asarray(load.time, dtype=float)
        group = next((g for g in groups if g[0] is lt or (len(g[0]) == len(lt) and np.array_equal(g[0], lt))), None)
        if group is None:
            group = (lt, None, [])
            groups.append(group)
        lt, _, members = group
        # beyond the record by more than a fraction of a GRF sample, or one frame (the spline continued
        # along its end tangent); the tolerance (a median over the record) only where a frame lies outside it
        if (time[0] < lt[0] or time[-1] > lt[-1]) and _beyond(lt, time):
            raise UnloaderError(
                f"external load {load.name!r} covers {lt[0]:g}–{lt[-1]:g} s, "
                f"not the analysed {time[0]:g}–{time[-1]:g} s"
            )
        members.append(load)
    out = []
    for lt, _, members in groups:
        # one tridiagonal solve for all series (each interpolated on its own)
        series = [x for ld in members for x in (ld.force, ld.point, ld.torque)]
        sampled = natural_cubic_window(lt, series, np.minimum(np.maximum(time, lt[0]), lt[-1]))  # np.clip's values
        _extrapolate_linearly(lt, series, time, sampled)
        for k, load in enumerate(members):
            force, point, torque = expressed_in_ground(
                load, *(sampled[:, 9 * k + 3 * c : 9 * k + 3 * c + 3] for c in range(3)),
                lambda body: body_poses_in_ground(kmodel, q, body))
            joint = kmodel.model.frames[kmodel.body_frame(load.body)].parentJoint
            out.append(GroundWrench(load.body, int(joint), wrench_about_origin(force, point, torque)))
    return out


def _beyond(lt: np.ndarray, time: np.ndarray) -> bool:
    """Whether the frames ``time`` reach beyond the GRF record ``lt`` by more than the tolerance: a tenth of
    its median step (at least 1e-6 s) or 1.01 median kinematic steps."""
    frame_step = float(np.median(np.diff(time))) if len(time) > 1 else 0.0
    tol = max(1e-6, 0.1 * float(np.median(np.diff(lt))) if len(lt) > 1 else 1e-6, 1.01 * frame_step)
    return bool(time[0] < lt[0] - tol or time[-1] > lt[-1] + tol)


def expressed_in_ground(load, force: np.ndarray, point: np.ndarray, torque: np.ndarray, pose_of):
    """(force, point, torque) (N, 3) of ``load`` in ground: a force and its torque, or a point, that the
    ExternalLoads file expresses in a body taken to ground with ``pose_of(body)`` = (R (N, 3, 3), origin
    (N, 3)), the body's pose at each sample (OpenSim's ``expressVectorInGround``,
    ``findStationLocationInGround``); ground-expressed ones as they are."""
    if load.force_expressed_in != "ground":
        R, _ = pose_of(load.force_expressed_in)
        force, torque = np.einsum("nij,nj->ni", R, force), np.einsum("nij,nj->ni", R, torque)
    if load.point_expressed_in != "ground":
        R, origin = pose_of(load.point_expressed_in)
        point = np.einsum("nij,nj->ni", R, point) + origin
    return force, point, torque


def body_poses_in_ground(kmodel, q: np.ndarray, body: str) -> tuple[np.ndarray, np.ndarray]:
    """(R (N, 3, 3), origin (N, 3)) of the OpenSim ``body``'s frame in ground at each Pinocchio
    configuration of ``q`` (N, nq): one forward kinematics per frame (loads expressed in a body are rare)."""
    if body not in kmodel.body_names:
        raise UnloaderError(f"an external load is expressed in {body!r}, which is not a body of the model")
    model, frame = kmodel.model, kmodel.body_frame(body)
    data = model.createData()
    R, origin = np.empty((q.shape[0], 3, 3)), np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[i])
        placement = data.oMf[frame]
        R[i], origin[i] = placement.rotation, placement.translation
    return R, origin


def _extrapolate_linearly(knots: np.ndarray, series: list[np.ndarray], at: np.ndarray, sampled: np.ndarray) -> None:
    """Continue the natural cubic spline of ``series`` (sampled at ``at``, held at its end values
    outside ``knots``) along its end tangent, as OpenSim's splines do outside their data, in place.

    The end slope from the end interval [x0, x1] (h = x1 − x0), whose outer second derivative is
    0: the spline's midpoint value S gives the inner one, M1 = 16 ((y0 + y1)/2 − S)/h², and
    S'(x0) = (y1 − y0)/h − h M1/6 (mirrored at the right end: + h M/6)."""
    if len(knots) < 2:
        return
    for outside, (i_end, i_next), sign in (((at < knots[0]), (0, 1), -1.0), ((at > knots[-1]), (-1, -2), 1.0)):
        if not outside.any():
            continue
        x0, x1 = knots[i_end], knots[i_next]
        y0 = np.concatenate([np.asarray(x[i_end], dtype=float) for x in series])
        y1 = np.concatenate([np.asarray(x[i_next], dtype=float) for x in series])
        h = abs(x1 - x0)
        middle = natural_cubic_window(knots, series, np.array([0.5 * (x0 + x1)]))[0]
        m_inner = 16.0 * (0.5 * (y0 + y1) - middle) / h**2
        slope = sign * ((y0 - y1) / h + h * m_inner / 6.0)  # dS/dt at the end, outward
        sampled[outside] = y0 + (at[outside] - x0)[:, None] * slope


def external_wrenches_to_fext(model: pin.Model, data: pin.Data, q: np.ndarray, wrenches) -> pin.StdVec_Force:
    """Pinocchio ``fext`` for one configuration: each ground wrench in its joint's local frame.

    ``wrenches`` is a list of (joint id, w (6,)) with w = [F, M about the ground origin], in
    ground. Runs forward kinematics on ``data`` for q, then f_local = oMi⁻¹ · f_world for the
    joint that carries the loaded body (a spatial force about the joint origin, joint axes).
    Several loads on one joint add.

    Example
    -------
    >>> m = pin.Model(); j = m.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([1.0, 0, 0])), "z")
    >>> f = external_wrenches_to_fext(m, m.createData(), np.zeros(1), [(j, np.array([0, 1.0, 0, 0, 0, 0]))])
    >>> np.round(f[j].angular, 12).tolist()  # F = +y at the ground origin, about x = 1: M = −1 about z
    [0.0, 0.0, -1.0]
    """
    pin.forwardKinematics(model, data, q)
    fext = pin.StdVec_Force()
    fext.extend([pin.Force.Zero() for _ in range(model.njoints)])
    for joint, w in wrenches:
        f_world = pin.Force(np.asarray(w[:3], dtype=float), np.asarray(w[3:], dtype=float))
        fext[joint] = fext[joint] + data.oMi[joint].actInv(f_world)  # ground → joint frame
    return fext


# --------------------------------------------------------------------------- helpers


def _generalized_force_names(kmodel) -> list[str]:
    """OpenSim's ID column names: rotational → ``<name>_moment``, translational → ``<name>_force``."""
    return [f"{n}_{'moment' if rot else 'force'}" for n, rot in zip(kmodel.coordinate_names, kmodel.rotational)]


def _trial_coordinates(trial, kmodel) -> tuple[np.ndarray, list[str]]:
    """The trial's coordinates in the model's order (N, n_coords), and the names defaulted.

    Like OpenSim's ID tool, a model coordinate missing from the trial keeps its default
    value (a constant: zero speed and acceleration).
    """
    coords = np.asarray(trial.coordinates, dtype=float)
    column: dict[str, int] = {}
    for k, name in enumerate(trial.coordinate_names):
        column.setdefault(name, k)  # the first column of a name, as list.index finds it
    defaulted = [name for name in kmodel.coordinate_names if name not in column]
    if not defaulted:  # one gather of the columns
        index = [column[name] for name in kmodel.coordinate_names]
        gathered = kernels.take_columns(coords, np.array(index))  # a long trial: compiled
        return (np.take(coords, index, axis=1) if gathered is None else gathered), defaulted
    out = np.tile(np.asarray(kmodel.defaults, dtype=float), (coords.shape[0], 1))
    for k, name in enumerate(kmodel.coordinate_names):
        if name in column:
            out[:, k] = coords[:, column[name]]
    if len(defaulted) == len(kmodel.coordinate_names):
        raise UnloaderError(
            f"trial {trial.name!r} holds none of model {kmodel.name!r}'s coordinates",
            file=trial.sources.get("kinematics"),
        )
    return out, defaulted


def _knee_bodies(kmodel, cfg: DynamicsConfig):
    """(knee child body, hip child body, lateral sign (+1 right knee, −1 left), knee frame or None).

    The model's knee frame (kmodel.knee) applies when the analysed knee is the model's knee.
    """
    knee = getattr(kmodel, "knee", None)
    knee_body = cfg.knee_body or (knee.tibia_body if knee is not None else "tibia_r")
    if knee is not None and knee_body != knee.tibia_body:
        knee = None
    sign = float(knee.lateral_sign) if knee is not None else (-1.0 if knee_body.endswith("_l") else 1.0)
    hip_body = cfg.hip_body or _thigh_body(kmodel, "r" if sign > 0 else "l", knee)
    return knee_body, hip_body, sign, knee


def _thigh_body(kmodel, side: str, knee) -> str:
    """The hip's child body: ``femur_<side>``, else the knee's parent body found by the model's
    structure (a JAM-style ``femur_distal_l``)."""
    name = f"femur_{side}"
    if knee is None or name in kmodel.body_names:
        return name
    return knee.femur_body


def _body_wrench(kmodel, data_f, oMi, body: str):
    """Transmitted wrench onto ``body`` about its origin: (f, n) in body axes and in ground axes.

    ``data_f`` (N, 6) is RNEA's data.f of the joint carrying the body, in that joint's frame;
    ``oMi`` the joint placements (N,) as (R (N,3,3), p (N,3)).
    """
    frame = kmodel.model.frames[kmodel.body_frame(body)]
    jMb = frame.placement  # body frame in the joint frame
    R_jb, p_jb = jMb.rotation, jMb.translation
    f_j, n_j = data_f[:, :3], data_f[:, 3:]
    # joint frame → body frame: shift the moment to the body origin, rotate to body axes
    n_at_b = n_j - cross(p_jb, f_j)
    f_b, n_b = f_j @ R_jb, n_at_b @ R_jb
    # body axes → ground axes (same point)
    R_ob = np.einsum("nij,jk->nik", oMi[0], R_jb)
    f_g = np.einsum("nij,nj->ni", R_ob, f_b)
    n_g = np.einsum("nij,nj->ni", R_ob, n_b)
    return f_b, n_b, f_g, n_g


def ancestor_columns(model: pin.Model, joint: int) -> np.ndarray:
    """Velocity indices of ``joint`` and all joints between it and the world (model.supports)."""
    idx_v, nvs = list(model.idx_vs), list(model.nvs)  # plain lists: indexing pinocchio vectors is slow
    return np.array([i for k in model.supports[joint] if k > 0 for i in range(idx_v[k], idx_v[k] + nvs[k])], dtype=int)


def force_in_joint_frame(R: np.ndarray, p: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """oMi⁻¹ · w for N frames: a ground wrench [F, M about the ground origin] in joint axes, about
    the joint origin. R (N, 3, 3), p (N, 3) the joint placements, wrench (N, 6)."""
    F, M = wrench[:, :3], wrench[:, 3:]
    linear = np.einsum("nji,nj->ni", R, F)  # Rᵀ F
    angular = np.einsum("nji,nj->ni", R, M - cross(p, F))  # Rᵀ (M − p × F)
    return np.hstack([linear, angular])


# --------------------------------------------------------------------------- batched kinematics

#: One-DOF joints whose motion the batched kinematics below reproduces: (kind, axis in the joint frame).
_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
_ONE_DOF = {f"JointModel{kind}{a}": (kind, axis) for kind in ("R", "P") for a, axis in _AXES.items()}


@dataclass(frozen=True)
class _Joint:
    """What the batched kinematics needs of one Pinocchio joint (see :func:`joint_placements`).

    The kinematics runs in *aligned* joint frames: frame k′ = frame k · P_k, with P_k a constant
    rotation whose column ``axis_index`` is the joint axis u (P_k = I when u is a coordinate
    axis e_i, else P_k e_z = u). Then R_joint(u, θ) = P_k R_z(θ) P_kᵀ and
    R_k′ = R_parent′ · (P_parentᵀ R_placement P_k) · R_axis(θ): every joint rotates about a
    coordinate axis of its aligned frame, and the joint axis in ground is a column of R_k′.
    """

    parent: int
    kind: str  # "R" revolute (rotation about ``axis``), "P" prismatic (translation along it)
    axis: np.ndarray  # unit axis in the joint frame
    idx_q: int
    idx_v: int
    axis_index: int  # the coordinate axis of the aligned frame along the joint axis
    pre: np.ndarray | None  # P_parentᵀ R_placement P_k, None when the identity
    shift: np.ndarray | None  # P_parentᵀ t_placement (the origin in the parent's aligned frame), None when 0
    post: np.ndarray | None  # P_kᵀ: R_k = R_k′ P_kᵀ, None when P_k = I


def _axis_frame(axis: np.ndarray) -> tuple[int, np.ndarray | None]:
    """(i, P): P = None and i when ``axis`` is exactly e_i; else i = 2 and a rotation P with P e_z = axis."""
    for i in range(3):
        if axis[i] == 1.0 and axis[(i + 1) % 3] == 0.0 and axis[(i + 2) % 3] == 0.0:
            return i, None
    u = axis / np.linalg.norm(axis)
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    x = np.cross(helper, u)
    x /= np.linalg.norm(x)
    return 2, np.column_stack([x, np.cross(u, x), u])


def _one_dof_joint(model: pin.Model, k: int, parent_frame: np.ndarray | None) -> tuple[_Joint, np.ndarray | None] | None:
    """The joint ``k`` as a :class:`_Joint` and its P_k, or None for a type the batched kinematics
    does not cover. ``parent_frame`` is the parent's P (None: identity)."""
    joint = model.joints[k]
    name = joint.shortname()
    if name in _ONE_DOF:
        kind, axis = _ONE_DOF[name]
    elif name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        kind, axis = name[10], tuple(joint.extract().axis)
    else:
        return None
    axis = np.array(axis, dtype=float)
    index, frame = _axis_frame(axis)
    placement = model.jointPlacements[k]
    pre = placement.rotation.copy()
    shift = placement.translation.copy()
    if parent_frame is not None:
        pre, shift = parent_frame.T @ pre, parent_frame.T @ shift
    if frame is not None:
        pre = pre @ frame
    jt = _Joint(int(model.parents[k]), kind, axis, int(joint.idx_q), int(joint.idx_v), index,
                None if np.array_equal(pre, np.eye(3)) else pre, shift if shift.any() else None,
                None if frame is None else frame.T)
    return jt, frame


class _Resources:
    """Per model (by content) and thread: a pin.Data, a one-thread ModelPool, the supports of each
    joint and the joints the batched kinematics covers (createData and ModelPool cost ~1–5 ms:
    a model loaded again — an equal copy — reuses them)."""

    def __init__(self, model: pin.Model):
        self.model = pin.Model(model)  # a private copy: the caller's model may change later
        self.data = self.model.createData()
        self.pools: dict[int, pin.ModelPool] = {}  # threads → a ModelPool of that many datas
        self.supports = [list(s) for s in self.model.supports]
        self._ancestors: dict[int, np.ndarray] = {}
        self.joints: list[_Joint | None] = [None] * self.model.njoints
        frames: list = [None] * self.model.njoints  # each joint's P (None: identity)
        for k in range(1, self.model.njoints):  # parents come first: Pinocchio numbers a joint after its parent
            parent = int(self.model.parents[k])
            if parent > 0 and self.joints[parent] is None:
                continue  # below a joint the batched kinematics does not cover
            found = _one_dof_joint(self.model, k, frames[parent])
            if found is not None:
                self.joints[k], frames[k] = found

    def ancestor_columns(self, joint: int) -> np.ndarray:
        """:func:`ancestor_columns` of the model, kept per joint (the model's vectors are copied on every access)."""
        cols = self._ancestors.get(joint)
        if cols is None:
            cols = self._ancestors[joint] = ancestor_columns(self.model, joint)
        return cols

    def covers(self, joints) -> bool:
        """Whether every joint between the world and each of ``joints`` is a one-DOF joint covered here."""
        return all(self.joints[k] is not None for j in joints for k in self.supports[j] if k > 0)

    def rnea_batch(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, threads: int = 1) -> np.ndarray | None:
        """τ (N, nv) of the bare RNEA for all frames in one C++ call (``pin.rneaInParallel`` on
        ``threads`` threads, each its own frames), or None where this Pinocchio has no such routine."""
        if not hasattr(pin, "rneaInParallel"):
            return None
        pool = self.pools.get(threads)
        if pool is None:
            pool = self.pools[threads] = pin.ModelPool(self.model, threads)
        out = np.empty((self.model.nv, q.shape[0]), order="F")
        pin.rneaInParallel(threads, pool, np.asfortranarray(q.T), np.asfortranarray(v.T), np.asfortranarray(a.T), out)
        return out.T


#: Threads of the bare RNEA: None = :func:`rnea_threads` decides; 1 or 2 to fix it (benchmarks).
RNEA_THREADS: int | None = None
PARALLEL_FROM_FRAMES = 2000  # from this many frames a second thread pays for itself (~0.2 ms to start)


def rnea_threads(frames: int) -> int:
    """Threads for the bare RNEA of ``frames`` frames: two for a long trial (≥ PARALLEL_FROM_FRAMES)
    when a second core is idle (:func:`pipeline.threads.second_core_idle`), one otherwise. The
    torques are the same either way (each frame is computed alone)."""
    if RNEA_THREADS is not None:
        return RNEA_THREADS
    from pipeline.threads import second_core_idle

    return 2 if frames >= PARALLEL_FROM_FRAMES and second_core_idle() else 1


_local = threading.local()
_RESOURCES_PER_THREAD = 4


def _resources_for(model: pin.Model) -> _Resources:
    """The :class:`_Resources` of a model equal to ``model`` (pin.Model ==: every field, ~20 µs)."""
    cache = getattr(_local, "resources", None)
    if cache is None:
        cache = _local.resources = []
    for k, entry in enumerate(cache):
        if entry.model == model:
            if k:
                cache.insert(0, cache.pop(k))
            return entry
    entry = _Resources(model)
    cache.insert(0, entry)
    del cache[_RESOURCES_PER_THREAD:]
    return entry


# The batched kinematics keeps each frame-dependent quantity component-first — R (3, 3, N),
# p (3, N) — so that every operation below runs over contiguous rows of N frames.


def _rotate_columns(R: np.ndarray, M: np.ndarray) -> np.ndarray:
    """R · M for N frames: R (3, 3, N) component-first, M (3, 3) constant (row i of the result is
    Mᵀ times row i of R: one small matrix product per row)."""
    return np.matmul(M.T, R)


def _apply(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """R · x (3, N) for N frames: R (3, 3, N), x (3,) constant."""
    return np.matmul(x, R)


def _times_rotation(R: np.ndarray, i: int, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """R · R_i(angle) for N frames, R (3, 3, N), c, s the cosine and sine (N,): about the coordinate
    axis e_i only the two other columns mix (as in Pinocchio's JointModelR*)."""
    j, k = (i + 1) % 3, (i + 2) % 3
    out = np.empty_like(R)
    out[:, i] = R[:, i]
    np.multiply(R[:, j], c, out=out[:, j])
    out[:, j] += R[:, k] * s
    np.multiply(R[:, k], c, out=out[:, k])
    out[:, k] -= R[:, j] * s
    return out


def _aligned_frame(jt: _Joint, parent: tuple[np.ndarray, np.ndarray] | None, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(R′ (3, 3, N), p (3, N)) of joint ``jt``'s aligned frame before its own motion: its parent's
    frame (the world's for ``parent`` None) times the joint's constant placement."""
    if parent is None:
        R = np.repeat((np.eye(3) if jt.pre is None else jt.pre)[:, :, None], n, axis=2)
        p = np.zeros((3, n)) if jt.shift is None else np.repeat(jt.shift[:, None], n, axis=1)
        return R, p
    R, p = parent
    if jt.shift is not None:
        p = p + _apply(R, jt.shift)
    if jt.pre is not None:
        R = _rotate_columns(R, jt.pre)
    return R, p


def _placements_component_first(resources: _Resources, q: np.ndarray, joints) -> dict:
    """{joint: (R′ (3, 3, N), p (3, N))} for every joint between the world and each of ``joints``:
    the aligned frames (see :class:`_Joint`; the joint axis in ground is R′[:, axis_index])."""
    n = q.shape[0]
    needed = sorted({k for j in joints for k in resources.supports[j] if k > 0})
    out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for k in needed:  # parents come first: Pinocchio numbers a joint after its parent
        jt = resources.joints[k]
        R, p = _aligned_frame(jt, None if jt.parent == 0 else out[jt.parent], n)
        theta = q[:, jt.idx_q]
        if jt.kind == "R":
            R = _times_rotation(R, jt.axis_index, np.cos(theta), np.sin(theta))
        else:
            p = p + R[:, jt.axis_index] * theta
        out[k] = (R, p)
    return out


def _joint_rotation(resources: _Resources, k: int, R_aligned: np.ndarray) -> np.ndarray:
    """R_k (3, 3, N) of joint k from its aligned frame's R′ (R_k = R′ P_kᵀ)."""
    post = resources.joints[k].post
    return R_aligned if post is None else _rotate_columns(R_aligned, post)


def joint_placements(resources: _Resources, q: np.ndarray, joints) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """oMi for N frames of each of ``joints``, computed for all frames at once.

    ``{joint: (R (N, 3, 3), p (N, 3))}``, the joint frame's axes and origin in ground: the
    forward kinematics oMi = oMparent · jointPlacement · M_joint(q) of one-DOF joints
    (rotation about / translation along the joint's axis), evaluated with array operations
    over all frames instead of one ``pin.forwardKinematics`` per frame (equal to it to
    rounding: tests/dynamics/test_fext.py).
    """
    placements = _placements_component_first(resources, q, joints)
    return {j: (np.moveaxis(_joint_rotation(resources, j, placements[j][0]), 2, 0), placements[j][1].T)
            for j in joints}


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for (3, N) arrays (components first)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _ground_load_torques(resources: _Resources, q: np.ndarray, wrenches: list[GroundWrench], joints) -> tuple:
    """Σ_b J_bᵀ w_b (nv, N), the generalized forces of the ground wrenches (about the ground origin,
    in ground), and the placements {joint: (R (3, 3, N), p (3, N))} of ``joints``.

    One pass down the loaded chains (the batched kinematics of :func:`_placements_component_first`):
    a joint's column of J in ground is its motion subspace moved to the ground origin, revolute
    (ω = R u, v = p × ω) → τ = ω · (M − p × F), prismatic (v = R u) → τ = v · F, with (F, M) the
    sum of the wrenches on the joint's subtree (τ is linear in them: the pelvis joints see both
    feet's loads once, summed). The axis is a column of the joint's aligned frame before its own
    rotation (a rotation about an axis leaves it in place), so a joint whose frame nothing below
    needs is not rotated; a frame is dropped once its children have it (the arrays stay in cache).
    On a long trial each joint's step is one compiled pass over the frames
    (:func:`pipeline.dynamics_kernels.chain_step`, the same operations; equal to rounding).
    """
    n = q.shape[0]
    supports = resources.supports
    needed = sorted({k for j in [w.joint for w in wrenches] + list(joints) for k in supports[j] if k > 0})
    children = {}
    for k in needed:
        children[resources.joints[k].parent] = children.get(resources.joints[k].parent, 0) + 1
    loads = {}  # the wrenches on each joint's subtree → their summed (F, M), (3, N) each
    for k in needed:
        key = tuple(i for i, w in enumerate(wrenches) if k in supports[w.joint])
        if key and key not in loads:
            total = sum(wrenches[i].wrench for i in key) if len(key) > 1 else wrenches[key[0]].wrench
            loads[key] = (np.ascontiguousarray(total[:, :3].T), np.ascontiguousarray(total[:, 3:].T))
    tau = np.zeros((resources.model.nv, n))
    frames: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    kept = {}
    if kernels.wanted(n):  # each joint's dozen array operations in one compiled pass over the frames
        world = (np.repeat(np.eye(3)[:, :, None], n, axis=2), np.zeros((3, n)))
        q_rows = np.ascontiguousarray(q.T)  # each coordinate a contiguous row: one transposition, not a gather per joint
        eye, zero = np.eye(3), np.zeros(3)
        for k in needed:
            jt = resources.joints[k]
            R_parent, p_parent = world if jt.parent == 0 else frames[jt.parent]
            if jt.parent != 0:
                children[jt.parent] -= 1
                if children[jt.parent] == 0:
                    del frames[jt.parent]
            key = tuple(i for i, w in enumerate(wrenches) if k in supports[w.joint])
            R, p = kernels.chain_step(R_parent, p_parent, eye if jt.pre is None else jt.pre,
                                      zero if jt.shift is None else jt.shift, jt.axis_index, jt.kind == "P",
                                      q_rows[jt.idx_q], loads[key] if key else None, tau[jt.idx_v],
                                      bool(children.get(k)) or k in joints)
            if children.get(k):
                frames[k] = (R, p)
            if k in joints:
                kept[k] = (_joint_rotation(resources, k, R), p)
        return tau, kept
    for k in needed:  # parents come first: Pinocchio numbers a joint after its parent
        jt = resources.joints[k]
        R, p = _aligned_frame(jt, None if jt.parent == 0 else frames[jt.parent], n)
        if jt.parent != 0:
            children[jt.parent] -= 1
            if children[jt.parent] == 0:
                del frames[jt.parent]
        axis = R[:, jt.axis_index]  # the joint axis in ground
        key = tuple(i for i, w in enumerate(wrenches) if k in supports[w.joint])
        if key:
            F, M = loads[key]
            arm = M - _cross_rows(p, F) if jt.kind == "R" else F
            tau[jt.idx_v] = np.einsum("in,in->n", axis, arm)
        theta = q[:, jt.idx_q]
        if jt.kind == "P":
            p = p + axis * theta
        elif children.get(k) or k in joints:
            R = _times_rotation(R, jt.axis_index, np.cos(theta), np.sin(theta))
        if children.get(k):
            frames[k] = (R, p)
        if k in joints:
            kept[k] = (_joint_rotation(resources, k, R), p)
    return tau, kept


BATCH_FROM_FRAMES = 256  # from this many frames the batched path pays for its fixed cost (~0.5 ms of array calls)


def run_rnea(kmodel, q: np.ndarray, v: np.ndarray, a: np.ndarray, wrenches: list[GroundWrench], joints: list[int]):
    """RNEA for every frame with ground reaction wrenches: τ (N, nv), data.f and oMi of ``joints``.

    τ is linear in the external wrenches: the bare RNEA runs for all frames (one C++ call,
    ``pin.rneaInParallel`` on :func:`rnea_threads` threads, or one ``pin.rnea`` per frame when
    the transmitted wrenches data.f of ``joints`` are wanted), and the loads are added as
    τ −= J_bᵀ w_b over the joints supporting each loaded body b (w_b about the ground origin,
    in ground), computed with the loaded chains' placements for all frames at once
    (:func:`_ground_load_torques`). The transmitted wrench of each requested joint loses the loads its subtree
    carries, moved into its frame (oMi⁻¹ w). This equals RNEA with
    :func:`external_wrenches_to_fext` (tests/dynamics/test_fext.py). A model with joints the
    batched kinematics does not cover (not one-DOF revolute/prismatic), or fewer than
    ``BATCH_FROM_FRAMES`` frames (where its fixed cost outweighs the loop's), takes
    :func:`run_rnea_per_frame`.
    Returns (tau, {joint: f (N, 6) [force, moment] in the joint frame}, {joint: (R, p)}).
    """
    model = kmodel.model
    res = _resources_for(model)
    loaded = [w.joint for w in wrenches]
    n = q.shape[0]
    if n < BATCH_FROM_FRAMES or not res.covers(loaded + list(joints)):
        return run_rnea_per_frame(kmodel, q, v, a, wrenches, joints)
    tau = None
    f_out = {j: np.empty((n, 6)) for j in joints}
    if not joints:
        tau = res.rnea_batch(q, v, a, rnea_threads(n))
    if tau is None:
        data, rnea = res.data, pin.rnea
        tau = np.empty((n, model.nv))
        f_data = data.f  # a view into data: refreshed by every call below
        slots = [(j, f_out[j]) for j in joints]
        for i in range(n):
            tau[i] = rnea(model, data, q[i], v[i], a[i])
            for j, f_j in slots:
                f_j[i] = f_data[j].vector  # joint frame, from parent onto child
    torques, placements = _ground_load_torques(res, q, wrenches, joints)
    if wrenches:
        tau -= torques.T
    oMi = {j: (np.moveaxis(placements[j][0], 2, 0), placements[j][1].T) for j in joints}  # (N, 3, 3), (N, 3)
    for j in joints:
        for w in wrenches:
            if j in res.supports[w.joint]:  # the load acts on j's subtree
                f_out[j] -= force_in_joint_frame(*oMi[j], w.wrench)  # ground → joint frame
    return tau, f_out, oMi


def run_rnea_per_frame(kmodel, q, v, a, wrenches: list[GroundWrench], joints: list[int]):
    """:func:`run_rnea` with one RNEA and one joint-Jacobian call per frame (any joint type); without
    ``joints`` (no transmitted wrench wanted) the bare RNEA of every frame in one call (``rneaInParallel``
    on one thread: the same torques as ``pin.rnea`` frame by frame) and a Jacobian call per frame."""
    model = kmodel.model
    resources = _resources_for(model)
    data = resources.data
    n = q.shape[0]
    J = np.empty((n, 6, model.nv))
    f_out = {j: np.empty((n, 6)) for j in joints}
    M_out = {j: np.empty((n, 4, 4)) for j in joints}
    rnea, jacobians = pin.rnea, pin.computeJointJacobians
    f_data, oMi = data.f, data.oMi  # views into data: refreshed by every call below
    slots = [(j, f_out[j], M_out[j]) for j in joints]
    tau = None if joints else resources.rnea_batch(q, v, a)  # no data.f wanted: the bare RNEA of every frame in one call
    if tau is None:
        tau = np.empty((n, model.nv))
        for i in range(n):
            qi = q[i]
            tau[i] = rnea(model, data, qi, v[i], a[i])
            J[i] = jacobians(model, data, qi)  # also the placements data.oMi
            for j, f_j, M_j in slots:
                f_j[i] = f_data[j].vector  # joint frame, from parent onto child
                M_j[i] = oMi[j].np  # 4×4 homogeneous placement in ground
    else:
        for i in range(n):
            J[i] = jacobians(model, data, q[i])
    for w in wrenches:
        cols = resources.ancestor_columns(w.joint)
        tau[:, cols] -= np.matmul(w.wrench[:, None, :], J[:, :, cols])[:, 0]  # −J_bᵀ w_b
    placements = {j: (M_out[j][:, :3, :3], M_out[j][:, :3, 3]) for j in joints}
    for j in joints:
        for w in wrenches:
            if j in resources.supports[w.joint]:  # the load acts on j's subtree
                f_out[j] -= force_in_joint_frame(*placements[j], w.wrench)  # ground → joint frame
    return tau, f_out, placements


def knee_moments(knee, n_tibia: np.ndarray, f_tibia: np.ndarray, lateral_sign: float):
    """External knee adduction and flexion moments (N,) N·m from the femur-on-tibia wrench.

    The wrench (tibia axes, about the tibia origin) is moved to the reference point of the
    knee frame ``knee`` (a KneeFrame, or None: tibia origin and axes), and the external
    moment −n is projected on its axes: adduction about ζ (sign flipped for the left knee so
    that + always loads the medial side), flexion about −ξ.

    Example
    -------
    >>> kam, kfm = knee_moments(None, np.array([[-10.0, 0, 30]]), np.zeros((1, 3)), 1.0)
    >>> kam.tolist(), kfm.tolist()
    ([10.0], [30.0])
    """
    point = np.zeros(3) if knee is None else np.asarray(knee.reference_point, dtype=float)
    axes = np.eye(3) if knee is None else np.asarray(knee.axes, dtype=float)  # rows ζ, η, ξ
    n_ref = n_tibia - cross(point, f_tibia)  # moment about the reference point (tibia axes)
    kam = -lateral_sign * (n_ref @ axes[0])
    kfm = n_ref @ axes[2]
    return kam, kfm


# --------------------------------------------------------------------------- stage


def _prepare(trial, kmodel, cfg: DynamicsConfig):
    """Processed coordinates, Pinocchio (q, v, a), coupled slopes, GRF at the frames, defaulted names."""
    coords, defaulted = _trial_coordinates(trial, kmodel)
    # the window: the configured one, within the kinematics (OpenSim clips it to the padded data)
    window = (max(cfg.start_time, float(trial.time[0])), min(cfg.end_time, float(trial.time[-1])))
    if getattr(trial, "window", None) is not None:  # ingest's analysed window (e.g. the part the GRF covers)
        window = (max(window[0], trial.window[0]), min(window[1], trial.window[1]))
    if window[0] > window[1]:
        raise UnloaderError(
            f"time window {cfg.start_time:g}–{cfg.end_time:g} s is outside the kinematics "
            f"({trial.time[0]:g}–{trial.time[-1]:g} s)",
            file=trial.sources.get("kinematics"),
        )
    kin: Kinematics = process_coordinates(trial.time, coords, cfg.filter, window)
    q, v, a, slopes = kmodel.configuration_and_slopes(kin.q, kin.qd, kin.qdd)
    if cfg.rotation_accelerations == "opensim":
        a = a + simbody_extra_accelerations(kmodel, q, v)  # walker knees: Simbody's ω₃ × ω₂ (zero for others)
    wrenches = resample_loads(trial.external_loads, kin.time, kmodel, q)
    return kin, q, v, a, slopes, wrenches, defaulted


def generalized_forces(trial, kmodel, cfg: DynamicsConfig = DynamicsConfig()):
    """The generalized forces alone, what OpenSim's InverseDynamicsTool writes.

    Same computation as :func:`inverse_dynamics` without the knee and hip loads.
    Returns (time (N,) s, force names, forces (N, n_coords) N·m or N, filter settings).

    Example
    -------
    >>> from pipeline.datasets import load_shipped_trial
    >>> from pipeline.model import load_model
    >>> t, names, f, _ = generalized_forces(load_shipped_trial("subject01_walk1"), load_model("subject01", geometry=False))
    >>> f.shape, names[0]
    ((73, 23), 'pelvis_tilt_moment')
    """
    kin, q, v, a, slopes, wrenches, _ = _prepare(trial, kmodel, cfg)
    tau, _, _ = run_rnea(kmodel, q, v, a, wrenches, [])
    return kin.time, _generalized_force_names(kmodel), np.asarray(kmodel.coordinate_forces(tau, q, slopes=slopes)), kin.settings


def inverse_dynamics(trial, kmodel, cfg: DynamicsConfig = DynamicsConfig()) -> DynamicsResult:
    """Generalized forces, knee and hip intersegmental loads and knee moments of a trial.

    Example
    -------
    >>> from pipeline.datasets import load_shipped_trial
    >>> from pipeline.model import load_model
    >>> r = inverse_dynamics(load_shipped_trial("subject01_walk1"), load_model("subject01", geometry=False))
    >>> r.force("knee_angle_r_moment").shape, r.settings["filter"]["cutoff_hz"]
    ((73,), 6.0)
    """
    kin, q, v, a, slopes, wrenches, defaulted = _prepare(trial, kmodel, cfg)
    knee_body, hip_body, lateral, knee = _knee_bodies(kmodel, cfg)
    knee_joint = kmodel.model.frames[kmodel.body_frame(knee_body)].parentJoint
    hip_joint = kmodel.model.frames[kmodel.body_frame(hip_body)].parentJoint
    tau, f_joint, oMi = run_rnea(kmodel, q, v, a, wrenches, [knee_joint, hip_joint])
    gen = np.asarray(kmodel.coordinate_forces(tau, q, slopes=slopes))
    f_kt, n_kt, f_kg, n_kg = _body_wrench(kmodel, f_joint[knee_joint], oMi[knee_joint], knee_body)
    f_ht, n_ht, f_hg, n_hg = _body_wrench(kmodel, f_joint[hip_joint], oMi[hip_joint], hip_body)
    kam, kfm = knee_moments(knee, n_kt, f_kt, lateral)
    axial = np.array([0.0, 1.0, 0.0]) if knee is None else np.asarray(getattr(knee, "axial", (0.0, 1.0, 0.0)), dtype=float)
    mass = float(trial.subject_mass)
    settings = {
        "filter": kin.settings,
        "window_s": [float(kin.time[0]), float(kin.time[-1])],
        "grf_interpolation": "natural cubic spline in time (OpenSim ExternalForce GCVSpline(3))",
        "knee_body": knee_body,
        "hip_body": hip_body,
        "knee_side": "r" if lateral > 0 else "l",
        "coordinates_at_default": defaulted,
    }
    return DynamicsResult(
        time=kin.time,
        coordinate_names=list(kmodel.coordinate_names),
        q=kin.q,
        qd=kin.qd,
        qdd=kin.qdd,
        generalized_forces=gen,
        force_names=_generalized_force_names(kmodel),
        f_knee_tibia=f_kt,
        f_knee_axial=-(f_kt @ axial),  # along the knee's axial direction, tibia frame
        n_knee_tibia=n_kt,
        f_knee_ground=f_kg,
        n_knee_ground=n_kg,
        f_hip_femur=f_ht,
        n_hip_femur=n_ht,
        f_hip_ground=f_hg,
        n_hip_ground=n_hg,
        kam=kam,
        kfm=kfm,
        kam_per_kg=kam / mass,
        kfm_per_kg=kfm / mass,
        subject_mass=mass,
        settings=settings,
    )


def write_id_sto(path: str | Path, result: DynamicsResult) -> Path:
    """Write the generalized forces as OpenSim's ID tool does (``inverse_dynamics.sto``).

    Same name line (``Inverse Dynamics Generalized Forces``), ``version=1``, ``nRows``,
    ``nColumns``, ``inDegrees=no``, ``endheader`` and column names (``time``,
    ``<coordinate>_moment`` / ``_force``); values at full precision rather than OpenSim's 8
    decimals. Returns the path.

    Example
    -------
    >>> write_id_sto("inverse_dynamics.sto", result)  # doctest: +SKIP
    """
    from pipeline.opensim.storage import write_columns

    return write_columns(
        path, result.time, result.force_names, result.generalized_forces, name="Inverse Dynamics Generalized Forces"
    )
