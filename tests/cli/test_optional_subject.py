"""A user's trial runs from the model, IK and GRF alone: without --mass the body weight is the
scaled model's total mass (said in a warning), --height is optional (nothing is computed from it),
and only a missing IK or GRF file is an error. Through the CLI, on subject01 (Gait2354)."""

from __future__ import annotations

import logging
import math
import re
from pathlib import Path

import h5py

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "datasets" / "subject01"
MODEL = SUBJECT01 / "subject01_simbody.osim"


def _run(out: Path, *args) -> int:
    from pipeline.cli import main

    return main(["-q", "run", "--kinematics", str(SUBJECT01 / "subject01_walk1_ik.mot"),
                 "--loads", str(SUBJECT01 / "subject01_walk1_grf.xml"), "--model", str(MODEL),
                 "--subject", "me", "--name", "walk", "-o", str(out), "--no-html", "--no-plots", *args])


def _summary(out: Path) -> dict:
    with h5py.File(out / "me" / "walk.h5", "r") as f:
        return dict(f["summary"].attrs)


def _osim_mass_kg() -> float:
    """The bodies' <mass> elements of the .osim, read as text (not by the code under test)."""
    return sum(float(m) for m in re.findall(r"<mass>\s*([-+0-9.eE]+)\s*</mass>", MODEL.read_text()))


def test_without_mass_or_height_the_models_mass_is_used(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        assert _run(tmp_path / "bare") == 0
    assert any("no subject mass given" in r.message for r in caplog.records)
    bare, given = _summary(tmp_path / "bare"), None
    assert "no subject mass given" in bare["note"]  # in the summary, and on the report page:
    from pipeline.results import read_provenance

    assert "no subject mass given" in read_provenance(tmp_path / "bare" / "me" / "walk.h5")["warnings"]
    assert math.isclose(float(bare["mass_kg"]), _osim_mass_kg(), rel_tol=1e-9)
    assert _run(tmp_path / "given", "--mass", f"{_osim_mass_kg():.6f}", "--height", "1.8") == 0
    given = _summary(tmp_path / "given")
    for column in ("peak_mcf_bw", "peak_lcf_bw", "correction_deg", "required_torque_nm"):
        assert math.isclose(float(bare[column]), float(given[column]), rel_tol=1e-6), column


def test_height_changes_nothing(tmp_path):
    assert _run(tmp_path / "short", "--mass", "72.6", "--height", "1.2") == 0
    assert _run(tmp_path / "tall", "--mass", "72.6", "--height", "2.2") == 0
    short, tall = _summary(tmp_path / "short"), _summary(tmp_path / "tall")
    assert [short[k] for k in ("peak_mcf_n", "required_torque_nm")] == [tall[k] for k in ("peak_mcf_n", "required_torque_nm")]


def test_a_missing_grf_file_is_named(tmp_path, capsys):
    from pipeline.cli import main

    code = main(["run", "--kinematics", str(SUBJECT01 / "subject01_walk1_ik.mot"), "-o", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--loads" in err[0]
