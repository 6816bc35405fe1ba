"""Cohort inputs: TOML and CSV manifests (paths relative to the manifest, per-subject
overrides) describe the same trials as the directory tree."""

from __future__ import annotations

import dataclasses

import pytest

from pathlib import Path

from pipeline import batch
from pipeline.errors import UnloaderError

ROOT = Path(__file__).resolve().parents[2]

ROWS = [("s01", "walk1"), ("s02", "walk1")]


def _files(subject: str) -> str:
    return (
        f'kinematics = "{subject}/walk1_ik.mot"\nexternal_loads = "{subject}/walk1_grf.xml"\n'
        f'joint_reaction = "{subject}/walk1_jr_knee_in_tibia.sto"\nmuscle_forces = "{subject}/walk1_so_force.sto"\n'
    )


def _as_tree(specs):
    """The specs of the directory-tree cohort for ROWS."""
    return [s for s in specs if (s.subject, s.trial) in ROWS]


def test_toml_manifest_with_subject_overrides_equals_the_tree(cohort_dir):
    # the masses and OA fractions of s01 and s02 in batch_cohort.SUBJECTS, given once per subject
    text = (
        '[subject.s01]\nmass = 72.6\nheight = 1.80\noa_fraction = 0.6\n\n'
        '[subject.s02]\nmass = 80.0\nheight = 1.80\noa_fraction = 0.75\n\n'
    )
    for subject, trial in ROWS:
        text += f'[[trial]]\nsubject = "{subject}"\ntrial = "{trial}"\nmodel = "subject01"\n{_files(subject)}\n'
    manifest = cohort_dir / "cohort.toml"
    manifest.write_text(text)
    try:
        assert batch.read_manifest(manifest) == _as_tree(batch.discover_cohort(cohort_dir))
    finally:
        manifest.unlink()


def test_csv_manifest_equals_the_tree(cohort_dir):
    header = "subject,trial,model,mass,height,oa_fraction,kinematics,external_loads,joint_reaction,muscle_forces"
    lines = [header]
    for subject, mass, oa in (("s01", 72.6, 0.6), ("s02", 80.0, 0.75)):
        stem = f"{subject}/walk1"
        lines.append(f"{subject},walk1,subject01,{mass},1.80,{oa},{stem}_ik.mot,{stem}_grf.xml,{stem}_jr_knee_in_tibia.sto,{stem}_so_force.sto")
    manifest = cohort_dir / "cohort.csv"
    manifest.write_text("\n".join(lines) + "\n")
    try:
        assert batch.read_manifest(manifest) == _as_tree(batch.discover_cohort(cohort_dir))
    finally:
        manifest.unlink()


def test_a_trial_row_overrides_its_subject(tmp_path):
    manifest = tmp_path / "m.toml"
    manifest.write_text(
        '[subject.a]\nmass = 70.0\nheight = 1.7\noa_fraction = 0.5\n\n'
        '[[trial]]\nsubject = "a"\ntrial = "t1"\nkinematics = "t1_ik.mot"\nexternal_loads = "t1_grf.xml"\n\n'
        '[[trial]]\nsubject = "a"\ntrial = "t2"\nmass = 71.0\nkinematics = "t2_ik.mot"\nexternal_loads = "t2_grf.xml"\n'
    )
    first, second = batch.read_manifest(manifest)
    assert (first.mass, second.mass, second.oa_fraction) == (70.0, 71.0, 0.5)
    assert first.kinematics == (tmp_path / "t1_ik.mot").resolve()


@pytest.mark.parametrize(
    "text, fragment",
    [
        ('[[trial]]\nsubject = "a"\ntrial = "t"\nexternal_loads = "e"\nmass = 70\n', "lacks 'kinematics'"),
        ("[subject.a]\nmass = 1\n", "lists no trials"),
    ],
)
def test_bad_manifest_is_an_error_naming_it(tmp_path, text, fragment):
    manifest = tmp_path / "bad.toml"
    manifest.write_text(text)
    with pytest.raises(UnloaderError, match=fragment) as caught:
        batch.read_manifest(manifest)
    assert caught.value.file == str(manifest)


def test_unsafe_names_are_refused(cohort_dir):
    spec = batch.discover_cohort(cohort_dir)[0]
    for name in ("..", "a/b", ""):
        with pytest.raises(UnloaderError, match="cannot be a folder or file name"):
            batch.check_cohort([dataclasses.replace(spec, subject=name)])


