"""OpenSim models with NaturalCubicSpline/GCVSpline functions and Ball/Gimbal/Free/Planar joints,
against OpenSim 4.6 itself (red-team finding F16).

The models are made here from subject01_simbody.osim by substitution (tests/model/_osim_variants.py)
and loaded with ``import opensim`` (required in CI: ``UNLOADER_REQUIRE_OPENSIM=1``). Compared:

- the functions: our GCVSpline against ``opensim.GCVSpline`` of degree 1, 3, 5 and 7, value and
  first and second derivatives, inside and outside the knots; a ``NaturalCubicSpline`` is read by
  OpenSim 4.6 as a SimmSpline (its type registry renames it) and by us as the same SimmSpline;
- forward kinematics: every body's origin and rotation in ground at three poses;
- inverse dynamics: ``unloader id`` against OpenSim's InverseDynamicsTool on subject01 walk 1
  (unfiltered), every column within 0.1 % of its peak (issue #4's criterion, as tests/cli/test_id_command.py);
- end to end: ``unloader run`` on a substituted model gives the results of the model it is exactly
  equivalent to (NaturalCubicSpline ≡ the original SimmSpline model; Ball + Free joints ≡ the
  CustomJoints with the same X-Y-Z rotations).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from _opensim import require_opensim, worst_error_percent
from _osim_variants import SUBJECT01, VARIANTS, write_variant

from pipeline.cli import main
from pipeline.errors import UnloaderError
from pipeline.model import body_poses, load_model
from pipeline.model.coupling import GCVSpline, SimmSpline
from pipeline.model.osim import read_osim
from pipeline.opensim.storage import read_storage

osim = require_opensim()
osim.Logger.setLevelString("error")

TRIAL = SUBJECT01.parent
KNOTS_X = [-2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533, 0.197344, 0.337395, 0.490178,
           1.52146, 2.0944]  # subject01's knee_r translation1 spline
KNOTS_Y = [-0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227, -0.005435, -0.005574,
           -0.005435, -0.00525]
POINTS = np.array([-3.0, -2.2, -2.0944, -2.0, -0.5, 0.0, 0.3, 1.0, 2.0, 2.0944, 2.2, 2.5])  # 5 outside the knots


def _opensim_function(tmp_path, xml: str):
    file = tmp_path / "function.xml"
    file.write_text(f'<OpenSimDocument Version="40600">{xml}</OpenSimDocument>')
    return osim.OpenSimObject.makeObjectFromFile(str(file))


def _opensim_eval(f, x: float, order: int) -> float:
    if order == 0:
        return f.calcValue(osim.Vector(1, float(x)))
    return f.calcDerivative(osim.StdVectorInt([0] * order), osim.Vector(1, float(x)))


def _xy(tag: str, extra: str = "") -> str:
    return (f"<{tag}>{extra}<x>{' '.join(map(str, KNOTS_X))}</x>"
            f"<y>{' '.join(map(str, KNOTS_Y))}</y></{tag}>")


# --- the functions ---------------------------------------------------------------------------

@pytest.mark.parametrize("half_order", [1, 2, 3, 4])
def test_gcv_spline_is_opensims(tmp_path, half_order):
    theirs = osim.GCVSpline.safeDownCast(_opensim_function(tmp_path, _xy("GCVSpline", f"<half_order>{half_order}</half_order>")))
    assert theirs.getDegree() == 2 * half_order - 1
    ours = GCVSpline(KNOTS_X, KNOTS_Y, degree=2 * half_order - 1)
    scale = np.ptp(KNOTS_Y)
    for order in (0, 1, 2):
        expected = np.array([_opensim_eval(theirs, x, order) for x in POINTS])
        mine = ours.value(POINTS) if order == 0 else ours.derivative(POINTS, order)
        np.testing.assert_allclose(mine, expected, rtol=0, atol=1e-10 * scale * 10 ** order, err_msg=f"order {order}")


def test_gcv_cubic_is_not_simm_spline_nor_scipy_outside(tmp_path):
    """The checks above can fail: OpenSim's cubic GCVSpline differs from SimmSpline through the same
    knots (other end conditions), and outside the knots from the end cubic's continuation."""
    from scipy.interpolate import CubicSpline

    ours = GCVSpline(KNOTS_X, KNOTS_Y, degree=3)
    inside = np.linspace(KNOTS_X[0], KNOTS_X[-1], 50)
    np.testing.assert_allclose(ours.value(inside), CubicSpline(KNOTS_X, KNOTS_Y, bc_type="natural")(inside), atol=1e-15)
    assert np.abs(ours.value(inside) - SimmSpline(KNOTS_X, KNOTS_Y).value(inside)).max() > 1e-5
    assert abs(ours.value(-3.0) - CubicSpline(KNOTS_X, KNOTS_Y, bc_type="natural")(-3.0)) > 1e-3
    assert float(ours.derivative(-3.0, 2)) == 0.0 and float(ours.derivative(2.5, 1)) == float(ours.derivative(KNOTS_X[-1], 1))


