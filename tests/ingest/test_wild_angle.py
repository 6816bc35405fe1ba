"""One angle column left in degrees inside a radians file (a lab's hand-edited export) is refused
with one line naming it: read as radians it would turn that joint by several revolutions and
every load after it would be wrong. subject01 (Gait2354), its IK rewritten in radians but for
pelvis_tilt."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "datasets" / "subject01"


def test_one_column_in_degrees_is_refused(tmp_path, capsys):
    from pipeline.cli import main
    from pipeline.opensim.storage import read_storage, write_storage

    ik = read_storage(SUBJECT01 / "subject01_walk1_ik.mot")  # degrees in the file, radians here
    data = ik.data.copy()
    j = ik.columns.index("pelvis_tilt")
    data[:, j] = np.rad2deg(data[:, j])  # back to degrees: this column only
    assert np.max(np.abs(data[:, j])) > 2 * np.pi
    path = write_storage(tmp_path / "walk_ik.mot", dataclasses.replace(ik, data=data, in_degrees=False,
                                                                      header={**ik.header, "inDegrees": "no"}))
    assert "inDegrees=no" in path.read_text()
    code = main(["run", "--kinematics", str(path), "--loads", str(SUBJECT01 / "subject01_walk1_grf.xml"),
                 "--model", str(SUBJECT01 / "subject01_simbody.osim"), "--mass", "72.6", "-o", str(tmp_path / "out"),
                 "--no-plots", "--no-html"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "'pelvis_tilt' reaches" in err[0] and "walk_ik.mot" in err[0]
    assert not (tmp_path / "out" / "subject01_walk1.h5").exists()