def test_side_is_read_from_the_manifest_and_the_subject_file(tmp_path):
    """The braced knee: a [subject] table's side applies to its trials, a row's overrides it;
    subject.toml gives it for a directory tree; it defaults to r, is read in any case and as
    left/right, and anything else is refused."""
    manifest = tmp_path / "m.toml"
    manifest.write_text(
        '[subject.a]\nmass = 70.0\nheight = 1.7\nside = "l"\n\n'
        '[[trial]]\nsubject = "a"\ntrial = "t1"\nkinematics = "t1_ik.mot"\nexternal_loads = "t1_grf.xml"\n\n'
        '[[trial]]\nsubject = "a"\ntrial = "t2"\nside = "r"\nkinematics = "t2_ik.mot"\nexternal_loads = "t2_grf.xml"\n'
    )
    assert [s.side for s in batch.read_manifest(manifest)] == ["l", "r"]
    csv_manifest = tmp_path / "m.csv"
    csv_manifest.write_text("subject,trial,kinematics,external_loads,mass,height,side\na,t1,k,e,70,1.7,l\na,t2,k2,e2,70,1.7,\n")
    assert [s.side for s in batch.read_manifest(csv_manifest)] == ["l", "r"]

    folder = tmp_path / "tree" / "s01"
    folder.mkdir(parents=True)
    (folder / "walk1_ik.mot").write_text("")
    (folder / "walk1_grf.xml").write_text("")
    (folder / "subject.toml").write_text('mass = 70\nheight = 1.7\nside = "l"\n')
    assert [s.side for s in batch.discover_cohort(tmp_path / "tree")] == ["l"]
    (folder / "subject.toml").write_text('mass = 70\nheight = 1.7\nside = "Left"\n')
    assert [s.side for s in batch.discover_cohort(tmp_path / "tree")] == ["l"]
    (folder / "subject.toml").write_text('mass = 70\nheight = 1.7\nside = "both"\n')
    with pytest.raises(UnloaderError, match="side must be 'r' or 'l'") as caught:
        batch.discover_cohort(tmp_path / "tree")
    assert caught.value.file == str(folder / "subject.toml")


def test_summary_table_has_each_trials_side(tmp_path):
    specs = [batch.TrialSpec("a", "t1", tmp_path / "k", tmp_path / "e", 70.0, 1.7, side="l")]
    path = batch.write_summaries(tmp_path, [batch.TrialSummary.failure(specs[0], "x")], specs)
    (row,) = batch.read_summary_csv(path)
    assert (row["side"], row["height_m"], row["status"]) == ("l", 1.7, "failed")
    assert list(row).index("side") == list(row).index("mass_kg") + 3  # after mass_kg, height_m, oa_fraction


def test_mass_and_height_may_be_left_out(tmp_path):
    """A lab's manifest often has neither: the height is used by nothing, the mass is then the
    model's total mass (pipeline.job.with_subject_mass); an empty CSV cell is a value left out."""
    manifest = tmp_path / "cohort.csv"
    manifest.write_text("subject,trial,kinematics,external_loads,mass,height,side\n"
                        "a,t1,t1_ik.mot,t1_grf.xml,,,L\n" "a,t2,t2_ik.mot,t2_grf.xml,71,,Right\n")
    first, second = batch.read_manifest(manifest)
    assert (first.mass, first.height, second.mass, second.height) == (None, None, 71.0, None)
    assert (first.side, second.side) == ("l", "r")  # L, Right: as labs write them


def test_a_cohort_folder_named_as_opensim_names_its_files(tmp_path):
    """subject.toml with the model alone (no mass, no height); the ExternalLoads as OpenSim's
    examples name it (``<trial>_external_loads.xml``) and the JointReaction as its AnalyzeTool
    does (``<trial>_JointReaction_ReactionLoads.sto``): found, and the batch runs the trial at the
    model's mass (subject01: 72.6 kg)."""
    import shutil

    from pipeline.batch import run_batch
    from pipeline.config import default_config

    source = ROOT / "datasets" / "subject01"
    folder = tmp_path / "cohort" / "s01"
    folder.mkdir(parents=True)
    shutil.copy(source / "subject01_walk1_ik.mot", folder / "walk_ik.mot")
    shutil.copy(source / "subject01_walk1_grf.xml", folder / "walk_external_loads.xml")
    shutil.copy(source / "subject01_walk1_grf.mot", folder / "subject01_walk1_grf.mot")  # the data file it names
    shutil.copy(source / "subject01_walk1_jr_knee_in_tibia.sto", folder / "walk_JointReaction_ReactionLoads.sto")
    shutil.copy(source / "subject01_simbody.osim", folder / "model.osim")
    (folder / "subject.toml").write_text('model = "model.osim"\n')
    (spec,) = batch.discover_cohort(tmp_path / "cohort")
    assert spec.external_loads.name == "walk_external_loads.xml" and spec.mass is None and spec.height is None
    assert spec.joint_reaction.name == "walk_JointReaction_ReactionLoads.sto"
    report = run_batch([spec], default_config(), tmp_path / "out", jobs=1, progress=False)
    (row,) = report.summaries
    assert row.status == "done" and row.mass_kg == pytest.approx(72.6) and row.axial_source == "joint_reaction"