def test_natural_cubic_spline_is_opensims_simm_spline(tmp_path):
    """OpenSim 4.6 renames NaturalCubicSpline (and natCubicSpline) to SimmSpline on reading."""
    from pipeline.model.coupling import function_from_xml
    import xml.etree.ElementTree as ET

    for tag in ("NaturalCubicSpline", "natCubicSpline"):
        theirs = _opensim_function(tmp_path, _xy(tag))
        assert theirs.getConcreteClassName() == "SimmSpline"
        theirs = osim.SimmSpline.safeDownCast(theirs)
        ours = function_from_xml(ET.fromstring(_xy(tag)))
        assert isinstance(ours, SimmSpline)
        for order in (0, 1, 2):
            expected = np.array([_opensim_eval(theirs, x, order) for x in POINTS])
            mine = ours.value(POINTS) if order == 0 else ours.derivative(POINTS, order)
            np.testing.assert_allclose(mine, expected, rtol=0, atol=1e-14 * 10 ** order)


def test_smoothing_gcv_spline_and_ellipsoid_joint_are_refused_by_name(tmp_path):
    text = SUBJECT01.read_text()
    smoothing = tmp_path / "smoothing.osim"
    smoothing.write_text(text.replace("<SimmSpline>", "<GCVSpline><half_order>2</half_order>"
                                      "<error_variance>0.5</error_variance>", 1).replace("</SimmSpline>", "</GCVSpline>", 1))
    with pytest.raises(UnloaderError) as err:
        read_osim(smoothing)
    message = str(err.value)
    assert "smoothing.osim" in message and "joint 'knee_r'" in message and "error_variance" in message
    assert "\n" not in message
    ellipsoid = tmp_path / "ellipsoid.osim"
    write_variant("ball", ellipsoid)
    ellipsoid.write_text(ellipsoid.read_text().replace("BallJoint", "EllipsoidJoint"))
    with pytest.raises(UnloaderError, match=r"ellipsoid.osim.*joint 'back': EllipsoidJoint is not supported"):
        read_osim(ellipsoid)


# --- forward kinematics ----------------------------------------------------------------------

FK_VARIANTS = ["ncs", "gcv", "ball", "gimbal", "free", "planar", "custom_xyz"]


