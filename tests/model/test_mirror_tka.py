"""The Grand Challenge TKA model mirrored: its implanted right knee becomes a left one (issue #11 item 2).

``DM.osim`` (OpenSim-JAM, a 6-DOF ``knee_r`` CustomJoint holding the implant, JAM ligament and
contact components) with its IK and three-plate GRF, mirrored across the sagittal plane by
``_mirror`` (built without the code under test). Braced on the mirrored left knee, the dynamics
and the knee loads must equal the right run's to numerical precision: the left-knee path of a
6-DOF JAM knee (knee found by structure, knee_add_l measured from its neutral, JointReaction-free
axial force, the frontal moment's lateral sign, the knee meshes the default 'auto' arms attach to
the braced knee) is the right one's mirror image.
"""

from __future__ import annotations

import numpy as np
import pytest
from _mirror import mirror_external_loads, mirror_motion, mirror_osim

from pipeline.config import default_config
from pipeline.job import TrialSpec, _contact, _load_trial, config_for
from pipeline.model import load_model
from pipeline.paths import shipped_file

DM = shipped_file("datasets", "grand_challenge_dm/DM.osim").parent


@pytest.fixture(scope="module", params=["fixed", "auto"])
def runs(request, tmp_path_factory):
    """Right and mirrored-left runs, with the fixed split and with the default arms ('auto': the
    shipped knee meshes placed on the braced knee, mirrored for the left one)."""
    from pipeline.dynamics import inverse_dynamics

    out = tmp_path_factory.mktemp("dm_mirror")
    negated = mirror_osim(DM / "DM.osim", out / "DM_mirrored.osim")
    mirror_motion(DM / "DM_ngait_og1_ik.mot", out / "ik.mot", negated)
    mirror_external_loads(DM / "DM_ngait_og1_external_loads.xml", out / "ext.xml", out / "grf.sto")
    common = dict(subject="dm", trial="og1", mass=69.98, height=1.69)
    specs = {
        "r": TrialSpec(kinematics=DM / "DM_ngait_og1_ik.mot", external_loads=DM / "DM_ngait_og1_external_loads.xml",
                       model=str(DM / "DM.osim"), side="r", **common),
        "l": TrialSpec(kinematics=out / "ik.mot", external_loads=out / "ext.xml", model=str(out / "DM_mirrored.osim"),
                       side="l", **common),
    }
    results = {}
    for side, spec in specs.items():
        config = config_for(spec, default_config().replace("contact", arms=request.param))
        kmodel = load_model(spec.model, geometry=False, side=side)
        trial = _load_trial(spec, config, kmodel)
        dynamics = inverse_dynamics(trial, kmodel, config.dynamics)
        results[side] = kmodel, dynamics, _contact(spec, config, kmodel, trial, dynamics)
    return results


def test_the_mirrored_implant_knee_is_the_left_6dof_knee(runs):
    kmodel, _, _ = runs["l"]
    assert (kmodel.knee.joint_name, kmodel.knee.side) == ("knee_l", "l")
    assert {"knee_add_l", "knee_tx_l", "knee_ty_l", "knee_tz_l"} <= set(kmodel.coordinate_names)


def test_left_knee_loads_equal_the_right_knees(runs):
    (_, dyn_r, con_r), (_, dyn_l, con_l) = runs["r"], runs["l"]
    body_weight = 69.98 * 9.80665
    assert con_r.MCF.max() > body_weight  # a real stance phase
    for name in ("F_axial", "M_add", "MCF", "LCF"):
        a, b = getattr(con_r, name), getattr(con_l, name)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.max(np.abs(a)))
    np.testing.assert_allclose(dyn_l.kam, dyn_r.kam, rtol=0, atol=1e-9 * np.max(np.abs(dyn_r.kam)))


def test_default_arms_are_the_implant_knees_own_on_both_sides(runs):
    """DM's knee seats at its coordinates' defaults (4.1° adduction, 8 mm along the tibia, 9.6 mm
    medio-laterally), where its IK keeps them: the MR surfaces registered there meet on both condyles
    (median arms 24/27 mm on the loaded frames; registered at the zeros they gave 9.6/36.1 mm and the
    fixed split). Right and mirrored left alike."""
    from pipeline.contact_arms import loaded_frames

    for side in ("r", "l"):
        _, _, contact = runs[side]
        if runs["r"][2].config.arms == "fixed":
            pytest.skip("the fixed-split run")
        assert not contact.sources["arms"].startswith("fixed"), contact.sources["arms"]
        loaded = loaded_frames(contact.F_axial)
        r_MA, r_LA = np.median(np.asarray(contact.r_MA)[loaded]), np.median(np.asarray(contact.r_LA)[loaded])
        assert 0.019 < r_MA < 0.031 and 0.019 < r_LA < 0.031 and max(r_MA, r_LA) / min(r_MA, r_LA) < 1.3, (r_MA, r_LA)
