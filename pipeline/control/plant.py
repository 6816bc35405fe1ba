"""The 1-DOF frontal plant: femur + upper cuff rotating about the knee's anterior–posterior axis.

A tiny Pinocchio model in the style of Pinocchio's examples: the universe, one revolute joint
about x (anterior–posterior) through the knee reference point, and one body carrying the
femur + upper-cuff inertia with its centre of mass ``com_height`` above the knee (z up).
Its joint-space inertia is I = I_bζ̄ (the frontal moment of inertia about the knee point).
Gravity is explicit: ``model.gravity`` is (0, 0, −g) when included, zero otherwise.

Forward dynamics: θ̈ = ABA(θ, θ̇, τ) with τ = T_brace + d − (I_bη − I_bζ) ω_η ω_ζ + τ_knee(θ, t)
(the gyroscopic term of Eq. 10 comes from the thigh's other rotations, which this 1-DOF model
does not carry, so it enters as a known generalized force; τ_knee is the knee's compartment
contact moment, :mod:`pipeline.control.knee`, 0 for the free plant). Integrator: semi-implicit (symplectic)
Euler with a fixed step h, θ̇ₖ₊₁ = θ̇ₖ + h θ̈ₖ, θₖ₊₁ = θₖ + h θ̇ₖ₊₁; then the hinge's hard stops
(:func:`hard_stop`) clamp θ and zero the outward velocity.
"""

from __future__ import annotations

import threading

import numpy as np
import pinocchio as pin

from pipeline.control.config import BraceInertia


def build_frontal_model(inertia: BraceInertia, gravity: float = 0.0) -> pin.Model:
    """A Pinocchio model with one revolute joint (about x) and the femur + cuff body.

    Example
    -------
    >>> from pipeline.control.config import brace_inertia
    >>> I = brace_inertia()
    >>> model = build_frontal_model(I)
    >>> data = model.createData()
    >>> M = pin.crba(model, data, np.zeros(1))
    >>> bool(np.isclose(M[0, 0], I.frontal))
    True
    """
    model = pin.Model()
    model.name = "frontal_femur"
    joint = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "knee_frontal")
    c = inertia.com_height
    m = inertia.mass
    # rotational inertia about the COM: transverse axes minus the parallel-axis term m c²
    I_com = np.diag([inertia.frontal - m * c**2, inertia.zeta - m * c**2, inertia.eta])
    model.appendBodyToJoint(joint, pin.Inertia(m, np.array([0.0, 0.0, c]), I_com), pin.SE3.Identity())
    model.addBodyFrame("femur_cuff", joint, pin.SE3.Identity(), 0)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -gravity, 0.0, 0.0, 0.0]))
    return model


class FrontalPlant:
    """The model, its data and preallocated buffers for one forward-dynamics step.

    Example
    -------
    >>> from pipeline.control.config import brace_inertia
    >>> plant = FrontalPlant(brace_inertia())
    >>> theta, omega = plant.step(0.0, 0.0, tau=1.0, dt=1e-3)
    >>> round(omega * plant.inertia.frontal, 6)
    0.001
    """

    def __init__(self, inertia: BraceInertia, gravity: float = 0.0):
        self.inertia = inertia
        self.model = build_frontal_model(inertia, gravity)
        self.data = self.model.createData()
        self._q = np.zeros(1)
        self._v = np.zeros(1)
        self._tau = np.zeros(1)

    def acceleration(self, theta: float, omega: float, tau: float) -> float:
        """θ̈ (rad/s²) by Pinocchio's ABA for generalized force ``tau`` (N·m)."""
        self._q[0], self._v[0], self._tau[0] = theta, omega, tau
        return float(pin.aba(self.model, self.data, self._q, self._v, self._tau)[0])

    def gravity(self, theta: float) -> float:
        """Generalized gravity g(θ) (N·m) from Pinocchio."""
        self._q[0] = theta
        return float(pin.computeGeneralizedGravity(self.model, self.data, self._q)[0])

    def step(self, theta: float, omega: float, tau: float, dt: float) -> tuple[float, float]:
        """One semi-implicit Euler step of length ``dt`` (s): returns (θ, θ̇) at t + dt."""
        omega = omega + dt * self.acceleration(theta, omega, tau)
        return theta + dt * omega, omega


