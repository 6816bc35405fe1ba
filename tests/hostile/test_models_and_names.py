"""Hostile models and names: malformed .osim/URDF/sidecar files, XML entity attacks, and
names inside input files that try to steer a write outside the output directory.

The file-name policy asserted: a name from an input's content becomes one plain file name
inside the output directory; nothing appears anywhere else under ``tmp_path``; writing never
replaces a device node or a FIFO.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import stat
from pathlib import Path

import pytest

from hostile_helpers import (
    FILES,
    REFUSAL_TIMEOUT_S,
    assert_refused,
    copy_trial,
    own_trial_args,
    run_inprocess,
    run_subprocess,
    snapshot,
)
from pipeline.paths import data_dir

OSIM = FILES.osim.read_text()
MOTION = FILES.kinematics
URDF = data_dir("models") / "subject01" / "subject01.urdf"
SIDECAR = URDF.with_name("subject01.sidecar.json")


def _tibia_mass(text: str, value: str) -> str:
    at = text.index('<Body name="tibia_r">')
    start = text.index("<mass>", at)
    end = text.index("</mass>", start) + len("</mass>")
    return text[:start] + f"<mass>{value}</mass>" + text[end:]


def _renamed(text: str, name: str) -> str:
    return re.sub(r'<Model name="[^"]*"', lambda match: f'<Model name="{name}"', text, count=1)


LAUGHS = "".join(f'<!ENTITY l{i} "{"&l%d;" % (i - 1) * 10}">' for i in range(1, 10))
OSIM_CASES = {
    "NaN tibia mass": (lambda: _tibia_mass(OSIM, "NaN"), ["<mass>", "'NaN'"]),
    "infinite tibia mass": (lambda: _tibia_mass(OSIM, "inf"), ["<mass>", "'inf'"]),
    "word for a mass": (lambda: _tibia_mass(OSIM, "heavy"), ["<mass>", "'heavy'"]),
    "truncated": (lambda: OSIM[: len(OSIM) // 2], ["XML"]),
    "billion laughs": (lambda: f'<?xml version="1.0"?><!DOCTYPE m [<!ENTITY l0 "ha">{LAUGHS}]>'
                       '<OpenSimDocument><Model name="&l9;"/></OpenSimDocument>', ["m.osim"]),
    "external entity": (lambda: '<?xml version="1.0"?><!DOCTYPE m [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
                        '<OpenSimDocument><Model name="&x;"/></OpenSimDocument>', ["m.osim"]),
    "not XML": (lambda: "\x00\x01binary", ["m.osim"]),
    "empty model": (lambda: '<?xml version="1.0"?><OpenSimDocument Version="40000"><Model name="m"/></OpenSimDocument>', ["m.osim"]),
}


@pytest.mark.parametrize("case", OSIM_CASES)
@pytest.mark.parametrize("command", ["kinematics", "import-osim"])
def test_broken_osim_refused(case, command, tmp_path, capsys):
    make, fragments = OSIM_CASES[case]
    model = tmp_path / "m.osim"
    model.write_text(make())
    before = snapshot(tmp_path)
    args = (["kinematics", model, MOTION, "-o", tmp_path / "o.csv"] if command == "kinematics"
            else ["import-osim", model, "-o", tmp_path / "out"])
    line = assert_refused(run_inprocess(capsys, *args), *fragments)
    assert "root:" not in line, "an external entity was read"
    assert {k: v for k, v in snapshot(tmp_path).items() if k != "out"} == before


def test_run_refuses_a_nan_tibia_mass_before_computing(tmp_path, capsys):
    model = tmp_path / "m.osim"
    model.write_text(_tibia_mass(OSIM, "nan"))
    outcome = run_inprocess(capsys, *own_trial_args(copy_trial(tmp_path / "t"), tmp_path / "out", "--model", model))
    assert_refused(outcome, "m.osim", "<mass>")


def _urdf_case(d: Path, case: str) -> Path:
    urdf = d / "m.urdf"
    text, sidecar = URDF.read_text(), json.loads(SIDECAR.read_text())
    if case == "truncated URDF":
        text = text[: len(text) // 3]
    elif case == "URDF entity attack":
        text = re.sub(r'<robot name="[^"]*"', lambda m: f'<!DOCTYPE robot [<!ENTITY l0 "ha">{LAUGHS}]>\n<robot name="&l9;"', text, count=1)
        assert "<!ENTITY l9" in text
    elif case == "NaN mass in URDF":
        text = re.sub(r'<mass value="[^"]*"', '<mass value="nan"', text, count=3)
    elif case == "sidecar not JSON":
        sidecar = None
        (d / "m.sidecar.json").write_text("{ not json")
    elif case == "sidecar without coordinates":
        del sidecar["coordinates"]
    elif case == "sidecar coordinates wrong type":
        sidecar["coordinates"] = 5
    elif case == "sidecar gravity a word":
        sidecar["gravity"] = "down"
    elif case == "sidecar missing":
        sidecar = False
    urdf.write_text(text)
    if sidecar:
        (d / "m.sidecar.json").write_text(json.dumps(sidecar))
    return urdf


URDF_CASES = ["truncated URDF", "URDF entity attack", "NaN mass in URDF", "sidecar not JSON", "sidecar without coordinates",
              "sidecar coordinates wrong type", "sidecar gravity a word", "sidecar missing"]


@pytest.mark.parametrize("case", URDF_CASES)
def test_broken_urdf_or_sidecar_refused(case, tmp_path):
    urdf = _urdf_case(tmp_path, case)
    # a subprocess: urdfdom prints its own complaints straight to the C stderr
    outcome = run_subprocess("kinematics", urdf, MOTION, "-o", tmp_path / "o.csv", timeout=REFUSAL_TIMEOUT_S * 2)
    assert_refused(outcome, "m.")
    assert not (tmp_path / "o.csv").exists()


# ------------------------------------------------------------------ names steering writes

@pytest.mark.parametrize("name", ["../../../../escaped", "/tmp/absolute_escape", "..\\..\\win", "a/../../b", ".hidden"])
def test_model_name_in_osim_stays_in_the_output_folder(name, tmp_path, capsys):
    model = tmp_path / "in" / "m.osim"
    model.parent.mkdir()
    model.write_text(_renamed(OSIM, name))
    out = tmp_path / "deep" / "er" / "out"
    before = snapshot(tmp_path)
    outcome = run_inprocess(capsys, "import-osim", model, "-o", out)
    assert outcome.status == 0, outcome.stderr
    written = sorted(p.name for p in out.iterdir() if p.is_file())  # and meshes/: knee surfaces, display meshes
    assert len(written) == 2 and all(not n.startswith(".") and "/" not in n for n in written), written
    assert {p.name for p in out.iterdir() if not p.is_file()} <= {"meshes"}
    assert {k: v for k, v in snapshot(tmp_path).items() if not k.startswith("deep")} == before
    assert not Path("/tmp/absolute_escape.urdf").exists()


def test_mesh_paths_resolve_only_inside_the_geometry_folder(tmp_path, capsys):
    """An .osim naming ``../secret.stl`` does not pull a mesh from outside --geometry."""
    import trimesh

    geometry, secret = tmp_path / "Geometry", tmp_path / "secret.stl"
    geometry.mkdir()
    trimesh.creation.box().export(secret)
    trimesh.creation.box().export(geometry / "inside.stl")
    text = OSIM.replace("<mesh_file>tibia_r.vtp</mesh_file>", "<mesh_file>../secret.stl</mesh_file>", 1)
    text = text.replace("<mesh_file>femur_r.vtp</mesh_file>", "<mesh_file>inside.stl</mesh_file>", 1)
    assert "../secret.stl" in text and "inside.stl" in text
    model = tmp_path / "m.osim"
    model.write_text(text)
    outcome = run_inprocess(capsys, "import-osim", model, "-o", tmp_path / "out", "--geometry", geometry)
    assert outcome.status == 0, outcome.stderr
    meshes = {p.name for p in (tmp_path / "out" / "meshes").iterdir()}
    from pipeline.model.urdf import shipped_geometry_dir

    shipped = {p.name for p in shipped_geometry_dir().glob("*.stl")}  # the display fallback shipped with unloader
    assert "inside.stl" in meshes and "secret.stl" not in meshes, meshes
    assert meshes - {"inside.stl"} <= shipped | {p for p in meshes if p.startswith("knee_")}, meshes
    import trimesh as _trimesh

    assert not any(_trimesh.load(tmp_path / "out" / "meshes" / m).bounds.tolist() == _trimesh.creation.box().bounds.tolist()
                   for m in meshes - {"inside.stl"})  # no copy of the secret box under another name


def test_trial_name_cannot_steer_the_results_outside(tmp_path, capsys):
    trial, out = copy_trial(tmp_path / "trial"), tmp_path / "out"
    before = snapshot(tmp_path)
    outcome = run_inprocess(capsys, *own_trial_args(trial, out, "--name", "../../../escaped", "--subject", "../up"))
    assert outcome.status == 0, outcome.stderr
    assert {k: v for k, v in snapshot(tmp_path).items() if not k.startswith("out")} == before
    assert (out / "up" / "escaped.h5").is_file()
    assert not list(tmp_path.parent.glob("escaped*"))


def test_id_setup_output_name_stays_in_its_results_directory(tmp_path, capsys):
    folder = tmp_path / "id"
    copy_trial(folder)
    shutil.copy(FILES.osim, folder / "model.osim")
    setup = folder / "setup.xml"
    setup.write_text(f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><InverseDynamicsTool name="t">
<results_directory>results</results_directory><model_file>model.osim</model_file>
<coordinates_file>subject01_walk1_ik.mot</coordinates_file><external_loads_file>subject01_walk1_grf.xml</external_loads_file>
<output_gen_force_file>../../../../escaped.sto</output_gen_force_file>
<lowpass_cutoff_frequency_for_coordinates>6</lowpass_cutoff_frequency_for_coordinates>
</InverseDynamicsTool></OpenSimDocument>""")
    before = snapshot(tmp_path)
    outcome = run_inprocess(capsys, "id", "--setup", setup)
    assert outcome.status == 0, outcome.stderr
    assert (folder / "results" / "escaped.sto").is_file()
    new = set(snapshot(tmp_path)) - set(before)
    assert all(k.startswith("id/results") for k in new), new