def _poses(cs, names, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(3):
        rows.append([cs.get(n).getDefaultValue() + (0.5 if cs.get(n).getMotionType() == 1 else 0.1) * rng.uniform(-1, 1)
                     for n in names])
    return np.array(rows)


def _opensim_body_poses(model, state, names, coords, bodies):
    cs = model.getCoordinateSet()
    origins, rotations = [], []
    for q in coords:
        for n, v in zip(names, q):
            cs.get(n).setValue(state, float(v), False)
        model.realizePosition(state)
        o, r = [], []
        for b in bodies:
            T = model.getBodySet().get(b).getTransformInGround(state)
            o.append([T.p().get(i) for i in range(3)])
            r.append([[T.R().get(i, j) for j in range(3)] for i in range(3)])
        origins.append(o)
        rotations.append(r)
    return np.array(origins), np.array(rotations)


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    folder = tmp_path_factory.mktemp("variants")
    return {kind: write_variant(kind, folder / f"subject01_{kind}.osim") for kind in VARIANTS}


@pytest.mark.parametrize("kind", FK_VARIANTS)
def test_every_body_pose_matches_opensim(variants, kind):
    model = osim.Model(str(variants[kind]))
    state = model.initSystem()
    km = load_model(variants[kind], brace=False, geometry=False)
    cs = model.getCoordinateSet()
    assert km.coordinate_names == [cs.get(i).getName() for i in range(cs.getSize())]
    coords = _poses(cs, km.coordinate_names)
    origins, rotations, bodies = body_poses(km, coords)
    assert len(bodies) == model.getBodySet().getSize() == 12
    theirs_o, theirs_r = _opensim_body_poses(model, state, km.coordinate_names, coords, bodies)
    assert np.abs(origins - theirs_o).max() < 1e-12
    assert np.abs(rotations - theirs_r).max() < 1e-12
    if kind in ("gcv", "ball", "gimbal", "free", "planar"):
        # the poses tell the substitution apart: the original model at the same values is elsewhere
        original = load_model(SUBJECT01, brace=False, geometry=False)
        full = np.array([[dict(zip(km.coordinate_names, q)).get(n, 0.0) for n in original.coordinate_names] for q in coords])
        other_o, other_r, other_bodies = body_poses(original, full)
        assert other_bodies == bodies
        apart = max(np.abs(other_o - theirs_o).max(), np.abs(other_r - theirs_r).max())
        if kind == "planar":  # Z rotation then X, Y translations: the original pelvis with list, rotation, tz = 0
            assert apart < 1e-12, apart
        else:
            assert apart > (1e-6 if kind == "gcv" else 1e-2), apart


# --- inverse dynamics ------------------------------------------------------------------------

ID_VARIANTS = ["ncs", "gcv", "gimbal", "planar", "custom_xyz"]


@pytest.fixture
def trial_copy(tmp_path):
    for path in TRIAL.iterdir():
        shutil.copy(path, tmp_path / path.name)
    return tmp_path


def _opensim_id(model_file: Path, folder: Path, monkeypatch):
    """OpenSim 4.6's InverseDynamicsTool on subject01 walk 1, 0.4-1.6 s, unfiltered, muscles excluded."""
    from _opensim import opensim_inverse_dynamics

    monkeypatch.chdir(folder)  # the ExternalLoads file names its data file relative to it
    return opensim_inverse_dynamics(osim, model_file, folder / "subject01_walk1_ik.mot", folder / "subject01_walk1_grf.xml",
                                    folder / "opensim", f"{model_file.stem}.sto", window=(0.4, 1.6), cutoff_hz=-1.0)


def _unloader_id(model_file: Path, folder: Path):
    out = folder / f"ours_{model_file.stem}.sto"
    assert main(["-q", "id", str(model_file), str(folder / "subject01_walk1_ik.mot"),
                 str(folder / "subject01_walk1_grf.xml"), "-o", str(out), "--cutoff", "-1"]) == 0
    return read_storage(out)


@pytest.mark.parametrize("kind", ID_VARIANTS)
def test_unloader_id_matches_opensims_inverse_dynamics_tool(variants, kind, trial_copy, monkeypatch):
    model_file = Path(shutil.copy(variants[kind], trial_copy / variants[kind].name))
    reference = _opensim_id(model_file, trial_copy, monkeypatch)
    mine = _unloader_id(model_file, trial_copy)
    assert mine.columns == reference.columns
    assert worst_error_percent(mine, reference) < 0.1


@pytest.mark.parametrize("kind", ["ball", "free"])
def test_ball_and_free_joints_give_opensims_custom_joint_dynamics(variants, kind, trial_copy, monkeypatch):
    """Simbody's Ball and Free mobilizers take the angular velocity (in the parent frame F) as
    their speeds, but OpenSim's InverseDynamicsTool sets them to the IK angles' rates: on the
    Ball/Free model OpenSim's moments of the joints from ground to the child differ (measured:
    up to 10 % of peak at the pelvis; with a Free pelvis 2.2-2.4 % at the knees). We give what
    OpenSim gives for the same motion through the equivalent CustomJoint (custom_back_xyz,
    custom_pelvis_xyz), and, for
    the lumbar Ball, OpenSim's own Ball-model result on every leg joint."""
    model_file = Path(shutil.copy(variants[kind], trial_copy / variants[kind].name))
    equal = {"ball": "custom_back_xyz", "free": "custom_pelvis_xyz"}[kind]
    custom = Path(shutil.copy(variants[equal], trial_copy / variants[equal].name))
    mine = _unloader_id(model_file, trial_copy)
    equivalent = _opensim_id(custom, trial_copy, monkeypatch)
    assert mine.columns == equivalent.columns
    assert worst_error_percent(mine, equivalent) < 0.1
    on_ball_model = _opensim_id(model_file, trial_copy, monkeypatch)
    assert worst_error_percent(mine, on_ball_model) > 1.0  # OpenSim's speeds ≠ the angles' rates
    if kind == "ball":
        legs = [n for n in on_ball_model.columns if not n.startswith(("pelvis", "lumbar"))]
        assert len(legs) == 14
        assert worst_error_percent(mine, on_ball_model, legs) < 0.1


# --- end to end ------------------------------------------------------------------------------

def _run(folder: Path, model: Path, out: str) -> Path:
    argv = ["-q", "run", "--model", str(model), "--kinematics", str(folder / "subject01_walk1_ik.mot"),
            "--loads", str(folder / "subject01_walk1_grf.xml"), "--mass", "72.6", "--height", "1.8",
            "-o", str(folder / out), "--no-html", "--no-plots"]
    assert main(argv) == 0
    return next((folder / out).rglob("*_knee_loads.sto")).parent


def _same_outputs(a: Path, b: Path, rtol: float) -> None:
    for suffix in ("knee_loads", "inverse_dynamics", "brace_control", "unloading_per_torque"):
        sa, sb = (read_storage(next(d.glob(f"*_{suffix}.sto"))) for d in (a, b))
        assert sa.columns == sb.columns, suffix
        np.testing.assert_array_equal(sa.time, sb.time)
        for name in sa.columns:
            x, y = sa.column(name), sb.column(name)
            np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * max(float(np.abs(y).max()), 1e-9),
                                       err_msg=f"{suffix}: {name}")


