"""The main job end to end: `unloader run` on the shipped default trial, and its outputs.

These check what a user gets from the two quick-start commands: exit status, the results
file with every stage (read back into the stages' own dataclasses), the saved config, the
figures and the summary. Numerical regression of each stage lives in its own test folder.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.config import load_config
from pipeline.contact import ContactResult
from pipeline.datasets import trial_files
from pipeline.control import ControlResult
from pipeline.results import is_complete, read_provenance, read_stage
from pipeline.unloading import UnloadingResult

STAGES = ("ingest", "dynamics", "contact", "unloading", "control", "control_sweep", "summary")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["-q", "run", "-o", str(out), "--no-html"]) == 0
    return out


def test_run_writes_a_complete_results_file(run_dir):
    path = run_dir / "subject01" / "subject01_walk1.h5"
    assert is_complete(path, STAGES)
    provenance = read_provenance(path)
    assert provenance["model"] == "subject01"
    assert set(provenance["inputs"]) >= {"kinematics", "external_loads", "inverse_dynamics"}
    assert "joint_reaction" not in provenance["inputs"]  # the shipped SO JointReaction is a reference, not an input
    assert provenance["filter"]["cutoff_hz"] == 6.0
    assert provenance["axial_source"].startswith("muscle-group estimate")  # IK + GRF (docs/compressive_force.md)


def test_results_read_back_into_the_stage_dataclasses(run_dir):
    path = run_dir / "subject01" / "subject01_walk1.h5"
    contact = read_stage(path, "contact", ContactResult)
    unloading = read_stage(path, "unloading", UnloadingResult)
    control = read_stage(path, "control", ControlResult)
    # MCF + LCF = F_axial frame by frame (frontal force balance), whatever was stored
    np.testing.assert_allclose(contact.MCF + contact.LCF - np.abs(contact.tissue_force), contact.F_axial, rtol=1e-9, atol=1e-6)
    assert set(unloading.cases) == {"unbraced", "case1", "case2", "case3", "eq8"}
    assert np.all(np.abs(control.torque) <= control.t_max_nm + 1e-9)


def test_resolved_config_is_saved_and_loads_back(run_dir):
    saved = run_dir / "subject01" / "subject01_walk1.config.toml"
    assert load_config(saved).to_dict() == load_config(None).to_dict()


def test_figures_are_written(run_dir):
    figures = sorted((run_dir / "subject01" / "subject01_walk1_plots").glob("*.png"))
    names = {p.stem for p in figures}
    assert {"knee_moments", "penetration_depth", "compartment_forces", "brace_torque", "torque_sweep"} <= names
    assert all(p.stat().st_size > 10_000 for p in figures)  # a real figure, not an empty canvas


def test_a_bad_config_value_is_one_line_and_exit_2(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text('[contact]\narms = "nonsense"\n')
    assert main(["run", "-o", str(tmp_path / "out"), "-c", str(config), "--no-html", "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert "arms" in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "out" / "subject01" / "subject01_walk1.h5").exists()


def test_inspect_names_a_missing_file(tmp_path, capsys):
    assert main(["inspect", str(tmp_path / "absent.mot")]) == 2
    assert "absent.mot" in capsys.readouterr().err


def test_python_dash_m_pipeline_runs_the_cli():
    done = subprocess.run([sys.executable, "-m", "pipeline", "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and "reproduce" in done.stdout


def test_sto_export_reads_back_with_the_stored_curves(run_dir):
    from pipeline.opensim.storage import read_storage

    path = run_dir / "subject01" / "subject01_walk1.h5"
    contact = read_stage(path, "contact", ContactResult)
    table = read_storage(run_dir / "subject01" / "subject01_walk1_knee_loads.sto")
    np.testing.assert_array_equal(table.column("MCF_N"), contact.MCF)  # repr precision: exact
    control = read_storage(run_dir / "subject01" / "subject01_walk1_brace_control.sto")
    assert "T_brace_Nm" in control.columns and control.in_degrees is False


def test_gait_cycle_curves_are_stored_on_101_points(run_dir):
    from pipeline.gait_cycle import GaitCycleCurves

    path = run_dir / "subject01" / "subject01_walk1.h5"
    curves = read_stage(path, "gait_cycle", GaitCycleCurves)
    contact = read_stage(path, "contact", ContactResult)
    assert curves.percent.shape == (101,) and curves.percent[-1] == 100.0
    # subject01's kinematics stop at 1.6 s, 79.6 % of its 0.618–1.852 s stride: NaN beyond
    covered = ~np.isnan(curves.MCF)
    assert 78 <= covered.sum() <= 81 and not np.isnan(curves.theta_controlled).any()
    assert np.nanmax(curves.MCF) <= contact.MCF.max() + 1e-9  # resampling never overshoots (linear)


def test_run_writes_opensims_inverse_dynamics_file(run_dir):
    from pipeline.opensim.storage import read_storage

    ours = read_storage(run_dir / "subject01" / "subject01_walk1_inverse_dynamics.sto")
    reference = read_storage(trial_files("subject01_walk1").inverse_dynamics)  # OpenSim 4.6, 6 Hz
    assert ours.columns == reference.columns
    knee = np.interp(reference.time, ours.time, ours.column("knee_angle_r_moment"))
    np.testing.assert_allclose(knee, reference.column("knee_angle_r_moment"), atol=1e-4)  # print precision


def test_mesh_based_arms_are_a_config_choice(tmp_path):
    config = tmp_path / "mesh.toml"
    config.write_text('[contact]\narms = "mesh"\n')
    assert main(["-q", "run", "-o", str(tmp_path), "-c", str(config), "--no-html", "--no-plots"]) == 0
    path = tmp_path / "subject01" / "subject01_walk1.h5"
    contact = read_stage(path, "contact", ContactResult)
    assert contact.sources["arms"].startswith("mesh-based arms (coal)")
    assert read_provenance(path)["arms_source"].startswith("mesh-based arms (coal)")
    # per frame, from the scaled MR meshes: wider than the default 20 mm and varying
    assert 0.015 < np.median(contact.r_MA) < 0.035 and np.ptp(contact.r_LA) > 1e-3
    np.testing.assert_allclose(contact.MCF + contact.LCF - np.abs(contact.tissue_force), contact.F_axial, rtol=1e-9, atol=1e-6)


def test_run_on_your_own_files(tmp_path, capsys):
    import shutil

    files = trial_files("subject01_walk1")
    for path in (files.kinematics, files.external_loads, files.external_loads.parent / "subject01_walk1_grf.mot", files.osim):
        shutil.copy(path, tmp_path / path.name)
    argv = ["-q", "run", "--kinematics", str(tmp_path / files.kinematics.name),
            "--loads", str(tmp_path / files.external_loads.name), "--model", str(tmp_path / files.osim.name),
            "--mass", "72.6", "--height", "1.8", "--subject", "me", "-o", str(tmp_path / "out"),
            "--no-html", "--no-plots"]
    assert main(argv) == 0
    contact = read_stage(tmp_path / "out" / "me" / "subject01_walk1.h5", "contact", ContactResult)
    assert contact.sources["F_axial"].startswith("muscle-group estimate")  # no JointReaction given
    without_kinematics = [a for a in argv if a not in ("--kinematics", str(tmp_path / files.kinematics.name))]
    assert main(without_kinematics) == 2  # a user error, not a traceback
    assert "--kinematics" in capsys.readouterr().err


def test_run_with_your_jointreaction_file_uses_it_and_prints_the_estimate_beside_it(tmp_path, capsys):
    """A user's JointReaction file gives F_axial (axial_source 'auto'); the summary prints both peaks:
    subject01's SO JointReaction 4.39 BW (its file's peak −fy, 3125 N), the IK + GRF estimate 4.07 BW."""
    import shutil

    files = trial_files("subject01_walk1")
    for path in (files.kinematics, files.external_loads, files.external_loads.parent / "subject01_walk1_grf.mot",
                 files.osim, files.joint_reaction):
        shutil.copy(path, tmp_path / path.name)
    argv = ["run", "--kinematics", str(tmp_path / files.kinematics.name),
            "--loads", str(tmp_path / files.external_loads.name), "--model", str(tmp_path / files.osim.name),
            "--mass", "72.6", "--height", "1.8", "--subject", "me", "-o", str(tmp_path / "out"),
            "--joint-reaction", str(tmp_path / files.joint_reaction.name), "--no-html", "--no-plots"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "from the JointReaction file: peak 4.39 BW" in out and "muscle-group estimate: 4.07 BW" in out
    contact = read_stage(tmp_path / "out" / "me" / "subject01_walk1.h5", "contact", ContactResult)
    assert contact.sources["F_axial"].startswith("OpenSim JointReaction")
    assert np.max(contact.F_axial) == pytest.approx(3125.28, abs=0.01) and contact.F_estimate is not None
    np.testing.assert_allclose(contact.MCF * contact.r_MA - contact.LCF * contact.r_LA + contact.tissue_moment,
                               contact.M_add, atol=1e-6)


def test_stage_outputs_carry_units_and_frames(run_dir):
    import h5py

    path = run_dir / "subject01" / "subject01_walk1.h5"
    expected = {
        "ingest/coordinates": "rad or m", "ingest/time": "s", "dynamics/kam": "N·m", "dynamics/f_knee_tibia": "N",
        "dynamics/generalized_forces": "N·m or N", "contact/MCF": "N", "contact/delta_M": "m",
        "contact/bone_contact_medial": "1", "unloading/cases/case2/theta_s": "rad", "control/torque": "N·m",
        "gait_cycle/MCF": "N", "ingest/external_loads/0/force": "N",
    }
    with h5py.File(path) as h5:
        for name, unit in expected.items():
            assert h5[name].attrs["units"] == unit, name
        assert h5["dynamics/f_knee_tibia"].attrs["frame"] == "tibia"
        assert h5["dynamics/f_knee_ground"].attrs["frame"] == "ground"


def test_outputs_get_ordinary_permissions(run_dir):
    import os
    import stat

    mask = os.umask(0)
    os.umask(mask)
    folder = run_dir / "subject01"
    outputs = [folder / "subject01_walk1.h5", folder / "subject01_walk1.config.toml",
               folder / "subject01_walk1_knee_loads.sto", *sorted((folder / "subject01_walk1_plots").glob("*.png"))]
    for path in outputs:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask, path  # not tempfile's owner-only 0600
