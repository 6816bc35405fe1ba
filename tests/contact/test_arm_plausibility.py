"""``contact.arms = 'auto'`` keeps the mesh arms only where they can be a knee's on the loaded frames.

The MR surfaces give per-frame arms from the knee's pose; kinematics that move the tibia off the
femur's condyles (lenhart2015's plain IK of its 6-DOF knee, before COMAK settles the secondary
coordinates) give a few millimetres where the knee is loaded, and with them a lateral lift-off
on half of stance. The COMAK coordinates of the same walk give 20/20 mm.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

from pipeline.contact_arms import implausible_mesh_arms, loaded_frames


def test_swing_outliers_do_not_reject_arms_that_hold_where_the_knee_is_loaded():
    F = np.array([50.0, 60.0, 1500.0, 2000.0, 1800.0, 40.0])
    r_MA = np.array([0.004, 0.005, 0.020, 0.021, 0.020, 0.030])  # odd only in swing
    r_LA = np.array([0.030, 0.031, 0.022, 0.023, 0.022, 0.012])
    assert implausible_mesh_arms(r_MA, r_LA, loaded_frames(F)) == ""
    assert implausible_mesh_arms(r_MA, r_LA) != ""  # judged on every frame, the swing frames would reject them


def test_arms_of_a_few_millimetres_under_load_are_rejected():
    F = np.array([1500.0, 2000.0, 1800.0, 1900.0])
    reason = implausible_mesh_arms([0.021, 0.020, 0.0053, 0.0054], [0.022, 0.022, 0.0126, 0.0127], loaded_frames(F))
    assert "on loaded frames" in reason and "50 %" in reason


def _contact_with(kinematics_name: str):
    from pipeline.config import default_config
    from pipeline.dynamics import inverse_dynamics
    from pipeline.job import _contact, _load_trial, config_for, load_checked_model, shipped_spec

    spec = shipped_spec("lenhart2015_overground17")
    spec = dataclasses.replace(spec, kinematics=spec.kinematics.with_name(kinematics_name), inverse_dynamics=None,
                               muscle_forces=None)
    config = config_for(spec, default_config())
    kmodel = load_checked_model(spec.model, geometry=True, side=spec.side)
    trial = _load_trial(spec, config, kmodel)
    return _contact(spec, config, kmodel, trial, inverse_dynamics(trial, kmodel, config.dynamics))


@pytest.mark.parametrize("kinematics, mesh", [("walking_values.sto", True), ("overground_17_ik.mot", False)])
def test_lenhart_mesh_arms_hold_on_comak_coordinates_and_not_on_plain_ik(kinematics, mesh, caplog):
    with caplog.at_level(logging.WARNING, logger="pipeline.contact_arms"):
        contact = _contact_with(kinematics)
    assert contact.sources["arms"].startswith("fixed") != mesh, contact.sources["arms"]
    assert any("on loaded frames" in r.message for r in caplog.records) != mesh
    if not mesh:
        np.testing.assert_allclose(contact.r_MA, 0.020)
