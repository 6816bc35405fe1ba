"""Cohort folders as other tools write them: AddBiomechanics' ``<subject>/IK/``, ``ID/``, ``Models/``.

AddBiomechanics (and OpenCap) put a subject's trials in generic folders: ``S07/IK/walking1_ik.mot``,
``S07/ID/walking1_external_forces.xml`` beside ``walking1_grf.mot``, ``S07/Models/final.osim``.
The subject is the folder above them; a subject folder without a ``subject.toml`` takes its model
from ``Models/``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from pipeline.datasets import trial_files
from pipeline.errors import UnloaderError
from pipeline.manifest import RefusedTrial, discover_cohort, subject_from_path
from pipeline.paths import shipped_file


def addbiomechanics_subject(root: Path, subject: str, models=("final.osim",)) -> Path:
    """The shipped subject01 walk1 laid out as AddBiomechanics writes a subject; returns its folder."""
    files = trial_files("subject01_walk1")
    folder = root / subject
    (folder / "IK").mkdir(parents=True)
    (folder / "ID").mkdir()
    (folder / "Models").mkdir()
    shutil.copy(files.kinematics, folder / "IK" / "walking1_ik.mot")
    shutil.copy(files.external_loads.parent / "subject01_walk1_grf.mot", folder / "ID" / "walking1_grf.mot")
    xml = files.external_loads.read_text().replace("subject01_walk1_grf.mot", "walking1_grf.mot")
    (folder / "ID" / "walking1_external_forces.xml").write_text(xml)
    for name in models:
        shutil.copy(shipped_file("datasets", "subject01/subject01_simbody.osim"), folder / "Models" / name)
    return folder


def test_subject_is_the_folder_above_generic_ones(tmp_path):
    assert subject_from_path(tmp_path / "S07" / "IK" / "walking1_ik.mot") == "S07"
    assert subject_from_path(tmp_path / "session3" / "OpenSimData" / "Kinematics" / "walk.mot") == "session3"
    assert subject_from_path(tmp_path / "S07" / "walk_ik.mot") == "S07"
    assert subject_from_path(tmp_path / "S07" / "IK_walks" / "walk_ik.mot") == "IK_walks"  # not a generic name


def test_addbiomechanics_subjects_without_subject_toml_are_found(tmp_path):
    a = addbiomechanics_subject(tmp_path, "S01")
    b = addbiomechanics_subject(tmp_path, "S02", models=("match_markers_but_ignore_physics.osim", "final.osim"))
    specs = discover_cohort(tmp_path)
    assert [(s.subject, s.trial) for s in specs] == [("S01", "walking1"), ("S02", "walking1")]
    assert specs[0].model == str(a / "Models" / "final.osim")
    assert specs[1].model == str(b / "Models" / "final.osim")  # AddBiomechanics' final model, not the first
    assert specs[0].external_loads == a / "ID" / "walking1_external_forces.xml"
    assert specs[0].kinematics == a / "IK" / "walking1_ik.mot"
    assert specs[0].mass is None  # the model's own mass (AddBiomechanics scales it to the subject)


def test_a_subject_toml_still_rules_and_may_keep_its_trials_in_ik(tmp_path):
    folder = addbiomechanics_subject(tmp_path, "S01")
    (folder / "subject.toml").write_text('model = "Models/final.osim"\nmass = 70.0\nside = "L"\n')
    (spec,) = discover_cohort(tmp_path)
    assert (spec.side, spec.mass, spec.model) == ("l", 70.0, str((folder / "Models" / "final.osim").resolve()))
    assert spec.external_loads == folder / "ID" / "walking1_external_forces.xml"


def test_no_single_model_refuses_that_subject_alone(tmp_path):
    addbiomechanics_subject(tmp_path, "S01")
    addbiomechanics_subject(tmp_path, "S02", models=("a.osim", "b.osim"))
    addbiomechanics_subject(tmp_path, "S03", models=())
    refused: list[RefusedTrial] = []
    specs = discover_cohort(tmp_path, refused)
    assert [s.subject for s in specs] == ["S01"]
    assert {r.subject for r in refused} == {"S02", "S03"}
    assert "a.osim, b.osim" in next(r.error for r in refused if r.subject == "S02")
    assert "no model in Models/" in next(r.error for r in refused if r.subject == "S03")
    with pytest.raises(UnloaderError, match="a.osim, b.osim"):
        discover_cohort(tmp_path)


def test_a_folder_of_neither_layout_is_a_clear_error(tmp_path):
    (tmp_path / "notes").mkdir()
    with pytest.raises(UnloaderError, match="subject.toml.*IK/\\*_ik.mot"):
        discover_cohort(tmp_path)


def test_batch_and_run_name_results_by_subject_not_by_ik(tmp_path):
    """``unloader batch`` on the folder runs the AddBiomechanics subjects; ``unloader run`` on one
    trial writes it under its subject, not under ``IK/`` (two subjects no longer share ``IK/walking1``)."""
    from pipeline.cli import main

    cohort = tmp_path / "cohort"
    addbiomechanics_subject(cohort, "S01")
    addbiomechanics_subject(cohort, "S02")
    assert main(["batch", str(cohort), "-o", str(tmp_path / "out"), "--no-plots", "-q"]) == 0
    assert sorted(p.relative_to(tmp_path / "out").as_posix() for p in (tmp_path / "out").glob("*/*.h5")) == [
        "S01/walking1.h5", "S02/walking1.h5"]
    for subject in ("S01", "S02"):
        ik = cohort / subject / "IK" / "walking1_ik.mot"
        loads = cohort / subject / "ID" / "walking1_external_forces.xml"
        assert main(["run", "--model", str(cohort / subject / "Models" / "final.osim"), "--kinematics", str(ik),
                     "--loads", str(loads), "-o", str(tmp_path / "runs"), "--no-plots", "--no-html", "-q"]) == 0
    assert sorted(p.parent.name for p in (tmp_path / "runs").glob("*/walking1.h5")) == ["S01", "S02"]
