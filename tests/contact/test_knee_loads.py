"""Knee loads from an OpenSim JointReaction table or the muscle-equivalent estimate."""

from __future__ import annotations

from types import SimpleNamespace

from pathlib import Path

import numpy as np
import pytest

from pipeline.contact import knee_loads_from_joint_reaction, knee_loads_from_trial, muscle_equivalent_axial_force
from pipeline.errors import UnloaderError


def table(side, fy, mx):
    p = f"knee_{side}_on_tibia_{side}_in_tibia_{side}_"
    cols = {p + "fy": np.asarray(fy, float), p + "mx": np.asarray(mx, float), p + "fx": np.zeros(len(fy))}
    return SimpleNamespace(time=np.arange(len(fy)) * 0.01, columns=list(cols), column=cols.__getitem__, path=None)


def test_right_knee_signs():
    loads = knee_loads_from_joint_reaction(table("r", [-3125.0], [-71.4]), "r")
    assert loads.F_axial[0] == pytest.approx(3125.0)  # compressive = -fy
    assert loads.M_add[0] == pytest.approx(71.4)  # reaction -mx resists an external adduction moment
    assert "JointReaction" in loads.sources["F_axial"]


def test_left_knee_moment_sign_flips():
    loads = knee_loads_from_joint_reaction(table("l", [-2000.0], [-40.0]), "l")
    assert loads.M_add[0] == pytest.approx(-40.0)


def test_missing_column_is_a_user_error():
    with pytest.raises(UnloaderError, match="fy"):
        knee_loads_from_joint_reaction(table("r", [-1.0], [0.0]), "l")


def test_subject01_sign_convention(s01_contact):
    """The shipped file: peak fy = -3125 N at 1.2 s is late-stance compression with adduction."""
    i = int(np.argmax(s01_contact.F_axial))
    assert s01_contact.F_axial[i] == pytest.approx(3125.28, abs=0.01)
    assert s01_contact.time[i] == pytest.approx(1.2, abs=1e-3)
    assert s01_contact.M_add[i] == pytest.approx(71.43, abs=0.01)  # loads the medial side
    assert s01_contact.MCF[i] > s01_contact.LCF[i]


def test_muscle_equivalent_estimate_and_source():
    assert muscle_equivalent_axial_force(-700.0, -45.0, 0.045) == pytest.approx(1700.0)
    loads = knee_loads_from_trial(
        SimpleNamespace(joint_reaction=None),
        time=[0.0],
        intersegmental_axial_force=[700.0],
        knee_flexion_moment=[40.0],
        knee_adduction_moment=[20.0],
    )
    assert loads.F_axial[0] == pytest.approx(700.0 + 40.0 / 0.045)
    assert loads.sources["F_axial"].startswith("muscle-equivalent")
    assert loads.sources["M_add"] == "RNEA net knee adduction moment"
    with pytest.raises(UnloaderError):
        knee_loads_from_trial(SimpleNamespace(joint_reaction=None), time=[0.0])


def test_net_moment_option_keeps_the_joint_reaction_force():
    trial = SimpleNamespace(joint_reaction=table("r", [-3000.0, -2000.0], [-70.0, -50.0]))
    loads = knee_loads_from_trial(trial, time=[0.0, 0.01, 0.02], knee_adduction_moment=[10.0, 15.0, 20.0], moment_source="net")
    np.testing.assert_allclose(loads.time, [0.0, 0.01])  # the analysed frames the table spans
    np.testing.assert_allclose(loads.F_axial, [3000.0, 2000.0])
    np.testing.assert_allclose(loads.M_add, [10.0, 15.0])
    assert loads.sources["M_add"].startswith("RNEA") and "JointReaction" in loads.sources["F_axial"]
    with pytest.raises(UnloaderError):
        knee_loads_from_trial(trial, moment_source="net")


def named_table(prefix, fy, mx, extra=()):
    cols = {prefix + "fy": np.asarray(fy, float), prefix + "mx": np.asarray(mx, float)}
    cols.update({name: np.zeros(len(fy)) for name in extra})
    return SimpleNamespace(time=np.arange(len(fy)) * 0.01, columns=list(cols), column=cols.__getitem__, path="jr.sto")