def test_a_bad_row_fails_alone(tmp_path, capsys):
    """One row with a mistyped mass (7260 kg) and one with an unknown side: those trials fail, with
    the manifest's line, and the good row runs; exit status 1, as for any failed trial."""
    from pipeline.cli import main

    source = ROOT / "datasets" / "subject01"
    ik, grf, model = (source / n for n in ("subject01_walk1_ik.mot", "subject01_walk1_grf.xml", "subject01_simbody.osim"))
    manifest = tmp_path / "cohort.csv"
    manifest.write_text("subject,trial,kinematics,external_loads,model,mass,side\n"
                        f"a,good,{ik},{grf},{model},72.6,r\n"
                        f"b,typo,{ik},{grf},{model},7260,r\n"
                        f"c,knee,{ik},{grf},{model},72.6,both\n")
    with pytest.raises(UnloaderError, match="cohort.csv:3: subject mass 7260 kg"):
        batch.read_manifest(manifest)  # without a list to keep them in, a bad row is the manifest's error
    code = main(["-q", "batch", str(manifest), "-o", str(tmp_path / "out"), "-j", "1", "--no-plots"])
    assert code == 1
    rows = {(r["subject"], r["trial"]): r for r in batch.read_summary_csv(tmp_path / "out" / batch.SUMMARY_NAME)}
    assert rows[("a", "good")]["status"] == "done"
    assert rows[("b", "typo")]["status"] == "failed" and "cohort.csv:3" in rows[("b", "typo")]["error"]
    assert rows[("c", "knee")]["status"] == "failed" and "side must be 'r' or 'l'" in rows[("c", "knee")]["error"]
    assert (tmp_path / "out" / "a" / "good.h5").is_file() and not (tmp_path / "out" / "b").exists()


def test_column_names_as_labs_write_them(tmp_path, caplog):
    """Headers in any case, with spaces or dashes, the CLI's short names; a lab's other columns
    (age, comment) are ignored with one warning naming them."""
    import logging

    manifest = tmp_path / "sheet.csv"
    manifest.write_text("Subject,Trial,Kinematics,External-Loads,Mass,Side,Joint Reaction,age,comment\n"
                        "a,t1,t1_ik.mot,t1_grf.xml,70,L,t1_jr.sto,31,good trial\n")
    with caplog.at_level(logging.WARNING, logger="pipeline.manifest"):
        (spec,) = batch.read_manifest(manifest)
    assert (spec.subject, spec.trial, spec.mass, spec.side) == ("a", "t1", 70.0, "l")
    assert spec.external_loads.name == "t1_grf.xml" and spec.joint_reaction.name == "t1_jr.sto"
    said = [r.message for r in caplog.records if "are no trial field: ignored" in r.message]
    assert len(said) == 1 and "age, comment" in said[0]
    short = tmp_path / "short.csv"
    short.write_text("subject,trial,ik,loads,jr\na,t1,t1_ik.mot,t1_grf.xml,t1_jr.sto\n")
    (spec,) = batch.read_manifest(short)
    assert spec.kinematics.name == "t1_ik.mot" and spec.external_loads.name == "t1_grf.xml"


def _cohort_of_walks(root, walks, jr_names):
    """root/s01/: subject01's IK and GRF under each walk's name, the JointReaction files named ``jr_names``."""
    import shutil

    source = ROOT / "datasets" / "subject01"
    folder = root / "s01"
    folder.mkdir(parents=True)
    for walk in walks:
        shutil.copy(source / "subject01_walk1_ik.mot", folder / f"{walk}_ik.mot")
        shutil.copy(source / "subject01_walk1_grf.xml", folder / f"{walk}_grf.xml")
    shutil.copy(source / "subject01_walk1_grf.mot", folder / "subject01_walk1_grf.mot")
    for name in jr_names:
        shutil.copy(source / "subject01_walk1_jr_knee_in_tibia.sto", folder / name)
    (folder / "subject.toml").write_text('model = "subject01"\n')
    return folder


def test_a_cohort_given_by_a_relative_path_finds_its_files(tmp_path, monkeypatch):
    """``unloader batch cohort`` from the cohort's parent folder: the rows hold the files' real
    places (a relative root was once read again relative to the subject folder: 'file not found')."""
    folder = _cohort_of_walks(tmp_path / "cohort", ["walk1"], ["walk1_JointReaction_ReactionLoads.sto"])
    monkeypatch.chdir(tmp_path)
    for root in ("cohort", "./cohort/", "cohort/s01/.."):
        (spec,) = batch.discover_cohort(root)
        assert spec.kinematics == folder / "walk1_ik.mot" and spec.kinematics.is_file()
        assert spec.external_loads.is_file() and spec.joint_reaction.is_file()


