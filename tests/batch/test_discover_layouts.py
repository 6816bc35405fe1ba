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


def opensim_named_subject(root: Path, trials: dict, subject: str = "S1") -> Path:
    """``root/<subject>/`` with ``subject.toml`` and the shipped subject01 walk1 copied once per entry
    of ``trials``: {IK file name: ExternalLoads file name (None: no ExternalLoads)}; every
    ExternalLoads names the one GRF data file beside them."""
    files = trial_files("subject01_walk1")
    folder = root / subject
    folder.mkdir(parents=True)
    (folder / "subject.toml").write_text('model = "subject01"\n')
    shutil.copy(files.external_loads.parent / "subject01_walk1_grf.mot", folder / "subject01_walk1_grf.mot")
    for ik, loads in trials.items():
        (folder / ik).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(files.kinematics, folder / ik)
        if loads is not None:
            shutil.copy(files.external_loads, folder / loads)
    return folder


def test_trials_and_loads_named_as_opensim_and_jam_name_them(tmp_path, caplog):
    """``walk_IK.mot`` (OpenSim's Gait10dof18musc), ``_ik.sto``; ExternalLoads ``_ext_loads.xml`` (JAM),
    ``_ExternalLoads.xml``, and one named otherwise but naming the trial (``ExternalLoads_walk5.xml``,
    found by its content, and never walk50's for walk5): each trial found with its loads. On 240033b
    walk2/walk4 were skipped unsaid and walk3/walk5 failed as ``walk3_grf.xml: file not found``."""
    import logging

    opensim_named_subject(tmp_path, {"walk1_ik.mot": "walk1_grf.xml", "walk2_IK.mot": "walk2_grf.xml",
                                     "walk3_ik.mot": "walk3_ext_loads.xml", "walk4_ik.sto": "walk4_GRF.xml",
                                     "walk5_Ik.MOT": "ExternalLoads_walk5.xml",
                                     "walk50_ik.mot": "walk50_external_loads.xml",
                                     "walk6_ik.mot": "walk6_ExternalLoads.xml",
                                     "ik_walk7.mot": None, "IK/walk8.mot": None})
    with caplog.at_level(logging.WARNING, logger="pipeline.manifest"):
        specs = discover_cohort(tmp_path)
    found = {s.trial: (s.kinematics.name, s.external_loads.name) for s in specs}
    assert found == {"walk1": ("walk1_ik.mot", "walk1_grf.xml"), "walk2": ("walk2_IK.mot", "walk2_grf.xml"),
                     "walk3": ("walk3_ik.mot", "walk3_ext_loads.xml"), "walk4": ("walk4_ik.sto", "walk4_GRF.xml"),
                     "walk5": ("walk5_Ik.MOT", "ExternalLoads_walk5.xml"),
                     "walk6": ("walk6_ik.mot", "walk6_ExternalLoads.xml"),
                     "walk50": ("walk50_ik.mot", "walk50_external_loads.xml")}
    assert [s.trial for s in specs] == ["walk1", "walk2", "walk3", "walk4", "walk5", "walk6", "walk50"]
    skipped = [r.message for r in caplog.records if "not a trial name" in r.message]
    assert len(skipped) == 2 and "ik_walk7.mot" in skipped[0] + skipped[1] and "walk8.mot" in skipped[0] + skipped[1]


