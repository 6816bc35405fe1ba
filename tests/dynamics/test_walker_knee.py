"""Walker-knee models (OpenSim's example3DWalking and the armless 18-muscle subject) against OpenSim 4.6.

The exact derivative of the kinematics gives an ID that differs from OpenSim's InverseDynamicsTool by
up to 0.7 % (rajagopal_walk) and 1.7 % (walk_armless) of a column's peak, on the legs and pelvis. The
cause is in Simbody: its CustomJoint (``MobilizedBody::FunctionBased``) adds to the knee's angular
acceleration the spare term δα = ω₃ × ω₂ when one coordinate drives rotations 2 and 3
(pipeline/model/simbody_term.py explains it from Simbody's ``buildHdot``). The pipeline adds the
term by default (``[dynamics] rotation_accelerations = "opensim"``) and then equals OpenSim's ID;
``"derivative"`` leaves it out. Evidence that it is Simbody's, none of it from our dynamics:

1. OpenSim's own tibia angular acceleration (``calcBodyAccelerationFromUDot``) is not the
   time derivative of OpenSim's own tibia angular velocity (central differences, h = 1e-5 s),
   while its femur's (a hip with one coordinate per rotation) is, to 1e-9;
2. the excess is exactly ω₃ × ω₂;
3. Pinocchio's tibia acceleration from our kinematics equals the finite differences of
   OpenSim's velocities;
4. adding the term to our RNEA reproduces OpenSim's ID on the whole trials to 2e-5 % of peak.
References: reference/<family>_fd_kinematics.npz and <family>_id46_6hz.sto
(reference/make_reference.py walker).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pipeline.model.simbody_term import spline_rotation_joints

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = Path(__file__).resolve().parent / "reference"
FAMILIES = {
    "rajagopal_walk": ("rajagopal_walk/subject_walk_scaled.osim", "rajagopal_walk/coordinates.sto",
                       "rajagopal_walk/grf_walk.xml"),
    "walk_armless": ("walk_armless/subject_walk_armless_18musc.osim",
                     "walk_armless/subject_walk_armless_coordinates.mot",
                     "walk_armless/subject_walk_armless_external_loads.xml"),
}


@pytest.fixture(scope="module", params=list(FAMILIES))
def family(request):
    from pipeline.model import load_model

    name = request.param
    return name, load_model(ROOT / "datasets" / FAMILIES[name][0], brace=False, geometry=False)


def fd_reference(name):
    with np.load(REFERENCE / f"{name}_fd_kinematics.npz") as data:
        return {k: data[k] for k in data.files}


def finite_differences(ref):
    h = float(ref["step"])
    return (ref["omega_plus"] - ref["omega_minus"]) / (2 * h), (ref["v_plus"] - ref["v_minus"]) / (2 * h)


def test_opensim_tibia_acceleration_is_not_the_derivative_of_its_velocity(family):
    name, _ = family
    ref = fd_reference(name)
    alpha_fd, a_fd = finite_differences(ref)
    bodies = list(ref["body_names"])
    scale = np.abs(alpha_fd).max()
    for body in ("tibia_r", "tibia_l"):
        b = bodies.index(body)
        assert np.abs(ref["alpha"][:, b] - alpha_fd[:, b]).max() > 1e-3 * scale, body
    for body in ("femur_r", "pelvis"):  # one coordinate per rotation: consistent
        b = bodies.index(body)
        assert np.abs(ref["alpha"][:, b] - alpha_fd[:, b]).max() < 1e-8 * scale, body
        assert np.abs(ref["a"][:, b] - a_fd[:, b]).max() < 1e-8 * np.abs(a_fd).max(), body


def _pinocchio_motion(km, ref, body):
    """Our ω, α (classical) of ``body`` in ground along the reference states: (T, 3) each, and
    the Simbody excess ω₃ × ω₂ of the knee above it."""
    q, v, a = km.configuration(dict(zip(ref["coordinate_names"], ref["q"].T)),
                               dict(zip(ref["coordinate_names"], ref["u"].T)),
                               dict(zip(ref["coordinate_names"], ref["udot"].T)))
    data = km.data()
    frame = km.body_frame(body)
    pairs = dict((j3, j2) for _, j2, j3 in spline_rotation_joints(km))
    omega, alpha, excess = [], [], []
    for qi, vi, ai in zip(q, v, a):
        pin.forwardKinematics(km.model, data, qi, vi, ai)
        pin.updateFramePlacements(km.model, data)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        omega.append(pin.getFrameVelocity(km.model, data, frame, world).angular)
        alpha.append(pin.getFrameClassicalAcceleration(km.model, data, frame, world).angular)
        j3 = next(j for j in km.model.supports[km.model.frames[frame].parentJoint] if j in pairs)
        pin.computeJointJacobians(km.model, data, qi)
        J = pin.getJointJacobian(km.model, data, j3, world)
        c2, c3 = km.model.idx_vs[pairs[j3]], km.model.idx_vs[j3]
        excess.append(np.cross(J[3:, c3] * vi[c3], J[3:, c2] * vi[c2]))
    return np.array(omega), np.array(alpha), np.array(excess)


# relative agreement of our body velocities with OpenSim's (measured: rajagopal_walk 2e-10;
# walk_armless 2.2e-6, the same small kinematic difference as its FK, see tests/model/test_fk_families.py)
KINEMATICS_TOL = {"rajagopal_walk": 1e-8, "walk_armless": 5e-6}


@pytest.mark.parametrize("body", ["tibia_r", "tibia_l"])
def test_pinocchio_is_the_derivative_and_opensim_adds_the_simbody_term(family, body):
    name, km = family
    ref = fd_reference(name)
    alpha_fd, _ = finite_differences(ref)
    b = list(ref["body_names"]).index(body)
    omega, alpha, excess = _pinocchio_motion(km, ref, body)
    scale = np.abs(alpha_fd[:, b]).max()
    tol = KINEMATICS_TOL[name]
    midpoint = (ref["omega_plus"][:, b] + ref["omega_minus"][:, b]) / 2  # ω(t) + O(h²)
    assert np.abs(omega - midpoint).max() < tol * np.abs(omega).max()  # the same kinematics
    assert np.abs(alpha - alpha_fd[:, b]).max() < 10 * tol * scale  # Pinocchio: the derivative
    assert np.abs(ref["alpha"][:, b] - alpha_fd[:, b] - excess).max() < 1e-7 * scale  # OpenSim: + ω₃ × ω₂
    assert np.abs(excess).max() > 1e-3 * scale


def read_coordinates(path: Path, km):
    """(time, names, values in rad / m) of a coordinates file, columns the model lacks dropped."""
    lines = path.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    in_degrees = any(line.replace(" ", "").lower() == "indegrees=yes" for line in lines[:end])
    names = [n.split("/")[-2] if n.startswith("/") else n for n in lines[end + 1].split("\t")]
    data = np.loadtxt(lines[end + 2:], ndmin=2)
    keep = [j for j, n in enumerate(names) if j > 0 and n in km.coordinate_names]
    values = data[:, keep]
    if in_degrees:
        rotational = dict(zip(km.coordinate_names, km.rotational))
        values = np.where([rotational[names[j]] for j in keep], np.deg2rad(values), values)
    return data[:, 0], [names[j] for j in keep], values


@pytest.fixture(scope="module")
def trial_id(family, sto_reader):
    """The family's ID as the pipeline computes it by default (Simbody's term added, as OpenSim) and
    with the exact derivative of the kinematics, and OpenSim 4.6's."""
    from pipeline.dynamics import DynamicsConfig, inverse_dynamics
    from pipeline.filtering import FilterConfig
    from pipeline.opensim.external_loads import read_external_loads
    from pipeline.trial import Trial

    name, km = family
    model_file, coordinates, loads = FAMILIES[name]
    time, names, values = read_coordinates(ROOT / "datasets" / coordinates, km)
    trial = Trial(name=name, time=time, coordinate_names=names, coordinates=values,
                  external_loads=read_external_loads(ROOT / "datasets" / loads), subject_mass=70.0,
                  subject_height=float("nan"))
    as_opensim = inverse_dynamics(trial, km, DynamicsConfig(filter=FilterConfig(cutoff_hz=6.0)))
    derivative = inverse_dynamics(trial, km, DynamicsConfig(filter=FilterConfig(cutoff_hz=6.0),
                                                            rotation_accelerations="derivative"))
    return name, derivative, as_opensim, sto_reader(REFERENCE / f"{name}_id46_6hz.sto")


