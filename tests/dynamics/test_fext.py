"""Ground wrenches → Pinocchio fext, checked on closed-form single-body cases."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.dynamics import external_wrenches_to_fext, natural_cubic, wrench_about_origin

G = 9.81


def one_body(mass=2.0, com=(0.3, 0.0, 0.0), joint=pin.JointModelRZ(), at=(1.0, 0.0, 0.0)):
    """A body on one joint placed at ``at`` in the world, its COM at ``com`` in the joint frame."""
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -G, 0.0]), np.zeros(3))  # Y up, like OpenSim
    j = model.addJoint(0, joint, pin.SE3(np.eye(3), np.array(at)), "j")
    model.appendBodyToJoint(j, pin.Inertia(mass, np.array(com), np.eye(3) * 0.01), pin.SE3.Identity())
    return model, j


def static_tau(model, j, q, wrench):
    data = model.createData()
    fext = external_wrenches_to_fext(model, data, q, [(j, wrench)])
    return pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv), fext), data


def test_vertical_force_at_offset():
    """Revolute z at x = 1; F = +Fy at x = 1 + d: the joint holds m g c − d·Fy."""
    mass, c, d, fy = 2.0, 0.3, 0.25, 40.0
    model, j = one_body(mass, (c, 0, 0))
    w = wrench_about_origin([[0, fy, 0]], [[1.0 + d, 0.7, 0.0]], [[0, 0, 0]])[0]  # height of r is irrelevant
    tau, _ = static_tau(model, j, np.zeros(1), w)
    assert tau[0] == pytest.approx(mass * G * c - d * fy, abs=1e-12)


def test_free_torque_and_rotated_joint():
    """Joint turned by q = 90°: the COM lies above the axis (no gravity moment); T_z adds −T_z."""
    model, j = one_body(2.0, (0.3, 0, 0))
    w = wrench_about_origin([[0, 0, 0]], [[5.0, 5.0, 0]], [[0, 0, 7.0]])[0]
    tau, _ = static_tau(model, j, np.array([np.pi / 2]), w)
    assert tau[0] == pytest.approx(-7.0, abs=1e-12)


def test_prismatic_pushed_along_axis():
    """Prismatic y joint: an upward push F reduces the required force m g − F, wherever it acts."""
    model, j = one_body(3.0, (0.1, 0, 0), pin.JointModelPY())
    w = wrench_about_origin([[0, 12.0, 0]], [[3.0, -2.0, 1.0]], [[0, 0, 0]])[0]
    tau, data = static_tau(model, j, np.array([0.4]), w)
    assert tau[0] == pytest.approx(3.0 * G - 12.0, abs=1e-12)
    # the transmitted wrench from the world: holds the weight minus the push, in the joint frame
    np.testing.assert_allclose(data.f[j].linear, [0, 3.0 * G - 12.0, 0], atol=1e-12)


def test_fext_is_in_joint_frame():
    """f_local = oMi⁻¹ f_world: a world +x force on a joint rotated 90° about z is −y locally."""
    model, j = one_body(1.0, (0, 0, 0), pin.JointModelRZ(), (0, 0, 0))
    data = model.createData()
    fext = external_wrenches_to_fext(model, data, np.array([np.pi / 2]), [(j, np.array([1.0, 0, 0, 0, 0, 0]))])
    np.testing.assert_allclose(fext[j].linear, [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(fext[0].vector, 0)


def test_grf_interpolation_is_natural_cubic():
    t = np.linspace(0, 1, 11)
    y = np.stack([t**3, np.sin(t)], axis=1)
    from scipy.interpolate import CubicSpline

    at = np.array([0.05, 0.55, 0.97])
    np.testing.assert_allclose(natural_cubic(t, y, at), CubicSpline(t, y, bc_type="natural")(at))
    np.testing.assert_allclose(natural_cubic(t[:3], y[:3], [0.05]), [[0.5 * 0.001, 0.5 * np.sin(0.1)]])


@pytest.mark.parametrize("n", [5, 260])  # the per-frame path, and the batched one from BATCH_FROM_FRAMES frames on
def test_batched_loads_equal_rnea_with_fext(kmodel, n):
    """run_rnea (batched kinematics, τ −= Jᵀw, corrected data.f) and the per-frame reference
    run_rnea_per_frame (one joint-Jacobian call per frame) equal Pinocchio's RNEA with the converted fext."""
    from pipeline.dynamics import BATCH_FROM_FRAMES, GroundWrench, run_rnea, run_rnea_per_frame

    assert 5 < BATCH_FROM_FRAMES <= 260
    model = kmodel.model
    rng = np.random.default_rng(0)
    coords = rng.uniform(-0.5, 0.5, (n, len(kmodel.coordinate_names)))
    q, v, a = kmodel.configuration(coords, rng.normal(size=coords.shape), rng.normal(size=coords.shape))
    loads = [
        GroundWrench(b, model.frames[kmodel.body_frame(b)].parentJoint, rng.normal(scale=100, size=(n, 6)))
        for b in ("calcn_r", "calcn_l", "tibia_r")
    ]
    knee = model.frames[kmodel.body_frame("tibia_r")].parentJoint
    hip = model.frames[kmodel.body_frame("femur_r")].parentJoint
    tau, f, placements = run_rnea(kmodel, q, v, a, loads, [knee, hip])
    tau_alone, _, _ = run_rnea(kmodel, q, v, a, loads, [])  # no data.f wanted: the batched RNEA
    reference = run_rnea_per_frame(kmodel, q, v, a, loads, [knee, hip])
    data = model.createData()
    for i in range(n):
        fext = external_wrenches_to_fext(model, data, q[i], [(w.joint, w.wrench[i]) for w in loads])
        expected = pin.rnea(model, data, q[i], v[i], a[i], fext)
        for result in (tau, tau_alone, reference[0]):
            np.testing.assert_allclose(result[i], expected, rtol=1e-12, atol=1e-9)
        for j in (knee, hip):
            for forces, oMi in ((f, placements), reference[1:]):
                np.testing.assert_allclose(forces[j][i], data.f[j].vector, rtol=1e-12, atol=1e-9)
                np.testing.assert_allclose(oMi[j][0][i], data.oMi[j].rotation, atol=1e-12)
                np.testing.assert_allclose(oMi[j][1][i], data.oMi[j].translation, atol=1e-12)