@pytest.fixture(scope="module")
def runs(variants, tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    for path in TRIAL.iterdir():
        shutil.copy(path, folder / path.name)
    return {kind: _run(folder, model, kind) for kind, model in
            (("original", SUBJECT01), ("ncs", variants["ncs"]), ("custom_xyz", variants["custom_xyz"]),
             ("all", variants["all"]))}


def test_run_with_natural_cubic_splines_is_the_original(runs):
    _same_outputs(runs["ncs"], runs["original"], rtol=1e-12)


def test_run_with_ball_and_free_joints_is_the_equivalent_custom_joints(runs):
    """``all``: NaturalCubicSpline knee, BallJoint back, FreeJoint pelvis; ``custom_xyz``: the
    original's CustomJoints with the same X-Y-Z rotation sequences."""
    _same_outputs(runs["all"], runs["custom_xyz"], rtol=1e-9)


def test_end_to_end_comparison_can_fail(runs):
    """The pelvis rotation order matters to the braced knee's loads: custom_xyz is not the original."""
    with pytest.raises(AssertionError):
        _same_outputs(runs["custom_xyz"], runs["original"], rtol=1e-6)


def test_ball_and_free_joints_say_how_opensims_dynamics_differs(variants, caplog):
    with caplog.at_level("WARNING", logger="pipeline.model.osim"):
        read_osim(variants["all"])
        read_osim(variants["gimbal"])
    messages = [r.getMessage() for r in caplog.records]
    assert len(messages) == 2, messages  # back (Ball) and ground_pelvis (Free); none for the Gimbal
    assert any("joint 'back': BallJoint" in m and "from ground to 'torso'" in m for m in messages)
    assert any("joint 'ground_pelvis': FreeJoint" in m and "of the whole model" in m for m in messages)


def test_a_ball_joint_without_three_coordinates_is_refused_by_name(variants, tmp_path):
    broken = tmp_path / "two.osim"
    text = variants["ball"].read_text()
    start = text.index('<Coordinate name="lumbar_extension"')
    end = text.index("</Coordinate>", start) + len("</Coordinate>")
    broken.write_text(text[:start] + text[end:])
    with pytest.raises(UnloaderError, match=r"two.osim: joint 'back': a BallJoint has 3 coordinates, this one 2"):
        read_osim(broken)