def percent_of_peak(result, reference):
    t, names, ref = reference
    out = {}
    for j, name in enumerate(names):
        ours = np.interp(t, result.time, result.force(name))
        out[name] = 100 * float(np.abs(ours - ref[:, j]).max() / max(np.abs(ref[:, j]).max(), 1.0))
    return out


MEASURED_RAW = {"rajagopal_walk": 0.71, "walk_armless": 1.74}  # % of peak, worst column (knee / hip_flexion_l)


def test_id_differs_from_opensim_by_the_simbody_term_only(trial_id):
    """The exact derivative differs from OpenSim by up to 1.7 % of a peak; with Simbody's term (the
    default) the pipeline's ID is OpenSim's (measured 5.2e-7 % on rajagopal_walk)."""
    name, result, emulated, reference = trial_id
    raw = percent_of_peak(result, reference)
    worst = max(raw, key=raw.get)
    assert 0.1 < raw[worst] < 1.05 * MEASURED_RAW[name], f"{name}: {worst} {raw[worst]:.3f} %"
    fixed = percent_of_peak(emulated, reference)
    worst = max(fixed, key=fixed.get)
    assert fixed[worst] < 2e-3, f"{name}: with Simbody's term still {worst} {fixed[worst]:.2e} %"


def test_upper_body_and_patella_match_opensim_without_any_term(trial_id):
    name, result, _, reference = trial_id
    raw = percent_of_peak(result, reference)
    untouched = [c for c in raw if c.startswith(("lumbar", "arm_", "elbow", "pro_sup", "wrist")) or "_beta" in c]
    assert untouched and max(raw[c] for c in untouched) < 1e-3  # measured 2e-8 % and 2.1e-4 %