def hard_stop(theta, omega, stop: float):
    """Inelastic hard stops at ±stop (rad): θ clamped, outward θ̇ set to 0; arrays or floats.

    Example
    -------
    >>> hard_stop(0.08, 0.5, 0.07)
    (0.07, 0.0)
    """
    if stop <= 0.0:
        return theta, omega
    if isinstance(theta, float):
        return hard_stop_float(theta, omega, stop)
    if theta.max() <= stop and theta.min() >= -stop:  # the usual case: two reductions, no copies
        return theta, omega
    over, under = theta > stop, theta < -stop
    theta = np.minimum(np.maximum(theta, -stop), stop)
    omega = np.where(over, np.minimum(omega, 0.0), np.where(under, np.maximum(omega, 0.0), omega))
    return theta, omega


def hard_stop_float(theta: float, omega: float, stop: float) -> tuple[float, float]:
    """:func:`hard_stop` on plain floats (the scalar path: no numpy call per step)."""
    if stop <= 0.0:
        return theta, omega
    if theta > stop:
        return stop, (omega if omega < 0.0 else 0.0)
    if theta < -stop:
        return -stop, (omega if omega > 0.0 else 0.0)
    return theta, omega


def numpy_acceleration(theta, tau, inertia: BraceInertia, gravity: float = 0.0):
    """θ̈ = (τ − g(θ))/I for arrays of states (the same physics as ABA on the 1-DOF model)."""
    if not gravity:
        return tau / inertia.frontal
    return (tau + inertia.mass * gravity * inertia.com_height * np.sin(theta)) / inertia.frontal


def inertia_from_knee_model(kmodel) -> BraceInertia:
    """Femur + upper cuff (+ hinge) inertia about the knee reference point, from the Pinocchio model.

    Moments of inertia from :func:`pipeline.model.brace.frontal_inertia` (knee frame axes:
    ζ antero-posterior → ``frontal``, η axial → ``eta``, ξ medio-lateral → the paper's
    unbarred ``zeta``); mass and the centre-of-mass height above the knee point along η from
    the same bodies, at the model's default pose (knee extended).

    Example
    -------
    >>> from pipeline.model import load_model
    >>> I = inertia_from_knee_model(load_model("subject01", geometry=False))
    >>> I.mass > 5 and 0.1 < I.com_height < 0.4
    True

    The last few models' are remembered (:func:`same_model`: each trial's load of one model file
    is its own copy, equal to the others), so that the trials of one subject's model take it once.
    """
    for known, inertia in list(_INERTIA):
        if same_model(known, kmodel):
            return inertia
    inertia = _inertia_from_knee_model(kmodel)
    _INERTIA.insert(0, (kmodel, inertia))
    del _INERTIA[4:]
    return inertia


_INERTIA: list = []  # (model, its BraceInertia), the newest first


def same_model(a, b) -> bool:
    """True when two loaded models (:class:`pipeline.model.loader.KneeBraceModel`) are the same
    object or copies of one load with equal Pinocchio models.

    ``load_model`` gives every call its own copy (a new ``pin.Model``, the sidecar, knees, names
    and defaults shared): a batch worker's trials of one model file get equal copies. Equal means
    the shared parts are the same objects, the brace settings and defaults equal, and the
    Pinocchio models equal field by field (``pin.Model ==``, a few microseconds): kinematics,
    inertias, frames, limits and gravity. A copy changed by its caller is not the same model.
    """
    if a is b:
        return True
    try:
        return (a.sidecar is b.sidecar and a.knee is b.knee and a.knees is b.knees and a.brace == b.brace
                and list(a.coordinate_names) == list(b.coordinate_names)
                and np.array_equal(a.defaults, b.defaults) and a.model == b.model)
    except AttributeError:  # not a loaded model: only itself is the same
        return False


def _inertia_from_knee_model(kmodel) -> BraceInertia:
    """:func:`inertia_from_knee_model` without the memory."""
    from pipeline.model.brace import BraceConfig, brace_parts, frontal_inertia

    i_zeta, i_eta, i_xi = frontal_inertia(kmodel)
    model, data = kmodel.model, scratch_data(kmodel)
    pin.framesForwardKinematics(model, data, kmodel.extended_configuration())
    knee = data.oMf[kmodel.knee_frame_id]
    femur_joint = model.frames[kmodel.body_frame(kmodel.knee.femur_body)].parentJoint
    body = knee.actInv(data.oMi[femur_joint].act(model.inertias[femur_joint]))  # in the knee frame
    mass, moment = body.mass, body.mass * body.lever
    config = kmodel.brace or BraceConfig()
    if kmodel.brace is None or not config.include_mass:  # frontal_inertia adds the brace parts too
        for segment, part_mass, com, _ in brace_parts(config, kmodel.knee.lateral_sign).values():
            if segment == "femur":
                mass += part_mass
                moment = moment + part_mass * np.asarray(com, float)
    return BraceInertia(frontal=i_zeta, eta=i_eta, zeta=i_xi, mass=float(mass), com_height=float(moment[1] / mass))


