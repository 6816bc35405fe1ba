"""Inverse dynamics of subject01 walk1 (Gait2354) against OpenSim 4.6's InverseDynamicsTool.

Acceptance: every generalized force's RMS difference over 0.4–1.6 s is within 2e-7 % of the
column's peak magnitude (a peak under 5 N·m, or N, is judged against 5); measured 6.1e-8 %
against OpenSim's output written at full precision (tests/dynamics/reference). The shipped
datasets/subject01 file has eight significant digits: 3e-6 % against it.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.dynamics import write_id_sto

TOLERANCE = 2e-9  # of the peak (README: 6.1e-8 % measured)
PEAK_FLOOR = 5.0  # N·m or N


COLUMNS = [  # OpenSim's ID columns (id_6hz.sto), in its multibody-tree order
    "pelvis_tilt_moment", "pelvis_list_moment", "pelvis_rotation_moment", "pelvis_tx_force",
    "pelvis_ty_force", "pelvis_tz_force", "hip_flexion_r_moment", "hip_adduction_r_moment",
    "hip_rotation_r_moment", "hip_flexion_l_moment", "hip_adduction_l_moment",
    "hip_rotation_l_moment", "lumbar_extension_moment", "lumbar_bending_moment",
    "lumbar_rotation_moment", "knee_angle_r_moment", "knee_angle_l_moment", "ankle_angle_r_moment",
    "ankle_angle_l_moment", "subtalar_angle_r_moment", "subtalar_angle_l_moment",
    "mtp_angle_r_moment", "mtp_angle_l_moment",
]


def column_errors(result, reference):
    """{column: RMS difference / max(peak, 5)} against OpenSim, interpolating on time."""
    t_ref, names, ref = reference
    errors = {}
    for j, name in enumerate(names):
        ours = np.interp(t_ref, result.time, result.force(name))
        scale = max(np.abs(ref[:, j]).max(), PEAK_FLOOR)
        errors[name] = float(np.sqrt(np.mean((ours - ref[:, j]) ** 2)) / scale)
    return errors


@pytest.mark.parametrize("case", ["6hz", "nofilter"])
@pytest.mark.parametrize("column", COLUMNS)
def test_generalized_force_matches_opensim(id_results, opensim_id, case, column):
    assert opensim_id[case][1] == COLUMNS
    error = column_errors(id_results[case], opensim_id[case])[column]
    assert error < TOLERANCE, f"{column} ({case}): RMS error {100 * error:.3f} % of peak"


def test_time_stamps_are_opensims(id_results, opensim_id):
    for case in ("6hz", "nofilter"):
        t_ref = opensim_id[case][0]
        np.testing.assert_allclose(id_results[case].time, t_ref, atol=5e-9)  # the file has 8 decimals


def test_results_record_the_filter(id_results):
    assert id_results["6hz"].settings["filter"]["cutoff_hz"] == 6.0
    assert id_results["nofilter"].settings["filter"]["filter"] == "none"


def test_knee_loads_are_consistent(id_results):
    """Knee and hip loads: shapes, units, frames and the signs of stance (right knee)."""
    r = id_results["6hz"]
    assert r.kam.shape == r.time.shape and np.all(np.isfinite(r.kam))
    np.testing.assert_allclose(r.kam_per_kg * r.subject_mass, r.kam)
    # ground and tibia expressions of the same wrench have the same magnitude
    np.testing.assert_allclose(np.linalg.norm(r.f_knee_ground, axis=1), np.linalg.norm(r.f_knee_tibia, axis=1))
    np.testing.assert_allclose(np.linalg.norm(r.n_knee_ground, axis=1), np.linalg.norm(r.n_knee_tibia, axis=1))
    # mid stance: the femur pushes the tibia (and the pelvis the femur) down with about body weight
    stance = (r.time > 0.75) & (r.time < 0.9)
    assert np.all(r.f_knee_ground[stance, 1] < -0.5 * r.subject_mass * 9.8)
    assert np.all(r.f_hip_ground[stance, 1] < -0.5 * r.subject_mass * 9.8)
    # an internal knee extensor moment (external flexion) in loading response, flexor at push-off
    np.testing.assert_allclose(r.kfm, r.n_knee_tibia[:, 2])
    assert r.kfm[(r.time > 0.75) & (r.time < 0.85)].max() > 20 and r.kfm[(r.time > 1.15) & (r.time < 1.25)].min() < -20
    # external adduction moment positive in mid stance (medial loading), ~0.2–0.6 N·m/kg
    assert 0.1 < r.kam_per_kg[stance].max() < 1.0


def test_write_id_sto_round_trips(id_results, sto_reader, tmp_path):
    r = id_results["6hz"]
    path = write_id_sto(tmp_path / "inverse_dynamics.sto", r)
    head = path.read_text().splitlines()[:6]
    assert head == ["Inverse Dynamics Generalized Forces", "version=1", f"nRows={len(r.time)}",
                    f"nColumns={len(r.force_names) + 1}", "inDegrees=no", "endheader"]
    t, names, data = sto_reader(path)
    assert names == r.force_names
    np.testing.assert_allclose(data, r.generalized_forces, atol=5e-9)


def test_kam_is_minus_the_frontal_dof_force(trial, kmodel):
    """subject01's added knee_adduction_r DOF (about tibia x, at 0) carries −KAM: an independent path."""
    from pipeline.dynamics import DynamicsConfig, inverse_dynamics, resample_loads, run_rnea

    r = inverse_dynamics(trial, kmodel, DynamicsConfig(start_time=0.4, end_time=1.6))
    q, v, a = kmodel.configuration(r.q, r.qd, r.qdd)
    tau, _, _ = run_rnea(kmodel, q, v, a, resample_loads(trial.external_loads, r.time, kmodel), [])
    frontal = kmodel.coordinate_forces(tau, q, include_added=True)[:, kmodel.dof_names.index("knee_adduction_r")]
    np.testing.assert_allclose(-frontal, r.kam, atol=1e-9)