def test_id_setup_whose_results_directory_is_a_file(tmp_path, capsys):
    folder = tmp_path / "id"
    copy_trial(folder)
    shutil.copy(FILES.osim, folder / "model.osim")
    (folder / "results").write_text("a file")
    setup = folder / "setup.xml"
    setup.write_text("""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><InverseDynamicsTool name="t">
<results_directory>results</results_directory><model_file>model.osim</model_file>
<coordinates_file>subject01_walk1_ik.mot</coordinates_file><external_loads_file>subject01_walk1_grf.xml</external_loads_file>
</InverseDynamicsTool></OpenSimDocument>""")
    assert_refused(run_inprocess(capsys, "id", "--setup", setup), "results", "not a directory")
    assert (folder / "results").read_text() == "a file"


@pytest.mark.parametrize("command", ["kinematics", "id", "view-html"])
def test_output_onto_a_fifo_is_refused_and_the_fifo_kept(command, tmp_path, good_results):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    args = {
        "kinematics": ["kinematics", "subject01", MOTION, "-o", fifo],
        "id": ["id", "subject01", MOTION, FILES.external_loads, "-o", fifo],
        "view-html": ["view", good_results, "--html", fifo],
    }[command]
    assert_refused(run_subprocess(*args, timeout=REFUSAL_TIMEOUT_S), "out.fifo", "not a regular file")
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