def test_each_trial_gets_its_own_analyze_tool_joint_reaction(tmp_path):
    """AnalyzeTool names its output after the tool: ``walk1``, ``DM_walk10``, ``walk1_2_so``; labs write
    ``_JR``, ``_ReactionLoads``, ``_jr_knee_l``. A trial takes the file whose leading name holds its
    name as a whole part, and not a longer trial's: ``walk1`` never gets ``walk10``'s or ``walk1_2``'s."""
    _cohort_of_walks(tmp_path / "cohort", ["walk1", "walk10", "walk1_2", "walk3", "walk4", "walk5", "walk6"],
                     ["walk1_JointReaction_ReactionLoads.sto", "DM_Walk10_JointReaction_ReactionLoads.sto",
                      "walk1_2_so_JointReaction_ReactionLoads.sto", "walk4_JR.sto", "walk5_ReactionLoads.sto",
                      "walk6_jr_knee_l.sto", "walk6_so_force.sto", "walk6_states.sto"])
    found = {spec.trial: spec.joint_reaction.name if spec.joint_reaction else None
             for spec in batch.discover_cohort(tmp_path / "cohort")}
    assert found == {"walk1": "walk1_JointReaction_ReactionLoads.sto",
                     "walk10": "DM_Walk10_JointReaction_ReactionLoads.sto",
                     "walk1_2": "walk1_2_so_JointReaction_ReactionLoads.sto",
                     "walk3": None, "walk4": "walk4_JR.sto", "walk5": "walk5_ReactionLoads.sto",
                     "walk6": "walk6_jr_knee_l.sto"}


def test_subjects_and_trials_come_in_natural_order(tmp_path):
    """walk2 before walk10, s2 before s10: the cohort summary lists them as a lab numbers them."""
    import shutil

    source = ROOT / "datasets" / "subject01"
    for subject in ("s10", "s2"):
        folder = tmp_path / "cohort" / subject
        folder.mkdir(parents=True)
        for walk in ("walk10", "walk2", "walk1"):
            shutil.copy(source / "subject01_walk1_ik.mot", folder / f"{walk}_ik.mot")
            shutil.copy(source / "subject01_walk1_grf.xml", folder / f"{walk}_grf.xml")
        (folder / "subject.toml").write_text('model = "subject01"\n')
    order = [(spec.subject, spec.trial) for spec in batch.discover_cohort(tmp_path / "cohort")]
    assert order == [(s, w) for s in ("s2", "s10") for w in ("walk1", "walk2", "walk10")]


@pytest.mark.parametrize("name, separator, encoding", [("sheet.csv", ";", "utf-8"), ("sheet.tsv", "\t", "utf-8"),
                                                     ("sheet.csv", "\t", "utf-8"), ("sheet.txt", "\t", "utf-16")])
def test_semicolon_and_tab_separated_manifests_are_read(tmp_path, name, separator, encoding):
    """A European Excel's "CSV" (``;``, decimal commas: mass ``72,6``), a tab-separated sheet and Excel's
    "Unicode Text" (.txt, UTF-16) read as the comma-separated one. On 240033b: "trial '?' lacks
    'subject'" and, for .tsv, "not valid TOML"."""
    rows = [("Subject", "Trial", "Kinematics", "External Loads", "Mass", "Height", "OA_fraction", "Side"),
            ("a", "t1", "t1_ik.mot", "t1_grf.xml", "72.6", "1.80", "0.6", "L"),
            ("b", "t2", "t2_ik.mot", "t2_grf.xml", "80", "1.75", "0.75", "r")]
    comma = tmp_path / "comma" / "sheet.csv"
    comma.parent.mkdir()
    comma.write_text("\n".join(",".join(row) for row in rows) + "\n")
    other = tmp_path / "other" / name
    other.parent.mkdir()
    decimal = "," if separator == ";" else "."  # a ; file: decimal commas
    other.write_text("\ufeff" + "\r\n".join(separator.join(cell.replace(".", decimal) if cell[0].isdigit() else cell
                                                            for cell in row) for row in rows) + "\r\n",
                     encoding="utf-16-le" if encoding == "utf-16" else encoding)  # with its byte-order mark, as Excel
    expected = [dataclasses.replace(s, kinematics=other.parent / s.kinematics.name,
                                    external_loads=other.parent / s.external_loads.name)
                for s in batch.read_manifest(comma)]
    specs = batch.read_manifest(other)
    assert specs == expected
    assert [(s.mass, s.height, s.oa_fraction, s.side) for s in specs] == [(72.6, 1.80, 0.6, "l"), (80.0, 1.75, 0.75, "r")]
    comma.write_text(comma.read_text().replace("72.6", '"72,6"'))  # in a comma-separated file: not read as 72.6
    with pytest.raises(UnloaderError, match=r"sheet.csv:2: 'mass' must be a number, not '72,6'"):
        batch.read_manifest(comma)