def test_a_trial_without_loads_is_refused_naming_what_was_tried(tmp_path, caplog):
    """No ExternalLoads for walk2 (only an ID setup naming it, and walk20's loads): walk2 is refused
    alone with one line naming the names tried and the .xml files present; a second ``.sto`` of
    walk1 beside its ``.mot`` is skipped, not a second trial, and so is a folder of trials without
    a subject.toml, each with a warning."""
    import logging

    (opensim_named_subject(tmp_path, {"walk1_ik.mot": "walk1_grf.xml"}, subject="S2") / "subject.toml").unlink()
    folder = opensim_named_subject(tmp_path, {"walk1_ik.mot": "walk1_grf.xml", "walk1_ik.sto": None,
                                              "walk2_ik.mot": None, "walk20_ik.mot": "walk20_grf.xml",
                                              "walk3_ik.mot": "walk3_loads_a.xml"})
    shutil.copy(folder / "walk3_loads_a.xml", folder / "walk3_loads_b.xml")
    (folder / "walk2_setup_ID.xml").write_text("<OpenSimDocument><InverseDynamicsTool name=\"walk2\">"
                                               "<external_loads_file>walk2_grf.xml</external_loads_file>"
                                               "</InverseDynamicsTool></OpenSimDocument>\n")
    refused: list[RefusedTrial] = []
    with caplog.at_level(logging.WARNING, logger="pipeline.manifest"):
        specs = discover_cohort(tmp_path, refused)
    said = [r.message for r in caplog.records]
    assert any("S2: trial(s) walk1_ik.mot but no subject.toml" in m for m in said)
    assert any("walk1_ik.sto: trial 'walk1' is walk1_ik.mot already: skipped" in m for m in said)
    assert [(s.subject, s.trial, s.kinematics.name, s.external_loads.name) for s in specs] == [
        ("S1", "walk1", "walk1_ik.mot", "walk1_grf.xml"), ("S1", "walk20", "walk20_ik.mot", "walk20_grf.xml")]
    why, two = refused
    assert (why.subject, why.trial) == ("S1", "walk2") and "\n" not in why.error
    for fragment in ("walk2_grf.xml", "walk2_ext_loads.xml", "walk2_external_forces.xml",
                     "files there: walk1_grf.xml, walk20_grf.xml, walk2_setup_ID.xml, walk3_loads_a.xml"):
        assert fragment in why.error
    assert two.trial == "walk3" and "2 ExternalLoads files name it (walk3_loads_a.xml, walk3_loads_b.xml)" in two.error
    with pytest.raises(UnloaderError, match="trial 'walk2' has no ExternalLoads file"):
        discover_cohort(tmp_path)


def test_joint_reaction_in_a_results_subfolder_is_found(tmp_path, caplog):
    """AnalyzeTool's ``Results/``, a lab's ``JR/``: a trial's JointReaction file there is found (never
    walk10's for walk1); one two folders down is not taken, and a warning names it. On 240033b walk1
    and walk2 ran on the estimate without a word."""
    import logging

    folder = opensim_named_subject(tmp_path, {f"{w}_ik.mot": f"{w}_grf.xml" for w in ("walk1", "walk2", "walk3", "walk10")})
    jr = trial_files("subject01_walk1").joint_reaction
    for name in ("Results/walk10_JointReaction_ReactionLoads.sto", "Results/walk1_JointReaction_ReactionLoads.sto",
                 "JR/walk2_jr.sto", "Results/old/walk3_jr.sto"):
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(jr, folder / name)
    with caplog.at_level(logging.WARNING, logger="pipeline.manifest"):
        specs = discover_cohort(tmp_path)
    found = {s.trial: s.joint_reaction and s.joint_reaction.relative_to(folder).as_posix() for s in specs}
    assert found == {"walk1": "Results/walk1_JointReaction_ReactionLoads.sto", "walk2": "JR/walk2_jr.sto",
                     "walk3": None, "walk10": "Results/walk10_JointReaction_ReactionLoads.sto"}
    (said,) = [r.message for r in caplog.records if "JointReaction-looking" in r.message]
    assert "Results/old/walk3_jr.sto" in said and "walk3 run(s) on the estimate" in said


def test_a_batch_of_such_a_folder_runs_every_trial(tmp_path):
    """``unloader batch`` of a subject folder with ``walk_IK.mot`` + ``walk_ext_loads.xml`` and its
    JointReaction file in ``Results/``: done, on the JointReaction file."""
    from pipeline import batch
    from pipeline.cli import main

    folder = opensim_named_subject(tmp_path / "cohort", {"walk_IK.mot": "walk_ext_loads.xml"})
    (folder / "Results").mkdir()
    shutil.copy(trial_files("subject01_walk1").joint_reaction, folder / "Results" / "walk_JointReaction_ReactionLoads.sto")
    assert main(["-q", "batch", str(tmp_path / "cohort"), "-o", str(tmp_path / "out"), "-j", "1", "--no-plots"]) == 0
    (row,) = batch.read_summary_csv(tmp_path / "out" / batch.SUMMARY_NAME)
    assert (row["trial"], row["status"], row["axial_source"]) == ("walk", "done", "joint_reaction")


# --------------------------------------------------------------------------- subject.toml as labs write it


def test_the_braced_knee_as_labs_name_it_in_subject_toml(tmp_path, caplog):
    """``knee = "left"`` (red team 10: once silently the right knee) and ``leg``/``body_mass`` are read;
    a key that is no field is warned about, naming it and the fields."""
    folder = addbiomechanics_subject(tmp_path, "S01")
    (folder / "subject.toml").write_text('model = "Models/final.osim"\nknee = "left"\nbody_mass = 70.0\nage = 63\n')
    with caplog.at_level("WARNING", logger="pipeline.manifest"):
        (spec,) = discover_cohort(tmp_path)
    assert (spec.side, spec.mass) == ("l", 70.0)
    said = [r.getMessage() for r in caplog.records]
    assert any("age" in m and "no trial field" in m and "side" in m for m in said), said
    (folder / "subject.toml").write_text('model = "Models/final.osim"\nleg = "R"\n')
    assert discover_cohort(tmp_path)[0].side == "r"