def test_joint_types_outside_the_batched_kinematics_take_the_per_frame_path():
    """A spherical joint (not one-DOF): run_rnea falls back to one RNEA + Jacobian per frame, same τ as fext."""
    from types import SimpleNamespace

    from pipeline.dynamics import GroundWrench, run_rnea

    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -G, 0.0]), np.zeros(3))
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.1, 0.9, 0.0])), "hinge")
    model.appendBodyToJoint(j1, pin.Inertia(3.0, np.array([0.0, -0.2, 0.0]), np.eye(3) * 0.02), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelSpherical(), pin.SE3(np.eye(3), np.array([0.0, -0.4, 0.0])), "ball")
    model.appendBodyToJoint(j2, pin.Inertia(2.0, np.array([0.0, -0.2, 0.05]), np.eye(3) * 0.01), pin.SE3.Identity())
    rng = np.random.default_rng(1)
    n = 300
    q = np.stack([pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) for _ in range(n)])
    v, a = rng.normal(size=(n, model.nv)), rng.normal(size=(n, model.nv))
    load = GroundWrench("shank", j2, rng.normal(scale=50, size=(n, 6)))
    tau, f, _ = run_rnea(SimpleNamespace(model=model), q, v, a, [load], [j1])
    data = model.createData()
    for i in range(0, n, 7):
        fext = external_wrenches_to_fext(model, data, q[i], [(j2, load.wrench[i])])
        np.testing.assert_allclose(tau[i], pin.rnea(model, data, q[i], v[i], a[i], fext), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(f[j1][i], data.f[j1].vector, rtol=1e-12, atol=1e-9)


def test_grf_spline_of_a_window_equals_the_spline_through_every_sample():
    """natural_cubic_window (the samples spanning the points plus GRF_MARGIN either side, all
    columns in one solve per block of GRF_BLOCK samples) equals the natural cubic spline through every sample of a long, uneven
    600 Hz record, solved column by column with scipy: the truncation changes nothing above
    rounding."""
    from scipy.interpolate import CubicSpline

    from pipeline.dynamics import GRF_BLOCK, GRF_MARGIN, natural_cubic_window

    rng = np.random.default_rng(3)
    n = 12_000
    t = np.cumsum(rng.uniform(0.5, 1.5, n)) / 600.0
    force = np.cumsum(rng.normal(size=(n, 3)), axis=0) * 10.0 + 700.0
    point = np.sin(t[:, None] * [1.0, 2.0, 3.0])
    at = np.sort(rng.uniform(t[3000], t[9000], 1500))
    got = natural_cubic_window(t, [force, point], at)
    assert np.searchsorted(t, at[0]) - GRF_MARGIN > 0  # the window is truncated
    assert np.searchsorted(t, at[-1]) - np.searchsorted(t, at[0]) > GRF_BLOCK  # and solved in blocks
    ref_f, ref_p = CubicSpline(t, force, bc_type="natural")(at), CubicSpline(t, point, bc_type="natural")(at)
    np.testing.assert_allclose(got[:, :3], ref_f, rtol=1e-13, atol=1e-12 * np.abs(force).max())
    np.testing.assert_allclose(got[:, 3:], ref_p, rtol=1e-13, atol=1e-13)
    whole = natural_cubic(t, np.hstack([force, point]), at)
    np.testing.assert_allclose(got, whole, rtol=1e-13, atol=1e-12 * np.abs(force).max())


def test_grf_spline_at_its_knots_is_the_samples_and_off_them_is_not():
    """At the sample times (kinematic frames on GRF samples) the spline's value is the sample,
    exactly (no solve); half a sample off, it is the cubic between them (scipy's CubicSpline)."""
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(5)
    t = np.arange(600) / 600.0
    y = rng.normal(size=(600, 4))
    at = t[::10]
    assert np.array_equal(natural_cubic(t, y, at), y[::10])
    off = at[:-1] + 0.5 / 600.0
    got = natural_cubic(t, y, off)
    np.testing.assert_allclose(got, CubicSpline(t, y, bc_type="natural")(off), rtol=1e-12, atol=1e-12)
    assert np.abs(got - y[:-10:10]).max() > 0.1  # not the samples


def test_batched_kinematics_of_unaligned_axes_and_rotated_placements():
    """joint_placements (aligned joint frames, one rotation about a coordinate axis each) equals
    Pinocchio's forward kinematics on a chain of unaligned revolute and prismatic joints whose
    placements rotate, and the ground-load torques equal Jᵀw from Pinocchio's Jacobians."""
    from types import SimpleNamespace

    from pipeline.dynamics import GroundWrench, _resources_for, joint_placements, run_rnea

    rng = np.random.default_rng(7)
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -G, 0.0]), np.zeros(3))
    parent = 0
    kinds = [pin.JointModelRevoluteUnaligned, pin.JointModelPrismaticUnaligned, pin.JointModelRY,
             pin.JointModelRevoluteUnaligned, pin.JointModelPX, pin.JointModelRevoluteUnaligned]
    for k, kind in enumerate(kinds):
        if kind in (pin.JointModelRevoluteUnaligned, pin.JointModelPrismaticUnaligned):
            axis = rng.normal(size=3)
            joint = kind(axis / np.linalg.norm(axis))
        else:
            joint = kind()
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.3)
        parent = model.addJoint(parent, joint, placement, f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    n = 300
    q = rng.uniform(-1.5, 1.5, (n, model.nq))
    v, a = rng.normal(size=(n, model.nv)), rng.normal(size=(n, model.nv))
    joints = list(range(1, model.njoints))
    placements = joint_placements(_resources_for(model), q, joints)
    data = model.createData()
    load = GroundWrench("tip", joints[-1], rng.normal(scale=50, size=(n, 6)))
    tau, _, _ = run_rnea(SimpleNamespace(model=model), q, v, a, [load], [])
    for i in range(0, n, 11):
        pin.forwardKinematics(model, data, q[i])
        for j in joints:
            np.testing.assert_allclose(placements[j][0][i], data.oMi[j].rotation, atol=1e-12)
            np.testing.assert_allclose(placements[j][1][i], data.oMi[j].translation, atol=1e-12)
        fext = external_wrenches_to_fext(model, data, q[i], [(load.joint, load.wrench[i])])
        np.testing.assert_allclose(tau[i], pin.rnea(model, data, q[i], v[i], a[i], fext), rtol=1e-12, atol=1e-9)


def _threads_in_child(queue):
    from pipeline.dynamics import rnea_threads

    queue.put(rnea_threads(10_000))


def test_rnea_threads_two_only_for_a_long_trial_in_a_main_process_and_the_same_torques(kmodel, monkeypatch):
    """Two threads for ≥ PARALLEL_FROM_FRAMES frames in the main thread of a main process with two
    CPUs, one of them idle; one for a short trial, on a busy machine, in another thread or in a
    pool worker (a batch worker has one core); RNEA_THREADS fixes it. Both give the same τ to
    the bit (each frame is computed alone)."""
    import multiprocessing
    import os
    import threading

    from pipeline import dynamics
    from pipeline.dynamics import PARALLEL_FROM_FRAMES, _resources_for, rnea_threads

    cpus = len(os.sched_getaffinity(0))
    monkeypatch.setattr(os, "getloadavg", lambda: (1.0, 1.0, 1.0))  # this process alone
    assert rnea_threads(PARALLEL_FROM_FRAMES) == (2 if cpus >= 2 else 1)
    assert rnea_threads(PARALLEL_FROM_FRAMES - 1) == 1
    monkeypatch.setattr(os, "getloadavg", lambda: (float(cpus), 1.0, 1.0))  # every CPU busy
    assert rnea_threads(PARALLEL_FROM_FRAMES) == 1
    monkeypatch.setattr(os, "getloadavg", lambda: (1.0, 1.0, 1.0))
    seen = []
    worker = threading.Thread(target=lambda: seen.append(rnea_threads(10_000)))
    worker.start()
    worker.join()
    assert seen == [1]
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_threads_in_child, args=(queue,))
    child.start()
    assert queue.get(timeout=30) == 1
    child.join()
    saved = dynamics.RNEA_THREADS
    try:
        dynamics.RNEA_THREADS = 1
        assert rnea_threads(10_000) == 1
    finally:
        dynamics.RNEA_THREADS = saved
    rng = np.random.default_rng(2)
    coords = rng.uniform(-0.5, 0.5, (3000, len(kmodel.coordinate_names)))
    q, v, a = kmodel.configuration(coords, rng.normal(size=coords.shape), rng.normal(size=coords.shape))
    res = _resources_for(kmodel.model)
    one, both = res.rnea_batch(q, v, a, 1), res.rnea_batch(q, v, a, 2)
    assert np.array_equal(one, both)
    data = kmodel.model.createData()
    for i in (0, 1499, 2999):
        np.testing.assert_allclose(both[i], pin.rnea(kmodel.model, data, q[i], v[i], a[i]), rtol=1e-13, atol=1e-10)
