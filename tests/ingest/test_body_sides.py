"""A lab's model may name its feet otherwise (``footL``, ``footR``): the side of the body an
ExternalForce acts on comes from the model's tree (below the braced tibia, or below a body named
``_l``/``_r``), so the run is the same as with OpenSim's ``calcn_l``/``calcn_r``. subject01 (Gait2354)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import h5py
import pytest

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "datasets" / "subject01"


def _renamed(tmp_path: Path) -> tuple[Path, Path]:
    """subject01's model and ExternalLoads with calcn_l/r renamed footL/footR (the GRF data unchanged)."""
    rename = lambda text: text.replace("calcn_l", "footL").replace("calcn_r", "footR")  # noqa: E731
    model, loads = tmp_path / "my_model.osim", tmp_path / "my_grf.xml"
    model.write_text(rename((SUBJECT01 / "subject01_simbody.osim").read_text()))
    loads.write_text(rename((SUBJECT01 / "subject01_walk1_grf.xml").read_text()))
    shutil.copy(SUBJECT01 / "subject01_walk1_grf.mot", tmp_path / "subject01_walk1_grf.mot")
    assert "footL" in loads.read_text() and "calcn" not in loads.read_text()
    return model, loads


def _peak_mcf(out: Path, model: Path, loads: Path, side: str) -> float:
    from pipeline.cli import main

    assert main(["-q", "run", "--kinematics", str(SUBJECT01 / "subject01_walk1_ik.mot"), "--loads", str(loads),
                 "--model", str(model), "--mass", "72.6", "--side", side, "--subject", "me", "--name", "walk",
                 "-o", str(out), "--no-html", "--no-plots", "-c", str(_config(out.parent))]) == 0
    with h5py.File(out / "me" / "walk.h5", "r") as f:
        return float(f["summary"].attrs["peak_mcf_n"])


def _config(folder: Path) -> Path:
    path = folder / "short_cycle.toml"  # the left knee's cycle: subject01's IK covers too little of it otherwise
    path.write_text("[unloading]\nmin_cycle_coverage_pct = 20.0\n")
    return path


def test_names_alone_do_not_tell_the_side(tmp_path):
    from pipeline.errors import UnloaderError
    from pipeline.ingest import load_trial

    _, loads = _renamed(tmp_path)
    with pytest.raises(UnloaderError, match="no ExternalForce acts on a body of side"):
        load_trial(SUBJECT01 / "subject01_walk1_ik.mot", loads, mass=72.6, height=None)


def test_the_models_tree_does(tmp_path):
    from pipeline.ingest import load_trial
    from pipeline.model import load_model
    from pipeline.model.sides import body_sides

    model, loads = _renamed(tmp_path)
    sides = body_sides(load_model(str(model), geometry=False))
    assert (sides["footL"], sides["footR"]) == ("l", "r")
    renamed = load_trial(SUBJECT01 / "subject01_walk1_ik.mot", loads, mass=72.6, height=None, body_sides=sides)
    named = load_trial(SUBJECT01 / "subject01_walk1_ik.mot", SUBJECT01 / "subject01_walk1_grf.xml", mass=72.6, height=None)
    assert list(renamed.events.heel_strikes) == list(named.events.heel_strikes)
    assert list(renamed.events.other_heel_strikes) == list(named.events.other_heel_strikes)


@pytest.mark.parametrize("side", ["r", "l"])
def test_a_run_is_the_same_either_way(tmp_path, side):
    model, loads = _renamed(tmp_path)
    renamed = _peak_mcf(tmp_path / "renamed", model, loads, side)
    named = _peak_mcf(tmp_path / "named", SUBJECT01 / "subject01_simbody.osim", SUBJECT01 / "subject01_walk1_grf.xml", side)
    assert math.isclose(renamed, named, rel_tol=1e-12)


def test_a_force_on_a_body_the_model_lacks_is_named(tmp_path, capsys):
    """``calcn_left`` for ``calcn_l`` (a typo in the ExternalLoads file): OpenSim cannot connect the
    force; one line names it, not a missing side."""
    from pipeline.cli import main

    loads = tmp_path / "grf.xml"
    loads.write_text((SUBJECT01 / "subject01_walk1_grf.xml").read_text().replace("calcn_l", "calcn_left"))
    shutil.copy(SUBJECT01 / "subject01_walk1_grf.mot", tmp_path / "subject01_walk1_grf.mot")
    code = main(["run", "--kinematics", str(SUBJECT01 / "subject01_walk1_ik.mot"), "--loads", str(loads),
                 "--model", str(SUBJECT01 / "subject01_simbody.osim"), "--mass", "72.6", "-o", str(tmp_path / "out"),
                 "--no-plots", "--no-html"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "is applied to 'calcn_left', which is not a body of the model" in err[0] and "calcn_l," in err[0]