def test_long_trial_fast_paths_equal_the_per_frame_whole_series_computation(trial, kmodel, monkeypatch):
    """An 876-frame trial (the shipped one ×12, GRF at 600 Hz): the stage's batched paths — one
    C++ RNEA call, batched kinematics, the GRF splined over the window, the coordinates filtered only
    where the window needs them — give the same generalized forces, knee/hip loads and KAM as
    one RNEA + Jacobian per frame, one GRF spline and OpenSim's whole padded series (≤ 1e-10
    of each column's peak; measured 1e-14)."""
    from pipeline import dynamics, filtering
    from pipeline.dynamics import DynamicsConfig, generalized_forces, inverse_dynamics, natural_cubic
    from pipeline.trial import ExternalLoad, Trial

    reps, per = 12, 10
    dt = float(np.mean(np.diff(trial.time)))
    n = reps * len(trial.time)
    fine = trial.time[0] + (dt / per) * np.arange(len(trial.time) * per)
    loads = []
    for load in trial.external_loads:
        at = lambda x: np.tile(natural_cubic(load.time, x, np.clip(fine, load.time[0], load.time[-1])), (reps, 1))  # noqa: E731
        loads.append(ExternalLoad(load.name, load.body, trial.time[0] + (dt / per) * np.arange(n * per),
                                  at(load.force), at(load.point), at(load.torque)))
    long = Trial("long", trial.time[0] + dt * np.arange(n), list(trial.coordinate_names),
                 np.tile(trial.coordinates, (reps, 1)), loads, trial.subject_mass, trial.subject_height)
    cfg = DynamicsConfig(start_time=float(long.time[100]), end_time=float(long.time[-100]))
    fast, fast_id = inverse_dynamics(long, kmodel, cfg), generalized_forces(long, kmodel, cfg)[2]
    monkeypatch.setattr(dynamics, "run_rnea", dynamics.run_rnea_per_frame)
    monkeypatch.setattr(dynamics, "GRF_MARGIN", 10**9)  # the spline through every GRF sample
    monkeypatch.setattr(filtering, "SPLINE_MARGIN", 10**9)  # the whole padded series
    slow, slow_id = inverse_dynamics(long, kmodel, cfg), generalized_forces(long, kmodel, cfg)[2]
    np.testing.assert_array_equal(fast.time, slow.time)
    for name in ("generalized_forces", "f_knee_tibia", "n_knee_tibia", "n_knee_ground", "f_hip_ground", "n_hip_femur",
                 "kam", "kfm", "qdd"):
        got, ref = getattr(fast, name), getattr(slow, name)
        assert np.max(np.abs(got - ref) / np.maximum(np.abs(ref).max(axis=0), 1e-3)) < 1e-10, name
    assert np.max(np.abs(fast_id - slow_id) / np.abs(slow_id).max(axis=0)) < 1e-10
