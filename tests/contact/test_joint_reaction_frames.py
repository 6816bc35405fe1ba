"""A JointReaction file in any of OpenSim's layouts gives the same knee load on the tibia.

OpenSim's JointReaction analysis defaults to ``express_in_frame = ground``; users also write the
load on the parent (femur) or in the parent frame. The reference is OpenSim itself: the same
analysis written on the tibia in the tibia frame, from the same run (shipped for subject01;
generated with ``opensim`` for a walker knee, whose tibia translates and whose joint frames are
rotated offset frames).
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.joint_reaction_frames import preferred_layout, reaction_layouts, reaction_on_tibia, rotate_into_tibia

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "datasets" / "subject01"
WALK_ARMLESS = ROOT / "datasets" / "walk_armless"
RELATIVE_TOL = 1e-6  # of the peak force: the same kinematics on both sides (subject01)


def _rotation(axis, angle_rad):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K


def test_layouts_are_split_on_the_models_body_names():
    columns = ["time", "knee_l_on_tibia_proximal_l_in_ground_fx", "knee_l_on_femur_distal_l_in_femur_distal_l_fx",
               "knee_l_on_tibia_proximal_l_in_ground_fy", "hip_l_on_femur_l_in_ground_fx"]
    bodies = ["femur_l", "femur_distal_l", "tibia_proximal_l"]
    layouts = reaction_layouts(columns, "knee_l", bodies)
    assert layouts == [("tibia_proximal_l", "ground"), ("femur_distal_l", "femur_distal_l")]
    assert preferred_layout(layouts, "tibia_proximal_l", "femur_distal_l") == ("tibia_proximal_l", "ground")
    assert preferred_layout([("femur_distal_l", "ground")], "tibia_proximal_l", "femur_distal_l") == ("femur_distal_l", "ground")
    assert preferred_layout(layouts, "tibia_l", "femur_l") is None


def test_a_load_on_the_femur_in_its_frame_is_the_opposite_load_on_the_tibia():
    """Closed form: the femur turned 30° about X, the tibia 20° about Z; a known load on the tibia
    written on the femur in the femur frame comes back."""
    R_f, R_t = _rotation([1, 0, 0], np.radians(30))[None], _rotation([0, 0, 1], np.radians(20))[None]
    f_tibia = np.array([[120.0, -2400.0, 35.0]])
    f_ground = np.einsum("nij,nj->ni", R_t, f_tibia)
    f_on_femur_in_femur = -np.einsum("nji,nj->ni", R_f, f_ground)
    f, m = reaction_on_tibia(f_on_femur_in_femur, np.zeros((1, 3)), on_femur=True, R_ground_tibia=R_t, R_ground_frame=R_f)
    np.testing.assert_allclose(f, f_tibia, atol=1e-9)
    assert m is None  # its moment is about the femur's joint frame: not converted
    np.testing.assert_allclose(rotate_into_tibia(f_ground, R_t), f_tibia, atol=1e-9)


def test_subject01_jointreaction_in_ground_gives_openSims_tibia_frame_values(tmp_path):
    """subject01 (Gait2354), one SO run written both ways by OpenSim 4.6: converted with the model's
    kinematics, the in-ground file's force and moment on the tibia equal the in-tibia file's."""
    from pipeline.config import default_config
    from pipeline.dynamics import inverse_dynamics
    from pipeline.opensim.storage import read_storage
    from pipeline.job import _load_trial, config_for, load_checked_model, shipped_spec
    from pipeline.joint_reaction_frames import knee_reaction_in_tibia

    spec = shipped_spec("subject01_walk1")
    config = config_for(spec, default_config())
    kmodel = load_checked_model(spec.model, geometry=False, side="r")
    trial = _load_trial(dataclasses.replace(spec, joint_reaction=None), config, kmodel)
    dynamics = inverse_dynamics(trial, kmodel, config.dynamics)
    in_ground = read_storage(SUBJECT01 / "subject01_walk1_jr_in_ground.sto")
    in_tibia = read_storage(SUBJECT01 / "subject01_walk1_jr_knee_in_tibia.sto")
    converted = knee_reaction_in_tibia(in_ground, kmodel, dynamics, "r")
    peak = np.abs(in_tibia.column("knee_r_on_tibia_r_in_tibia_r_fy")).max()
    for axis in ("fx", "fy", "fz", "mx", "my", "mz"):
        name = f"knee_r_on_tibia_r_in_tibia_r_{axis}"
        expected = np.interp(converted.time, in_tibia.time, in_tibia.column(name))
        scale = peak if axis.startswith("f") else np.abs(in_tibia.column(name)).max()
        np.testing.assert_allclose(converted.column(name), expected, atol=RELATIVE_TOL * scale, err_msg=axis)


def test_run_with_a_jointreaction_file_in_ground_uses_it(tmp_path, capsys):
    """Through the CLI as a user runs it: OpenSim's default layout (in ground) is read, not refused,
    and gives the run of the in-tibia file (subject01's 3125 N peak, 4.39 BW)."""
    from pipeline.cli import main
    from pipeline.contact import ContactResult
    from pipeline.results import read_stage

    results = {}
    for name in ("subject01_walk1_jr_in_ground.sto", "subject01_walk1_jr_knee_in_tibia.sto"):
        out = tmp_path / name
        argv = ["-q", "run", "--kinematics", str(SUBJECT01 / "subject01_walk1_ik.mot"),
                "--loads", str(SUBJECT01 / "subject01_walk1_grf.xml"), "--model", str(SUBJECT01 / "subject01_simbody.osim"),
                "--mass", "72.6", "--height", "1.8", "--subject", "me", "-o", str(out),
                "--joint-reaction", str(SUBJECT01 / name), "--no-html", "--no-plots"]
        assert main(argv) == 0, capsys.readouterr().err
        results[name] = read_stage(out / "me" / "subject01_walk1.h5", "contact", ContactResult)
    ground, tibia = results.values()
    assert ground.sources["F_axial"].startswith("OpenSim JointReaction")
    assert np.max(ground.F_axial) == pytest.approx(3125.28, abs=0.01)
    np.testing.assert_allclose(ground.MCF, tibia.MCF, rtol=0, atol=1e-6 * np.max(tibia.MCF))


LAYOUTS = (("child", "child"), ("child", "ground"), ("child", "parent"), ("parent", "parent"), ("parent", "ground"),
           ("child", "pelvis"), ("parent", "calcn_r"))  # express_in_frame takes any body

_MAKE_LAYOUTS = r'''
import sys, os, opensim as osim
osim.Logger.removeFileSink()  # its opensim.log would land in the shipped data folder it changes into
model_path, coords, loads, joint, t0, t1, out = sys.argv[1:8]
os.chdir(out)
for on, frame in %r:
    tool = osim.AnalyzeTool(osim.Model(model_path))
    tool.setName(f"{on}_{frame}")
    tool.setModelFilename(model_path)
    tool.setCoordinatesFileName(coords)
    tool.setExternalLoadsFileName(loads)
    tool.setLowpassCutoffFrequency(6)
    tool.setInitialTime(float(t0)); tool.setFinalTime(float(t1))
    tool.setResultsDir(out)
    jr = osim.JointReaction()
    jr.setName("JR")
    for setter, value in ((jr.setJointNames, joint), (jr.setOnBody, on), (jr.setInFrame, frame)):
        names = osim.ArrayStr(); names.append(value); setter(names)
    tool.getAnalysisSet().cloneAndAppend(jr)
    tool.printToXML(f"setup_{on}_{frame}.xml")
    osim.AnalyzeTool(f"setup_{on}_{frame}.xml").run()
''' % (LAYOUTS,)


@pytest.fixture(scope="module")
def walker_knee_layouts(tmp_path_factory):
    """OpenSim 4.6's JointReaction of walk_armless's walker_knee_r (0.3-1.5 s: more than half of its
    gait cycle) in seven layouts, made without a forces file (the muscles' default states)."""
    from tests._opensim import require_opensim

    require_opensim()
    out = tmp_path_factory.mktemp("jr_layouts")
    script = out / "make_layouts.py"
    script.write_text(_MAKE_LAYOUTS)
    args = [sys.executable, str(script), str(WALK_ARMLESS / "subject_walk_armless_18musc.osim"),
            str(WALK_ARMLESS / "subject_walk_armless_coordinates.mot"),
            str(WALK_ARMLESS / "subject_walk_armless_external_loads.xml"), "walker_knee_r", "0.3", "1.5", str(out)]
    subprocess.run(args, check=True, capture_output=True, timeout=300)
    return {layout: out / f"{layout[0]}_{layout[1]}_JR_ReactionLoads.sto" for layout in LAYOUTS}


@pytest.mark.parametrize("layout", LAYOUTS[1:], ids=lambda layout: f"on_{layout[0]}_in_{layout[1]}")
def test_walker_knee_layouts_agree_with_openSims_own_tibia_frame_output(walker_knee_layouts, layout):
    """A walker knee (rotated offset joint frames, a translating tibia): each of OpenSim's layouts,
    converted, gives OpenSim's on-tibia-in-tibia force to 1e-5 of its peak (measured: 0.002 N of
    6036 N) and the moment where the load acts on the tibia."""
    from pipeline.config import default_config
    from pipeline.dynamics import inverse_dynamics
    from pipeline.opensim.storage import read_storage
    from pipeline.job import _load_trial, config_for, load_checked_model, shipped_spec
    from pipeline.joint_reaction_frames import knee_reaction_in_tibia

    spec = dataclasses.replace(shipped_spec("walk_armless"), side="r", joint_reaction=None)
    config = config_for(spec, default_config())
    kmodel = load_checked_model(spec.model, geometry=False, side="r")
    trial = _load_trial(spec, config, kmodel)
    dynamics = inverse_dynamics(trial, kmodel, config.dynamics)
    reference = read_storage(walker_knee_layouts[("child", "child")])
    converted = knee_reaction_in_tibia(read_storage(walker_knee_layouts[layout]), kmodel, dynamics, "r")
    prefix = "walker_knee_r_on_tibia_r_in_tibia_r_"
    peak = np.linalg.norm(np.column_stack([reference.column(prefix + a) for a in ("fx", "fy", "fz")]), axis=1).max()
    for axis in ("fx", "fy", "fz"):
        expected = np.interp(converted.time, reference.time, reference.column(prefix + axis))
        np.testing.assert_allclose(converted.column(prefix + axis), expected, atol=1e-5 * peak, err_msg=axis)
    if layout[0] == "child":
        moment_peak = np.abs(reference.column(prefix + "mx")).max()
        expected = np.interp(converted.time, reference.time, reference.column(prefix + "mx"))
        np.testing.assert_allclose(converted.column(prefix + "mx"), expected, atol=1e-5 * max(moment_peak, 1.0))
    else:
        assert prefix + "mx" not in converted.columns


def test_run_with_the_load_on_the_femur_in_ground_uses_its_force(walker_knee_layouts, tmp_path, capsys):
    """Through the CLI: a walker knee's JointReaction on the femur, in ground (both away from the
    tibia), gives the run of OpenSim's on-tibia-in-tibia file; the frontal moment is the net one.
    (Made without static optimisation, the files' force is not a knee's: ``axial_source =
    'joint_reaction'`` uses them anyway.)"""
    from pipeline.cli import main
    from pipeline.contact import ContactResult
    from pipeline.job import shipped_spec
    from pipeline.results import read_stage

    spec = shipped_spec("walk_armless")
    config = tmp_path / "use_the_file.toml"
    config.write_text('[contact]\naxial_source = "joint_reaction"\n')
    results = {}
    for layout in (("parent", "ground"), ("child", "child")):
        out = tmp_path / "_".join(layout)
        argv = ["-q", "run", "--kinematics", str(WALK_ARMLESS / "subject_walk_armless_coordinates.mot"),
                "--loads", str(WALK_ARMLESS / "subject_walk_armless_external_loads.xml"),
                "--model", str(WALK_ARMLESS / "subject_walk_armless_18musc.osim"), "--side", "r",
                "--mass", str(spec.mass), "--height", str(spec.height), "--subject", "me", "-o", str(out),
                "--joint-reaction", str(walker_knee_layouts[layout]), "-c", str(config), "--no-html", "--no-plots"]
        assert main(argv) == 0, capsys.readouterr().err
        results[layout] = read_stage(next((out / "me").glob("*.h5")), "contact", ContactResult)
    femur, tibia = results.values()
    assert femur.sources["F_axial"].startswith("OpenSim JointReaction")
    np.testing.assert_allclose(femur.F_axial, tibia.F_axial, rtol=0, atol=1e-5 * np.max(np.abs(tibia.F_axial)))
    np.testing.assert_allclose(femur.M_add, tibia.M_add, rtol=0, atol=1e-9)
