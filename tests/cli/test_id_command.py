"""`unloader id`: a drop-in for OpenSim's InverseDynamicsTool.

Expected values: OpenSim 4.6's own InverseDynamicsTool output on the same files
(`datasets/subject01/subject01_walk1_id_opensim46.sto`, 6 Hz; `tests/dynamics/reference/
id_nofilter.sto`, unfiltered), made by the reference script described in
`tests/dynamics/reference/`. Criterion of issue #4: every column within 0.1 % of its peak
(RMS over the window; peaks under 5 N·m judged against 5 N·m).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.datasets import trial_files
from pipeline.opensim.storage import read_storage
from _opensim import worst_error_percent

REFERENCE_NOFILTER = Path(__file__).resolve().parents[1] / "dynamics" / "reference" / "id_nofilter.sto"


@pytest.fixture
def subject01_copy(tmp_path) -> Path:
    files = trial_files("subject01_walk1")
    for path in files.osim.parent.iterdir():
        shutil.copy(path, tmp_path / path.name)
    return tmp_path


def test_setup_file_gives_opensims_file(subject01_copy):
    assert main(["-q", "id", "--setup", str(subject01_copy / "subject01_Setup_InverseDynamics.xml")]) == 0
    ours = read_storage(subject01_copy / "ResultsInverseDynamics" / "inverse_dynamics.sto")
    reference = read_storage(subject01_copy / "subject01_walk1_id_opensim46.sto")
    assert ours.columns == reference.columns  # same names, same order
    assert ours.in_degrees is False and ours.header.get("inDegrees") == "no"
    assert worst_error_percent(ours, reference) < 0.1


def test_arguments_form_unfiltered_matches_opensim(subject01_copy, tmp_path):
    out = tmp_path / "id.sto"
    d = subject01_copy
    argv = ["-q", "id", str(d / "subject01_simbody.osim"), str(d / "subject01_walk1_ik.mot"),
            str(d / "subject01_walk1_grf.xml"), "-o", str(out), "--cutoff", "-1"]
    assert main(argv) == 0
    assert worst_error_percent(read_storage(out), read_storage(REFERENCE_NOFILTER)) < 0.1


def test_a_missing_input_is_named(subject01_copy, capsys):
    (subject01_copy / "subject01_walk1_ik.mot").unlink()
    assert main(["id", "--setup", str(subject01_copy / "subject01_Setup_InverseDynamics.xml")]) == 2
    err = capsys.readouterr().err
    assert "coordinates_file" in err or "subject01_walk1_ik.mot" in err


def test_a_changed_model_file_is_never_served_stale(subject01_copy, tmp_path):
    """Repeated runs in one process keep the loaded model (per file path, size and mtime): a .osim
    edited between two runs — here the pelvis 10 kg heavier, the file's size unchanged — is read anew,
    and the pelvis's vertical force moves by the 10 kg's m (g + a); the same file again gives the same bytes."""
    import os
    import re

    from pipeline.inverse_dynamics_tool import run_id

    d = subject01_copy
    model = d / "subject01_simbody.osim"
    args = (d / "subject01_walk1_ik.mot", d / "subject01_walk1_grf.xml")
    first = run_id(model, *args, tmp_path / "a.sto", cutoff_hz=6.0, start=0.5, end=1.5).read_bytes()
    again = run_id(model, *args, tmp_path / "b.sto", cutoff_hz=6.0, start=0.5, end=1.5).read_bytes()
    assert again == first
    text = model.read_text()
    mass = re.search(r"<Body name=\"pelvis\">.*?<mass>([^<]*)</mass>", text, re.S)
    heavier = f"{float(mass.group(1)) + 10:.{len(mass.group(1).split('.')[-1])}f}"
    assert len(heavier) == len(mass.group(1))  # the same size: only the mtime tells the change
    before = os.stat(model)
    model.write_text(text[: mass.start(1)] + heavier + text[mass.end(1):])
    os.utime(model, ns=(before.st_atime_ns, before.st_mtime_ns + 1_000_000))
    assert os.stat(model).st_size == before.st_size
    changed = read_storage(run_id(model, *args, tmp_path / "c.sto", cutoff_hz=6.0, start=0.5, end=1.5))
    original = read_storage(tmp_path / "a.sto")
    weight = changed.column("pelvis_ty_force") - original.column("pelvis_ty_force")
    # m (g + a): the pelvis's vertical acceleration averages out over the window, within a quarter of g
    assert abs(np.mean(weight) / (10 * 9.80665) - 1) < 0.1 and np.all(np.abs(weight / (10 * 9.80665) - 1) < 0.3)