@pytest.mark.parametrize("case", ["6hz", "nofilter"])
def test_lenhart2015_left_leg_difference_is_the_same_term(case, sto_reader):
    # lenhart2015's left knee, ankle, subtalar and mtp are one-coordinate CustomJoints whose
    # rotations 2 and 3 are splines: the same Simbody term explains its 0.27 % (README).
    from pipeline.datasets import load_shipped_trial
    from pipeline.dynamics import DynamicsConfig, inverse_dynamics
    from pipeline.filtering import FilterConfig
    from pipeline.model import load_model

    km = load_model("lenhart2015", geometry=False)
    trial = load_shipped_trial("lenhart2015_overground17",
                               model_coordinates=dict(zip(km.coordinate_names, map(bool, km.rotational))))
    filtered = FilterConfig(cutoff_hz=6.0 if case == "6hz" else -1.0)
    as_opensim = inverse_dynamics(trial, km, DynamicsConfig(filter=filtered, start_time=1.26, end_time=2.32))
    derivative = inverse_dynamics(trial, km, DynamicsConfig(filter=filtered, start_time=1.26, end_time=2.32,
                                                            rotation_accelerations="derivative"))
    reference = sto_reader(REFERENCE / f"lenhart2015_id46_{case}.sto")
    raw, fixed = percent_of_peak(derivative, reference), percent_of_peak(as_opensim, reference)
    assert max(raw.values()) > 0.1
    worst = max(fixed, key=fixed.get)
    assert fixed[worst] < 1e-3, f"{worst}: {fixed[worst]:.2e} %"
