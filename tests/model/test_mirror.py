"""A right-leg trial mirrored into a left-leg one must give the same knee results, braced on the left.

subject01 walk1 (Gait2354) braced on the right knee, and its mirror image (model, coordinates and
ground reactions mirrored across the sagittal plane by ``_mirror``, the right leg renamed the left
one) braced on the left knee, through every stage (``pipeline.job.compute_stages``): the knee
frame, the intersegmental knee loads, the contact arms, the compartment forces, the unloading
angles, the inertia and gyroscopic rates of the control plant and the brace torques must agree to
numerical precision. Nothing here is produced by the code under test: the mirror is built from
the OpenSim files alone.
"""

from __future__ import annotations

import numpy as np
import pytest
from _mirror import mirror_external_loads, mirror_motion, mirror_osim
from _model_refs import ROOT

from pipeline.config import default_config
from pipeline.job import TrialSpec, compute_stages

DATA = ROOT / "datasets/subject01"


@pytest.fixture(scope="module")
def mirrored_files(tmp_path_factory):
    out = tmp_path_factory.mktemp("mirror")
    negated = mirror_osim(DATA / "subject01_simbody.osim", out / "subject01_mirrored.osim")
    mirror_motion(DATA / "subject01_walk1_ik.mot", out / "walk1_ik.mot", negated)
    mirror_external_loads(DATA / "subject01_walk1_grf.xml", out / "walk1_grf.xml", out / "walk1_grf.mot")
    return out, negated


def _runs(mirrored_files, arms: str):
    out, _ = mirrored_files
    config = default_config().replace("contact", arms=arms)
    common = dict(subject="s", trial="walk1", mass=72.6, height=1.80)
    right = TrialSpec(kinematics=DATA / "subject01_walk1_ik.mot", external_loads=DATA / "subject01_walk1_grf.xml",
                      model=str(DATA / "subject01_simbody.osim"), side="r", **common)
    left = TrialSpec(kinematics=out / "walk1_ik.mot", external_loads=out / "walk1_grf.xml",
                     model=str(out / "subject01_mirrored.osim"), side="l", **common)
    return compute_stages(right, config), compute_stages(left, config)


@pytest.fixture(scope="module")
def fixed_arms(mirrored_files):
    return _runs(mirrored_files, "fixed")


@pytest.fixture(scope="module")
def mesh_arms(mirrored_files):
    return _runs(mirrored_files, "mesh")


def test_mirror_negates_the_mid_line_out_of_plane_coordinates(mirrored_files):
    _, negated = mirrored_files
    assert negated == {"pelvis_list", "pelvis_rotation", "pelvis_tz", "lumbar_bending", "lumbar_rotation"}


def _close(a, b, scale=None, rtol=1e-9):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.max(np.abs(a)) if scale is None else scale
    np.testing.assert_allclose(b, a, rtol=0, atol=rtol * max(scale, 1e-12))


@pytest.mark.parametrize("runs", ["fixed_arms", "mesh_arms"])
def test_left_run_equals_right_run(runs, request):
    right, left = request.getfixturevalue(runs)
    for stage, fields in (("dynamics", ("kam", "kfm")), ("contact", ("F_axial", "M_add", "r_MA", "r_LA", "MCF", "LCF"))):
        for name in fields:
            _close(getattr(right.stages[stage], name), getattr(left.stages[stage], name))
    assert right.stages["contact"].MCF.max() > 1000  # a real stance phase, not two empty runs
    ur, ul = right.stages["unloading"], left.stages["unloading"]
    _close(ur.adduction_angle, ul.adduction_angle)
    for case in ur.cases:
        _close(ur.cases[case].theta_des, ul.cases[case].theta_des)
        _close(ur.cases[case].MCF, ul.cases[case].MCF)
    assert (ur.chosen is None) == (ul.chosen is None)


@pytest.mark.parametrize("runs", ["fixed_arms", "mesh_arms"])
def test_left_brace_torques_equal_right(runs, request):
    right, left = request.getfixturevalue(runs)
    ir, il = right.control_inputs, left.control_inputs
    _close(ir["theta_des"], il["theta_des"], rtol=1e-8)
    # Mirroring maps the femur's (ω_x, ω_y, ω_z) to (−ω_x, −ω_y, ω_z): each rate changes sign,
    # the product in Eq. 10's gyroscopic term (I_bη − I_bζ) ω_η ω_ζ must not.
    _close(ir["omega_eta"], -il["omega_eta"], rtol=1e-8)
    _close(ir["omega_eta"] * ir["omega_zeta"], il["omega_eta"] * il["omega_zeta"], rtol=1e-8)
    assert np.max(np.abs(ir["omega_eta"] * ir["omega_zeta"])) > 0.1  # rad²/s²: the term is not trivially 0
    inertia_r, inertia_l = ir["inertia"], il["inertia"]
    if inertia_r is not None:
        for name in ("frontal", "eta", "zeta", "mass", "com_height"):
            assert getattr(inertia_l, name) == pytest.approx(getattr(inertia_r, name), rel=1e-10)
    cr, cl = right.stages["control"], left.stages["control"]
    for name in ("theta", "torque", "nonlinear"):
        _close(getattr(cr, name), getattr(cl, name), rtol=1e-7)
    sr, sl = right.stages["control_sweep"], left.stages["control_sweep"]
    assert sl.smallest_t_max_nm == pytest.approx(sr.smallest_t_max_nm, rel=1e-9)
