"""External forces whose point, or force and torque, an ExternalLoads file expresses in a body.

OpenSim's ExternalForce takes them to ground with the body's pose at each frame
(``point_expressed_in_body``, ``force_expressed_in_body``); instrumented shoes and some exports
write them so. They used to be refused. Expected values: OpenSim 4.6's InverseDynamicsTool on
the same files, run here (subject01 walk1 with the left plate's columns declared in ``calcn_l``:
the same numbers read in the foot's frame, different loads, the same for both tools).
"""

from __future__ import annotations

import re
import shutil

import pytest

from pipeline.datasets import trial_files
from pipeline.opensim.storage import read_storage
from _opensim import ours_and_opensims_inverse_dynamics, worst_error_percent

WINDOW_S = (0.4, 1.6)


def _declare_left_in_foot(xml: str, force_too: bool) -> str:
    """The ExternalLoads text with the left plate's point (and force) expressed in calcn_l."""
    start = xml.index('<ExternalForce name="left">')
    left = xml[start:]
    left = re.sub(r"<point_expressed_in_body>\s*ground\s*<", "<point_expressed_in_body> calcn_l <", left, count=1)
    if force_too:
        left = re.sub(r"<force_expressed_in_body>\s*ground\s*<", "<force_expressed_in_body> calcn_l <", left, count=1)
    return xml[:start] + left


@pytest.fixture(params=[False, True], ids=["point in calcn_l", "force, point and torque in calcn_l"])
def in_foot(request, tmp_path):
    files = trial_files("subject01_walk1")
    folder = files.kinematics.parent
    shutil.copy(folder / "subject01_walk1_grf.mot", tmp_path / "subject01_walk1_grf.mot")
    xml = (folder / "subject01_walk1_grf.xml").read_text()
    (tmp_path / "walk_grf.xml").write_text(_declare_left_in_foot(xml, force_too=request.param))
    shutil.copy(folder / "subject01_walk1_ik.mot", tmp_path / "walk_ik.mot")
    shutil.copy(folder / "subject01_simbody.osim", tmp_path / "model.osim")
    return tmp_path


def test_loads_expressed_in_a_body_are_taken_to_ground_as_opensim_does(in_foot, osim, monkeypatch):
    monkeypatch.chdir(in_foot)  # OpenSim may write its log beside the working directory
    ours, reference = ours_and_opensims_inverse_dynamics(osim, in_foot, window=WINDOW_S)
    plain = read_storage(trial_files("subject01_walk1").inverse_dynamics)
    assert worst_error_percent(plain, reference) > 5.0  # the foot-frame reading changes the loads
    assert worst_error_percent(ours, reference) < 1e-4


def _foot_point_variant(folder, tmp_path):
    """The left plate's point replaced by a fixed place under the foot, (0.1, -0.02, 0) m in calcn_l, as an
    instrumented shoe gives it; the xml of ``folder`` (point, maybe force, in calcn_l)."""
    import dataclasses

    from pipeline.opensim.storage import write_storage

    grf = read_storage(folder / "subject01_walk1_grf.mot")
    data = grf.data.copy()
    for axis, value in zip("xyz", (0.1, -0.02, 0.0)):
        data[:, grf.columns.index(f"1_ground_force_p{axis}")] = value
    out = tmp_path / "shoe"
    out.mkdir()
    write_storage(out / "subject01_walk1_grf.mot", dataclasses.replace(grf, data=data))
    shutil.copy(folder / "walk_grf.xml", out / "walk_grf.xml")
    return out / "walk_grf.xml"


def _run(in_foot, loads, out):
    from pipeline.cli import main

    return main(["-q", "run", "--model", str(in_foot / "model.osim"), "--kinematics", str(in_foot / "walk_ik.mot"),
                 "--loads", str(loads), "--mass", "72.6", "--side", "l", "-o", str(out), "--no-html", "--no-plots"])


def test_a_trial_with_its_loads_in_the_foot_frame_runs(in_foot, tmp_path):
    """Gait events from a foot-frame force use its magnitude (a floor's reaction is mostly vertical)."""
    assert _run(in_foot, _foot_point_variant(in_foot, tmp_path), tmp_path / "out") == 0


def test_ground_coordinates_declared_in_the_foot_are_refused(in_foot, tmp_path, capsys):
    """The ground's centre of pressure with ``point_expressed_in_body`` mistyped as the foot: 0.4–0.8 m from
    the calcaneus, longer than any foot (red team 9: 15 BW and 633 N·m with exit 0)."""
    assert _run(in_foot, in_foot / "walk_grf.xml", tmp_path / "out") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expresses in calcn_l" in err[0] and "no foot is that long" in err[0], err
