"""Which adduction angle the unloading stage gets: measured knee_add_r, else the normative curve."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.errors import UnloaderError
from pipeline.unloading import adduction_angle_for_trial, normative_adduction_angle


def test_measured_coordinate_is_preferred():
    trial = SimpleNamespace(
        time=np.array([0.0, 1.0]),
        coordinate_names=["knee_flex_r", "knee_add_r"],
        coordinate=lambda name: {"knee_add_r": np.array([0.01, 0.03])}[name],
        events=None,
    )
    angle, source = adduction_angle_for_trial(trial, [0.5])
    assert angle[0] == pytest.approx(0.02) and source == "measured knee_add_r"


def test_normative_curve_from_events_otherwise():
    events = SimpleNamespace(heel_strikes=np.array([0.6, 1.8]))
    trial = SimpleNamespace(time=np.array([0.0]), coordinate_names=["knee_angle_r"], events=events)
    angle, source = adduction_angle_for_trial(trial, [0.6, 1.2])
    np.testing.assert_allclose(angle, normative_adduction_angle([0.6, 1.2], 0.6, 1.2))
    assert source.startswith("normative")
    with pytest.raises(UnloaderError):
        adduction_angle_for_trial(SimpleNamespace(coordinate_names=[], events=None), [0.0])


def test_measured_angle_is_taken_from_the_models_neutral_alignment():
    """A JAM TKA model (Grand Challenge DM) holds knee_add_r at its default -4.1 deg: the brace's hinge
    is fitted there, so the angle it tracks is measured from it (and the ±4° hinge stops still fit)."""
    from pipeline.job import neutral_adduction
    from pipeline.model import load_model
    from pipeline.paths import shipped_file

    kmodel = load_model(str(shipped_file("datasets", "grand_challenge_dm/DM.osim")), geometry=False, side="r")
    neutral = neutral_adduction(kmodel, "r")
    assert np.degrees(neutral) == pytest.approx(-4.097, abs=1e-3)  # DM.osim: <default_value>-0.0715...
    assert neutral_adduction(kmodel, "l") == 0.0  # the left knee has no adduction coordinate
    trial = SimpleNamespace(
        time=np.array([0.0, 1.0]),
        coordinate_names=["knee_add_r"],
        coordinate=lambda name: np.array([neutral, neutral + 0.02]),
        events=None,
    )
    angle, source = adduction_angle_for_trial(trial, [0.5], neutral=neutral)
    assert angle[0] == pytest.approx(0.01) and "neutral -4.10 deg" in source


def test_an_adduction_coordinate_named_otherwise_is_found_by_the_knees_structure(tmp_path):
    """DM with its knee coordinates renamed as a JAM-style model names them (``tf_adduction_r``, ...):
    the measured angle is still the one the brace tracks (the red team's run fell back to the
    normative curve: 20.3 N·m of required torque instead of 11.3)."""
    from pipeline.job import adduction_coordinate, neutral_adduction
    from pipeline.model import load_model
    from pipeline.paths import shipped_file

    source = shipped_file("datasets", "grand_challenge_dm/DM.osim")
    renamed = tmp_path / "DM_renamed.osim"
    text = source.read_text()
    for old, new in (("knee_flex_r", "tf_flexion_r"), ("knee_add_r", "tf_adduction_r"), ("knee_rot_r", "tf_rotation_r")):
        text = text.replace(old, new)
    renamed.write_text(text)
    kmodel = load_model(str(renamed), geometry=False, side="r")
    assert adduction_coordinate(kmodel, "r") == "tf_adduction_r"
    assert np.degrees(neutral_adduction(kmodel, "r")) == pytest.approx(-4.097, abs=1e-3)
    trial = SimpleNamespace(time=np.array([0.0, 1.0]), coordinate_names=["tf_flexion_r", "tf_adduction_r"],
                            coordinate=lambda name: np.array([-0.0715, -0.0515]), events=None)
    angle, source_text = adduction_angle_for_trial(trial, [0.5], side="r", neutral=neutral_adduction(kmodel, "r"),
                                                   coordinate=adduction_coordinate(kmodel, "r"))
    assert source_text.startswith("measured tf_adduction_r") and angle[0] == pytest.approx(-0.0615 + 0.0715101, abs=1e-6)
