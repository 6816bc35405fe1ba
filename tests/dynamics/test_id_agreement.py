"""A user's own inverse-dynamics file (``--inverse-dynamics``) is compared with the run's RNEA.

OpenSim 4.6's InverseDynamicsTool output of subject01 walk1 (the shipped file, not made by this
code) agrees with the run; files altered by a known amount give that amount back; a file that
is not an ID output, or disagrees on the braced knee, is said in a warning, and the numbers are
kept in the results file's provenance.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "datasets" / "subject01"
OPENSIM_ID = SUBJECT01 / "subject01_walk1_id_opensim46.sto"
KNEE = "knee_angle_r_moment"


@pytest.fixture(scope="module")
def run_and_reference():
    from pipeline.dynamics import inverse_dynamics
    from pipeline.ingest import load_trial
    from pipeline.model import load_model
    from pipeline.opensim.storage import read_storage

    trial = load_trial(SUBJECT01 / "subject01_walk1_ik.mot", SUBJECT01 / "subject01_walk1_grf.xml", mass=72.6, height=1.8)
    return inverse_dynamics(trial, load_model("subject01", geometry=False)), read_storage(OPENSIM_ID)


def _agreement(dynamics, reference):
    from pipeline.id_agreement import id_agreement

    return id_agreement(reference, dynamics.time, dynamics.force_names, dynamics.generalized_forces)


def test_opensims_own_inverse_dynamics_agrees(run_and_reference):
    dynamics, reference = run_and_reference
    agreement = _agreement(dynamics, reference)
    assert len(agreement.columns) == len(dynamics.force_names) == 23
    assert agreement.of(KNEE)[1] < 1e-6  # the README's ID row: within 6.1e-8 % of the peak
    assert np.max(agreement.relative) < 1e-6


def test_an_offset_and_a_scale_come_back_as_such(run_and_reference):
    dynamics, reference = run_and_reference
    data = reference.data.copy()
    knee, hip = reference.columns.index(KNEE), reference.columns.index("hip_flexion_r_moment")
    data[:, knee] += 5.0  # N·m: its RMS difference is 5 N·m
    data[:, hip] *= 1.3  # RMS difference 0.3 × the column's RMS
    agreement = _agreement(dynamics, dataclasses.replace(reference, data=data))
    assert agreement.of(KNEE)[0] == pytest.approx(5.0, abs=1e-4)
    inside = (dynamics.time >= reference.time[0]) & (dynamics.time <= reference.time[-1])
    hip_run = dynamics.generalized_forces[inside, dynamics.force_names.index("hip_flexion_r_moment")]
    assert agreement.of("hip_flexion_r_moment")[0] == pytest.approx(0.3 * np.sqrt(np.mean(hip_run**2)), rel=1e-4)
    assert agreement.of("ankle_angle_r_moment")[1] < 1e-6  # the others untouched


def test_only_the_frames_both_cover_are_compared(run_and_reference):
    dynamics, reference = run_and_reference
    half = reference.time <= 1.0
    part = dataclasses.replace(reference, time=reference.time[half], data=reference.data[half])
    agreement = _agreement(dynamics, part)
    assert agreement.end_time <= 1.0 < dynamics.time[-1]
    assert agreement.start_time >= reference.time[0]


def test_a_file_without_id_columns_is_not_compared(run_and_reference):
    from pipeline.opensim.storage import read_storage

    dynamics, _ = run_and_reference
    assert _agreement(dynamics, read_storage(SUBJECT01 / "subject01_walk1_ik.mot")) is None


def _run(tmp_path, id_file):
    from pipeline.cli import main

    code = main(["-q", "run", "--kinematics", str(SUBJECT01 / "subject01_walk1_ik.mot"),
                 "--loads", str(SUBJECT01 / "subject01_walk1_grf.xml"), "--model", str(SUBJECT01 / "subject01_simbody.osim"),
                 "--mass", "72.6", "--height", "1.8", "--subject", "me", "--name", "walk", "-o", str(tmp_path / "out"),
                 "--no-html", "--no-plots", "--inverse-dynamics", str(id_file)])
    from pipeline.results import read_provenance

    return code, read_provenance(tmp_path / "out" / "me" / "walk.h5").get("inverse_dynamics_agreement")


def test_through_the_cli_a_disagreeing_knee_is_warned(tmp_path, caplog, run_and_reference):
    from pipeline.opensim.storage import read_storage, write_storage

    reference = read_storage(OPENSIM_ID)
    data = reference.data.copy()
    data[:, reference.columns.index(KNEE)] *= 1.3
    altered = tmp_path / "my_id.sto"
    write_storage(altered, dataclasses.replace(reference, data=data))
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        code, stored = _run(tmp_path / "a", altered)
    assert code == 0
    assert any("my_id.sto against the run's inverse dynamics" in r.message and "knee_angle_r_moment" in r.message
               for r in caplog.records)
    altered_knee = data[:, reference.columns.index(KNEE)]  # 1.3 τ: RMS difference 0.3 RMS(τ), peak 1.3 max|τ|
    assert stored["relative"][list(stored["columns"]).index(KNEE)] == pytest.approx(
        0.3 * np.sqrt(np.mean(altered_knee**2)) / 1.3 / np.max(np.abs(altered_knee)), rel=0.02)


def test_through_the_cli_the_right_file_is_not_warned_and_a_wrong_one_is(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        assert _run(tmp_path / "ok", OPENSIM_ID)[0] == 0
    assert not any("inverse dynamics" in r.message for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        assert _run(tmp_path / "ik", SUBJECT01 / "subject01_walk1_ik.mot")[0] == 0
    assert any("not compared with the run's inverse dynamics" in r.message for r in caplog.records)