def test_columns_from_the_models_knee_joint_and_tibia():
    """A Rajagopal-family left knee writes walker_knee_l_on_tibia_l_in_tibia_l_*."""
    t = named_table("walker_knee_l_on_tibia_l_in_tibia_l_", [-2500.0], [30.0])
    loads = knee_loads_from_joint_reaction(t, "l", joint_name="walker_knee_l", tibia_body="tibia_l")
    assert loads.F_axial[0] == pytest.approx(2500.0) and loads.M_add[0] == pytest.approx(30.0)
    assert "walker_knee_l_on_tibia_l_in_tibia_l_fy" in loads.sources["F_axial"]
    with pytest.raises(UnloaderError, match="knee_l_on_tibia_l_in_tibia_l_fy.*walker_knee_l_on_tibia_l_in_tibia_l_fy"):
        knee_loads_from_joint_reaction(t, "l")  # the default name is not there: the error lists what is


def test_mirrored_knee_gives_the_same_adduction_moment():
    """Mirroring a right leg into a left one (Z → −Z) flips mx; M_add must not change."""
    right = knee_loads_from_joint_reaction(table("r", [-3000.0, -2000.0], [-60.0, 15.0]), "r")
    left = knee_loads_from_joint_reaction(table("l", [-3000.0, -2000.0], [60.0, -15.0]), "l")
    np.testing.assert_allclose(left.M_add, right.M_add)
    np.testing.assert_allclose(left.F_axial, right.F_axial)


def test_in_ground_table_is_refused_with_the_fix():
    t = named_table("knee_r_on_tibia_r_in_ground_", [-1.0], [0.0])
    with pytest.raises(UnloaderError, match="express_in_frame = child"):
        knee_loads_from_joint_reaction(t, "r")


def test_jointreaction_mx_option_on_the_estimate_time():
    """axial_source = 'estimate' with moment_source = 'joint_reaction': the table's M_add on the dynamics time."""
    from pipeline.contact import ContactConfig

    trial = SimpleNamespace(joint_reaction=table("r", [-3000.0, -2000.0], [-70.0, -50.0]))
    loads = knee_loads_from_trial(trial, time=[0.0, 0.005], cfg=ContactConfig(axial_source="estimate"),
                                  intersegmental_axial_force=[500.0, 500.0], knee_flexion_moment=[0.0, 0.0],
                                  knee_adduction_moment=[5.0, 5.0], moment_source="joint_reaction")
    np.testing.assert_allclose(loads.F_axial, [500.0, 500.0])
    np.testing.assert_allclose(loads.M_add, [70.0, 60.0])


class KneeSideCase:
    """One abstract case, one subclass per knee: subject01's JointReaction as the right knee wrote it,
    and mirrored into a left knee (columns *_l, mx negated: Z → −Z flips the X moment)."""

    side = "r"

    def table(self):
        from pipeline.opensim.storage import read_storage

        jr = read_storage(Path(__file__).resolve().parents[2] / "datasets" / "subject01" / "subject01_walk1_jr_knee_in_tibia.sto")
        p = "knee_r_on_tibia_r_in_tibia_r_"
        if self.side == "r":
            return jr
        q = "knee_l_on_tibia_l_in_tibia_l_"
        cols = {q + "fy": np.asarray(jr.column(p + "fy")), q + "mx": -np.asarray(jr.column(p + "mx"))}
        return SimpleNamespace(time=np.asarray(jr.time), columns=list(cols), column=cols.__getitem__, path=None)

    def test_contact_stage_is_the_same_for_either_knee(self):
        from pipeline.contact import ContactConfig, contact_stage

        loads = knee_loads_from_trial(SimpleNamespace(joint_reaction=self.table()), side=self.side)
        res = contact_stage(loads.time, loads.F_axial, loads.M_add, ContactConfig(arms="fixed"))
        assert float(np.max(res.MCF)) == pytest.approx(3348.36, abs=0.01)  # right knee, tissue included
        assert float(np.max(res.tissue_moment)) == pytest.approx(5.42, abs=0.01)


class TestRightKnee(KneeSideCase):
    side = "r"


class TestLeftKnee(KneeSideCase):
    side = "l"


# --------------------------------------------------------------------------- axial_source = "auto"


def _stance_dynamics(n: int = 5):
    """A DynamicsResult-like record with the estimate's columns (700 N net axial force, push-off moments)."""
    names = ["hip_flexion_r_moment", "ankle_angle_r_moment", "hip_adduction_r_moment"]
    cols = {names[0]: np.zeros(n), names[1]: np.full(n, -100.0), names[2]: np.full(n, -60.0)}
    return SimpleNamespace(
        time=np.arange(n) * 0.01, force_names=names, force=cols.__getitem__,
        f_knee_tibia=np.column_stack([np.zeros(n), np.full(n, -700.0), np.zeros(n)]),
        kfm=np.zeros(n), kam=np.full(n, 20.0),
    )