def femur_angular_velocity(kmodel, q, v) -> np.ndarray:
    """Angular velocity of the femur in its own frame, rad/s, for every frame: (N, 3).

    Axes of OpenSim's femur frame: x anterior, y along the femur (up), z to the right —
    for the right knee ζ̄ (antero-posterior, the adduction axis), η (axial) and the paper's
    unbarred ζ (medio-lateral, the flexion axis).

    Example
    -------
    >>> from pipeline.model import load_model
    >>> km = load_model("subject01", geometry=False)
    >>> q = km.default_configuration()[None]
    >>> femur_angular_velocity(km, q, np.zeros((1, km.model.nv))).tolist()
    [[0.0, 0.0, 0.0]]
    """
    model, data = kmodel.model, scratch_data(kmodel)
    frame = kmodel.body_frame(kmodel.knee.femur_body)
    q, v = np.atleast_2d(q), np.atleast_2d(v)
    out = np.empty((len(q), 3))
    for k in range(len(q)):
        pin.forwardKinematics(model, data, q[k], v[k])
        out[k] = pin.getFrameVelocity(model, data, frame, pin.ReferenceFrame.LOCAL).angular
    return out


_SCRATCH = threading.local()  # per thread: [(a pin.Model, a pin.Data for it)], the newest first
_SCRATCH_MODELS = 8  # models whose data a thread keeps


def scratch_data(kmodel) -> pin.Data:
    """A ``pin.Data`` of ``kmodel`` for this thread, reused from call to call (creating one for a large
    model costs milliseconds); every user of it overwrites what it reads (forward kinematics first).
    One data serves every equal model (``pin.Model ==``: each trial's load of a model file is its own
    equal copy); the model is held with its data. Shared by the control stage, the contact arms, the
    leg senses and the foot check."""
    kept = getattr(_SCRATCH, "kept", None)
    if kept is None:
        kept = _SCRATCH.kept = []
    model = kmodel.model
    for index, (held, data) in enumerate(kept):
        if held is model or held == model:
            if index:
                kept.insert(0, kept.pop(index))
            return data
    kept.insert(0, (model, model.createData()))
    del kept[_SCRATCH_MODELS:]
    return kept[0][1]


def gyroscopic_rates(omega_femur: np.ndarray, side: str = "r", axes=None) -> tuple[np.ndarray, np.ndarray]:
    """(ω_η, ω_ζ) to feed Eq. 10's term (I_bη − I_bζ) ω_η ω_ζ, from the femur's angular velocity.

    ``omega_femur`` (N, 3) rad/s in a frame whose knee-frame axes are the rows of ``axes``
    (ζ̄ antero-posterior, η axial, ξ medio-lateral to the subject's right; default identity:
    OpenSim's segment axes x anterior, y proximal, z right, those of every model's knee frame
    at extension). Eq. 10 is Euler's equation about the adduction axis a, the frontal hinge's
    positive direction: I_a ω̇_a + (I_c − I_b) ω_b ω_c = M_a for a right-handed (a, b, c).
    With c = η and b = ζ = η × a it reads I ω̇ + (I_η − I_ζ) ω_ζ ω_η = M. Adduction of a right
    knee turns the tibia about +ζ̄, of a left knee (the mirror image) about −ζ̄: a = s ζ̄ with
    s = +1 (r) or −1 (l), so ζ = η × s ζ̄ = −s ξ, and

        ω_η = ω·η,   ω_ζ = −s ω·ξ    (right: −ω_z, left: +ω_z).

    Mirroring a motion maps the femur's (ω_x, ω_y, ω_z) to (−ω_x, −ω_y, ω_z) on the other leg,
    so the product ω_η ω_ζ, and the gyroscopic torque, are the same for mirrored knees.

    Example
    -------
    >>> w = np.array([[0.1, 2.0, 3.0]])
    >>> [float(x[0]) for x in gyroscopic_rates(w, "r")], [float(x[0]) for x in gyroscopic_rates(w, "l")]
    ([2.0, -3.0], [2.0, 3.0])
    """
    if side not in ("r", "l"):
        raise ValueError(f"side must be 'r' or 'l', not {side!r}")
    omega_femur = np.atleast_2d(np.asarray(omega_femur, dtype=float))
    axes = np.eye(3) if axes is None else np.asarray(axes, dtype=float)
    zeta_bar, eta = axes[0], axes[1]
    s = 1.0 if side == "r" else -1.0
    zeta = np.cross(eta, s * zeta_bar)  # = −s ξ for a right-handed knee frame
    return omega_femur @ eta, omega_femur @ zeta