def test_output_onto_a_device_is_refused(tmp_path, capsys):
    """/dev/null stands for every device node: refused by its type, never opened or renamed over."""
    mode = os.stat("/dev/null").st_mode
    assert_refused(run_inprocess(capsys, "kinematics", "subject01", MOTION, "-o", "/dev/null"), "/dev/null", "not a regular file")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode) and os.stat("/dev/null").st_mode == mode


@pytest.mark.parametrize("command", ["run", "batch"])
def test_a_planted_link_in_the_output_folder_is_not_followed(command, tmp_path, capsys):
    """OUT/<subject> made a link to a folder elsewhere: the write is refused, the folder untouched."""
    trial, out, elsewhere = copy_trial(tmp_path / "trial"), tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    if command == "run":
        (out / "trial").symlink_to(elsewhere)
        outcome = run_inprocess(capsys, *own_trial_args(trial, out))
    else:
        (out / "s01").symlink_to(elsewhere)
        manifest = tmp_path / "m.csv"
        manifest.write_text("subject,trial,kinematics,external_loads,mass,height\n"
                            "s01,walk1,trial/subject01_walk1_ik.mot,trial/subject01_walk1_grf.xml,70,1.8\n")
        outcome = run_inprocess(capsys, "-q", "batch", manifest, "-o", out, "-j", "1", "--no-plots")
    assert_refused(outcome, "outside the output directory")
    assert list(elsewhere.iterdir()) == []


def test_a_fifo_planted_as_the_lock_is_refused_without_blocking(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / ".unloader-batch.lock")
    trial = copy_trial(tmp_path / "trial")
    assert_refused(run_subprocess(*own_trial_args(trial, out), timeout=REFUSAL_TIMEOUT_S), ".unloader-batch.lock", "lock")


@pytest.mark.parametrize("name, expected", [("w" * 5000, "w" * 120), ("-wälk 1", "-w_lk_1")])
def test_odd_trial_names_become_one_plain_file_name(name, expected, tmp_path, capsys):
    trial, out = copy_trial(tmp_path / "trial"), tmp_path / "out"
    outcome = run_inprocess(capsys, *own_trial_args(trial, out, f"--name={name}"))
    assert outcome.status == 0, outcome.stderr
    assert (out / "trial" / f"{expected}.h5").is_file()
    assert sorted(p.name for p in out.iterdir()) == [".unloader-batch.lock", ".unloader-publish.lock", "trial"]


@pytest.mark.parametrize("name", ["a\x00b", "line\nbreak", "bell\x07"])
def test_control_characters_in_names_are_refused(name, tmp_path, capsys):
    trial, out = copy_trial(tmp_path / "trial"), tmp_path / "out"
    assert_refused(run_inprocess(capsys, *own_trial_args(trial, out, f"--name={name}")), "control characters")
    assert not list(out.rglob("*.h5")) if out.exists() else True
