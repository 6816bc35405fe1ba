"""Simbody's velocity-dependent acceleration of a one-coordinate CustomJoint, reproduced.

OpenSim's CustomJoint is Simbody's ``MobilizedBody::FunctionBased``. Its angular velocity is
ω = W F_q u with W = [a₁, R₁a₂, R₁R₂a₃] (the rotation axes, each after the rotations before
it) and F_q the partial derivatives of the three rotation functions; its acceleration adds
Ḣu with Ẇ = [0, V₁ × R₁a₂, V₂ × R₁R₂a₃] (``FunctionBasedImpl::CacheInfo::buildHdot``,
Simbody ``MobilizedBodyImpl.h``). V₁ and V₂ are the angular velocities from the mobilities
before the column (u with u₂…u_N, resp. u₃, zeroed): exact when mobility k drives rotation k
(a hip: three coordinates, one per rotation). With one mobility driving all three rotations
(a walker knee, a JAM knee: rotations 2 and 3 are functions of the flexion angle) nothing is
zeroed and V₁ = V₂ = ω₁ + ω₂ + ω₃, the *whole* angular velocity, where the derivative of
R₁a₂ needs ω₁ alone and that of R₁R₂a₃ needs ω₁ + ω₂. Crossed with their columns the spare
terms leave one: Simbody's angular acceleration of the child exceeds the time derivative of
its own angular velocity by

    δα = ω₃ × ω₂        (ω_k = rate of rotation k times its axis, in ground)

and its linear acceleration of the joint's child-frame origin is unchanged. This module
adds that term to a Pinocchio configuration's accelerations: it is not used by the pipeline,
only by the tests that show OpenSim's difference is exactly this term.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def spline_rotation_pairs(kmodel) -> list[tuple[int, int]]:
    """(rotation2 joint, rotation3 joint) Pinocchio ids of every one-coordinate CustomJoint
    whose rotations 2 and 3 both vary with the coordinate (sidecar ``coupled`` axis names)."""
    model, pairs = kmodel.model, []
    joints = {c["osim_joint"] for c in kmodel.sidecar["coupled"]}
    for osim_joint in sorted(joints):
        coords = {c["coordinate"] for c in kmodel.sidecar["coupled"] if c["osim_joint"] == osim_joint}
        if len(coords) != 1:
            continue
        labels = {c["axis_name"]: c["joint"] for c in kmodel.sidecar["coupled"] if c["osim_joint"] == osim_joint}
        if "rotation2" in labels and "rotation3" in labels:
            pairs.append((model.getJointId(labels["rotation2"]), model.getJointId(labels["rotation3"])))
    return pairs


def simbody_generalized_force_shift(kmodel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, nv) Δτ = M(q) δa: the generalized forces the spare δα = ω₃ × ω₂ adds (see module).

    δa are the accelerations of the joint's three rotation joints that give the child the
    angular acceleration δα with no linear acceleration of their common origin.
    """
    model = kmodel.model
    data = model.createData()
    pairs = spline_rotation_pairs(kmodel)
    out = np.zeros((len(q), model.nv))
    for i, (qi, vi) in enumerate(zip(q, v)):
        pin.computeJointJacobians(model, data, qi)
        M = pin.crba(model, data, qi)
        M = np.triu(M) + np.triu(M, 1).T
        da = np.zeros(model.nv)
        for j2, j3 in pairs:
            J = pin.getJointJacobian(model, data, j3, pin.LOCAL_WORLD_ALIGNED)
            c2, c3 = model.idx_vs[j2], model.idx_vs[j3]
            w2, w3 = J[3:, c2] * vi[c2], J[3:, c3] * vi[c3]
            dalpha = np.cross(w3, w2)
            chain = [k for k in model.supports[j3] if model.joints[k].nv == 1 and k > 0][-3:]  # rotations 1..3
            cols = [model.idx_vs[k] for k in chain]
            da[cols] += np.linalg.solve(J[3:, cols], dalpha)
            # the three rotation joints share their origin: J[:3, cols] is zero there
        out[i] = M @ da
    return out