def test_a_subject_without_a_side_runs_the_right_knee_and_says_so(tmp_path, caplog):
    folder = addbiomechanics_subject(tmp_path, "S01")
    (folder / "subject.toml").write_text('model = "Models/final.osim"\n')
    with caplog.at_level("WARNING", logger="pipeline.manifest"):
        (spec,) = discover_cohort(tmp_path)
    assert spec.side == "r"
    assert any("no side" in r.getMessage() and "right knee" in r.getMessage() for r in caplog.records)


def test_the_subject_folder_itself_is_a_cohort_of_one(tmp_path):
    """``unloader batch S01`` where S01 holds the subject.toml: its trials, as from the parent folder."""
    folder = addbiomechanics_subject(tmp_path, "S01")
    (folder / "subject.toml").write_text('model = "Models/final.osim"\nside = "r"\n')
    from_parent, from_itself = discover_cohort(tmp_path), discover_cohort(folder)
    assert [(s.subject, s.trial, s.kinematics) for s in from_itself] == [(s.subject, s.trial, s.kinematics) for s in from_parent]
    assert [s.subject for s in from_itself] == ["S01"]


def test_every_jointreaction_file_of_a_trial_is_named_when_there_are_several(tmp_path, caplog):
    """Two in the subject folder and one in Results/: the warning names the three and the one used."""
    folder = opensim_named_subject(tmp_path / "cohort", {"walk1_IK.mot": "walk1_ext_loads.xml"})
    (folder / "Results").mkdir()
    jr = trial_files("subject01_walk1").joint_reaction
    for name in ("walk1_JointReaction_ReactionLoads.sto", "walk1_jr_JointReaction_ReactionLoads.sto",
                 "Results/walk1_JointReaction_ReactionLoads.sto"):
        shutil.copy(jr, folder / name)
    with caplog.at_level("WARNING", logger="pipeline.manifest"):
        (spec,) = discover_cohort(tmp_path / "cohort")
    (said,) = [r.getMessage() for r in caplog.records if "JointReaction files" in r.getMessage()]
    for name in ("walk1_JointReaction_ReactionLoads.sto", "walk1_jr_JointReaction_ReactionLoads.sto", "Results/walk1_"):
        assert name in said, said
    assert spec.joint_reaction == folder / "walk1_JointReaction_ReactionLoads.sto"


def test_a_lab_name_never_overrides_the_field_itself(tmp_path, caplog):
    """Red team 11: ``knee`` beside ``side`` (the knee's condition, or a disagreeing side) and ``mass_kg`` beside
    ``mass`` replaced the field, whichever came last. The field rules; the other column is no field, and said so."""
    from pipeline.manifest import read_manifest

    manifest = tmp_path / "m.csv"
    manifest.write_text("subject,trial,kinematics,external_loads,side,knee,mass,mass_kg\n"
                        "a,t1,k,e,l,OA,69.98,80\na,t2,k,e,l,r,69.98,\na,t3,k,e,,left,,70\n")
    with caplog.at_level("WARNING", logger="pipeline.manifest"):
        specs = read_manifest(manifest)
    assert [(s.side, s.mass) for s in specs] == [("l", 69.98), ("l", 69.98), ("l", 70.0)]
    assert any("knee" in r.getMessage() and "mass_kg" in r.getMessage() and "no trial field" in r.getMessage()
               for r in caplog.records)


def test_a_cohort_folder_with_a_subject_toml_of_its_own_still_holds_its_subjects(tmp_path):
    """Red team 11: a cohort root with a subject.toml (shared settings) and subject folders was refused as
    a subject without trials; an AddBiomechanics subject folder given itself (IK/, ID/, Models/) is one subject."""
    for name in ("S01", "S02"):
        addbiomechanics_subject(tmp_path, name)
    (tmp_path / "subject.toml").write_text('side = "r"\n')
    assert [s.subject for s in discover_cohort(tmp_path)] == ["S01", "S02"]
    assert [(s.subject, s.trial) for s in discover_cohort(tmp_path / "S02")] == [("S02", "walking1")]