def test_a_given_jointreaction_file_is_used_and_the_estimate_kept_beside_it():
    """Default 'auto': the user's JointReaction file gives F_axial (its −fy), the IK + GRF estimate is
    kept as F_estimate; M_add stays the net moment + the muscles' (never the hinge's mx)."""
    from pipeline.knee_compression import compression_from_dynamics

    dyn = _stance_dynamics()
    loads = knee_loads_from_trial(SimpleNamespace(joint_reaction=table("r", [-2500.0] * 5, [-70.0] * 5)), dynamics=dyn)
    forces, _ = compression_from_dynamics(dyn, "r")
    np.testing.assert_allclose(loads.F_axial, 2500.0)
    np.testing.assert_allclose(loads.F_estimate, forces.F_axial)
    np.testing.assert_allclose(loads.M_add, 20.0 + forces.frontal_moment)
    assert loads.sources["F_axial"].startswith("OpenSim JointReaction")


def test_a_jointreaction_file_of_the_other_knee_is_set_aside_with_a_warning(caplog):
    dyn = _stance_dynamics()
    with caplog.at_level("WARNING"):
        loads = knee_loads_from_trial(SimpleNamespace(joint_reaction=table("l", [-2500.0] * 5, [0.0] * 5)), dynamics=dyn, side="r")
    assert loads.sources["F_axial"].startswith("muscle-group estimate") and loads.F_estimate is None
    assert "no columns of the braced knee" in caplog.text and "knee_l_on_tibia_l_in_tibia_l_fy" in caplog.text
    from pipeline.contact import ContactConfig

    with pytest.raises(UnloaderError, match="lacks"):  # asked for explicitly, it is an error
        knee_loads_from_trial(SimpleNamespace(joint_reaction=table("l", [-2500.0] * 5, [0.0] * 5)), dynamics=dyn, side="r",
                              cfg=ContactConfig(axial_source="joint_reaction"))
    estimate = knee_loads_from_trial(SimpleNamespace(joint_reaction=table("r", [-2500.0] * 5, [0.0] * 5)), dynamics=dyn,
                                     cfg=ContactConfig(axial_source="estimate"))
    assert estimate.sources["F_axial"].startswith("muscle-group estimate")


def test_shipped_trials_run_from_ik_and_grf():
    """The shipped SO JointReaction files are references (tests/contact/test_evidence.py), not inputs."""
    from pipeline.datasets import shipped_trials, trial_files
    from pipeline.job import shipped_spec

    assert trial_files("subject01_walk1").joint_reaction is not None
    assert all(shipped_spec(name).joint_reaction is None for name in shipped_trials())


def test_a_jointreaction_file_shorter_than_the_trial_is_said(caplog):
    dyn = _stance_dynamics(n=9)
    with caplog.at_level("WARNING"):
        loads = knee_loads_from_trial(SimpleNamespace(joint_reaction=table("r", [-2500.0] * 4, [0.0] * 4)), dynamics=dyn)
    assert "covers 0-0.03 s of the analysed 0-0.08 s: F_axial is the muscle-group estimate" in caplog.text
    np.testing.assert_array_equal(loads.time, dyn.time)  # every analysed frame keeps its loads
    np.testing.assert_array_equal(loads.from_file, [True] * 4 + [False] * 5)
    np.testing.assert_allclose(loads.F_axial[:4], 2500.0)
    np.testing.assert_array_equal(loads.F_axial[4:], loads.F_estimate[4:])


def test_a_jointreaction_file_longer_than_the_window_is_cropped_to_it():
    """run --start/--end: the loads are on the analysed frames; the JointReaction frames outside the
    window are left out, not held at the window's end values."""
    dyn = _stance_dynamics(n=4)
    dyn.time = dyn.time + 0.03  # the analysed window 0.03-0.06 s of a file over 0-0.10 s
    loads = knee_loads_from_trial(SimpleNamespace(joint_reaction=table("r", [-2500.0] * 11, [0.0] * 11)), dynamics=dyn)
    np.testing.assert_allclose(loads.time, [0.03, 0.04, 0.05, 0.06])
    assert len(loads.M_add) == len(loads.F_estimate) == len(loads.M_muscle) == 4


def test_joint_reaction_source_without_a_file_is_a_user_error():
    from pipeline.contact import ContactConfig

    with pytest.raises(UnloaderError, match="needs a JointReaction file"):
        knee_loads_from_trial(SimpleNamespace(joint_reaction=None), dynamics=_stance_dynamics(),
                              cfg=ContactConfig(axial_source="joint_reaction"))
