"""The extra angular acceleration Simbody gives a one-coordinate CustomJoint, for OpenSim-identical ID.

OpenSim's CustomJoint is Simbody's ``MobilizedBody::FunctionBased``. Its angular velocity is
ω = W F_q u with W = [a₁, R₁a₂, R₁R₂a₃] (the rotation axes, each after the rotations before
it) and F_q the partial derivatives of the three rotation functions; its acceleration adds
Ḣu with Ẇ = [0, V₁ × R₁a₂, V₂ × R₁R₂a₃] (``FunctionBasedImpl::CacheInfo::buildHdot``,
Simbody ``MobilizedBodyImpl.h``). V₁ and V₂ are the angular velocities of the mobilities before
the column (u with u₂…u_N, resp. u₃…u_N, zeroed): exact when mobility k drives rotation k (a hip:
three coordinates, one per rotation). With ONE mobility driving all three rotations (a walker
knee: rotations 2 and 3 are splines of the flexion angle, as in the Rajagopal, OpenCap and
AddBiomechanics models) nothing is zeroed: V₁ = V₂ = ω₁ + ω₂ + ω₃, the whole angular velocity,
where the derivative of R₁a₂ needs ω₁ alone and that of R₁R₂a₃ needs ω₁ + ω₂. The spare terms
leave one: Simbody's angular acceleration of the child exceeds the time derivative of its own
angular velocity by

    δα = ω₃ × ω₂        (ω_k = rate of rotation k times its axis, in ground, rad/s)

and the linear acceleration of the joint's origin is unchanged (the translations come first).
The pipeline's kinematics are the exact derivatives; ``[dynamics] rotation_accelerations =
"opensim"`` (the default) adds δα through the three rotation joints' accelerations, so that the
generalized forces and the knee loads are those OpenSim's InverseDynamicsTool and JointReaction
compute (tests/dynamics/test_walker_knee.py: to 2e-3 % of each column's peak, against 0.7–1.7 %
without). A joint with two or more coordinates, or without three moving rotations, gets nothing.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def spline_rotation_joints(kmodel) -> list[tuple[int, int, int]]:
    """Pinocchio ids (rotation 1, rotation 2, rotation 3) of every one-coordinate CustomJoint whose
    three rotations all move with its coordinate and whose rotations 2 and 3 are functions of it
    (sidecar ``coupled`` axes): the joints Simbody gives the extra δα = ω₃ × ω₂."""
    sidecar = getattr(kmodel, "sidecar", None) or {}
    model = kmodel.model
    found = []
    for osim_joint in sorted({c["osim_joint"] for c in sidecar.get("coupled", [])}):
        coordinates = [c for c in sidecar.get("coordinates", []) if c.get("osim_joint") == osim_joint]
        coupled = {c["axis_name"]: c["joint"] for c in sidecar["coupled"]
                   if c["osim_joint"] == osim_joint and c["kind"] == "rotation"}
        if len(coordinates) != 1 or not {"rotation2", "rotation3"} <= set(coupled):
            continue
        first = coupled.get("rotation1", coordinates[0].get("pinocchio_joint", coordinates[0]["name"]))
        names = [first, coupled["rotation2"], coupled["rotation3"]]
        if not all(model.existJointName(n) for n in names):
            continue
        ids = [model.getJointId(n) for n in names]
        if all(_revolute_axis(model.joints[k]) is not None for k in ids) and ids[0] in model.supports[ids[2]]:
            found.append(tuple(ids))
    return found


_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


def _revolute_axis(joint) -> np.ndarray | None:
    """The unit axis of a one-angle revolute joint in its own frame; None for other joint types."""
    name = joint.shortname()
    if name in _AXES:
        return np.array(_AXES[name])
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    return None


def _rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angle`` (N,) rad about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    return c * np.eye(3) + s * k + (1.0 - c) * np.outer(axis, axis)


def simbody_extra_accelerations(kmodel, q: np.ndarray, v: np.ndarray, joints=None) -> np.ndarray:
    """(N, nv) joint accelerations δa that give each joint of :func:`spline_rotation_joints` the
    child angular acceleration δα = ω₃ × ω₂ (rad/s²) with no linear acceleration of its origin;
    ``q`` (N, nq), ``v`` (N, nv) Pinocchio configurations and velocities. Zero for other models.

    Everything in the frame of rotation 1 (after its own turn), where the three axes are a₁,
    P₂a₂ and P₂R(a₂, q₂)P₃a₃ (P: the joints' fixed placements): only rotation 2's angle enters,
    and δα is the same vector in any frame's components once the axes are.

    Example
    -------
    >>> from pipeline.model import load_model
    >>> km = load_model("subject01", brace=False, geometry=False)  # a 1-DOF knee: no such joint
    >>> q, v, _ = km.configuration(np.zeros((2, len(km.coordinate_names))))
    >>> float(np.abs(simbody_extra_accelerations(km, q, v + 1.0)).max())
    0.0
    """
    model = kmodel.model
    joints = spline_rotation_joints(kmodel) if joints is None else joints
    extra = np.zeros((len(q), model.nv))
    for r1, r2, r3 in joints:
        a1, a2, a3 = (_revolute_axis(model.joints[k]) for k in (r1, r2, r3))
        p2, p3 = model.jointPlacements[r2].rotation, model.jointPlacements[r3].rotation
        column2 = p2 @ a2
        column3 = np.einsum("ij,njk,k->ni", p2, _rotations(a2, q[:, model.idx_qs[r2]]), p3 @ a3)
        cols = [model.idx_vs[k] for k in (r1, r2, r3)]
        omega2, omega3 = column2[None] * v[:, [cols[1]]], column3 * v[:, [cols[2]]]
        axes = np.stack([np.broadcast_to(a1, column3.shape), np.broadcast_to(column2, column3.shape), column3], axis=2)
        extra[:, cols] += np.linalg.solve(axes, np.cross(omega3, omega2)[..., None])[..., 0]
    return extra
