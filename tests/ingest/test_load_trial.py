"""load_trial validation, gait events and gait-cycle normalisation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pipeline.datasets import load_shipped_trial, shipped_trials, trial_files
from pipeline.errors import UnloaderError
from pipeline.ingest import (
    GaitEventConfig,
    contact_intervals,
    cycle_coverage,
    detect_gait_events,
    foot_events,
    gait_cycle,
    load_trial,
    normalise_to_gait_cycle,
)
from pipeline.gait_events import unloaded_level
from pipeline.opensim.external_loads import read_external_loads
from pipeline.paths import shipped_file
from pipeline.trial import GaitEvents

DATA = Path(__file__).resolve().parent / "data"
MINI_XML = DATA / "mini_grf.xml"


def mini(kinematics: str = "valid_v1.mot", xml: Path = MINI_XML, **kwargs):
    kwargs.setdefault("mass", 70.0)
    kwargs.setdefault("height", 1.75)
    return load_trial(DATA / kinematics, xml, **kwargs)


def error_of(**kwargs) -> UnloaderError:
    with pytest.raises(UnloaderError) as info:
        mini(**kwargs)
    return info.value


# --------------------------------------------------------------------------- load_trial


def test_mini_trial_is_loaded_in_si_with_events():
    trial = mini(name="mini")
    assert trial.name == "mini" and trial.coordinate_names == ["pelvis_tx", "knee_angle_r"]
    np.testing.assert_allclose(trial.coordinate("knee_angle_r"), np.deg2rad([10, 20, 30, 40, 50]), atol=1e-15)
    assert [l.body for l in trial.external_loads] == ["calcn_r", "calcn_l"]
    # right half-sine stances start at 0.05 s and 1.05 s: 20 N of 700 N is reached 0.0055 s later
    t_cross = 0.6 * math.asin(20 / 700) / math.pi
    assert trial.events.heel_strikes == pytest.approx([0.05 + t_cross, 1.05 + t_cross], abs=2e-3)
    assert trial.events.toe_offs == pytest.approx([0.65 - t_cross], abs=2e-3)
    assert trial.events.cycle_rule == "stride"
    assert trial.sources["grf"].name == "mini_grf.mot"


def test_subject01_trial_with_all_outputs():
    trial = load_shipped_trial("subject01_walk1")
    assert trial.subject_mass == 72.6 and trial.subject_height == 1.8
    assert trial.coordinates.shape == (73, 23)
    assert trial.inverse_dynamics.data.shape == (73, 23)
    assert trial.joint_reaction.data.shape == (73, 27)
    assert trial.muscle_forces.data.shape == (73, 95)
    assert not any(trial.muscle_forces.rotational)  # muscle forces are never converted
    events = trial.events
    assert events.side == "r" and events.threshold_n == 20.0
    assert events.heel_strikes == pytest.approx([0.6182, 1.8522], abs=1e-3)
    assert events.toe_offs == pytest.approx([0.1648, 1.4086], abs=1e-3)
    assert (events.cycle_start, events.cycle_end) == pytest.approx((0.6182, 1.8522), abs=1e-3)


def test_heel_strikes_agree_with_the_first_grf_sample_above_threshold():
    trial = load_shipped_trial("subject01_walk1")
    right = trial.external_loads[0]
    above = right.force[:, 1] > 20.0
    first_above = right.time[1:][np.diff(above.astype(int)) == 1]
    # the interpolated crossing lies between the last sample below and the first above
    previous = right.time[:-1][np.diff(above.astype(int)) == 1]
    assert np.all(trial.events.heel_strikes <= first_above) and np.all(trial.events.heel_strikes >= previous)


def test_lenhart_trial_uses_the_contralateral_stride():
    trial = load_shipped_trial("lenhart2015_overground17")
    events = trial.events
    assert events.heel_strikes == pytest.approx([1.2628], abs=1e-3)
    assert events.cycle_rule == "contralateral stride"
    # left heel strikes on plates 1 and 3: 0.741 s and 1.7885 s
    assert events.cycle_end - events.cycle_start == pytest.approx(1.7885 - 0.741, abs=2e-3)
    assert cycle_coverage(trial.time, events) == (0.0, 100.0)
    assert trial.inverse_dynamics.time[0] == 1.26


def test_shipped_trial_registry():
    assert shipped_trials()[0] == "subject01_walk1"
    files = trial_files("lenhart2015_overground17")
    assert files.subject_mass == 62.0 and files.model == "lenhart2015" and files.kinematics.name == "walking_values.sto"
    assert files.joint_reaction is None
    with pytest.raises(UnloaderError, match="no shipped trial 'nope'"):
        trial_files("nope")


def test_lenhart_mass_is_the_model_total_mass():
    import xml.etree.ElementTree as ET

    root = ET.parse(trial_files("lenhart2015_overground17").osim).getroot()
    total = sum(float(body.findtext("mass")) for body in root.iter("Body") if body.find("mass") is not None)
    assert total == pytest.approx(trial_files("lenhart2015_overground17").subject_mass, abs=1e-6)


def test_grf_not_covering_an_explicit_window():
    error = error_of(xml=DATA / "short_grf.xml", window=(None, 0.4))
    assert Path(error.file).name == "short_grf.mot"
    assert "0-0.3 s" in str(error) and "0-0.4 s" in str(error) and "valid_v1.mot" in str(error)


def test_without_a_window_the_analysis_is_restricted_to_the_grf_with_one_warning(caplog):
    with caplog.at_level("WARNING", logger="pipeline.ingest"):
        trial = mini(xml=DATA / "short_grf.xml")
    restricted = [r for r in caplog.records if "the part the GRF covers" in r.getMessage()]
    assert len(restricted) == 1 and "short_grf.mot" in restricted[0].getMessage()
    assert trial.window == pytest.approx((0.0, 0.3))
    assert trial.time[-1] == pytest.approx(0.4)  # every kinematics row is kept (the filter sees them)


def test_shipped_gait2392_ik_longer_than_its_grf_is_analysed_where_the_grf_is(caplog):
    """The shipped Gait2392 trial: IK 0.5-4 s, GRF 0-2.5 s (OpenSim's own example files)."""
    with caplog.at_level("WARNING", logger="pipeline.ingest"):
        trial = load_shipped_trial("gait2392_walk1")
    assert trial.window == pytest.approx((0.5, 2.5))
    assert sum("the part the GRF covers" in r.getMessage() for r in caplog.records) == 1
    files = trial_files("gait2392_walk1")
    with pytest.raises(UnloaderError, match="must cover the analysed window"):
        load_trial(files.kinematics, files.external_loads, mass=files.subject_mass, height=1.8, window=(0.5, 3.0))


def test_coordinates_the_model_does_not_have_are_ignored_with_one_warning(caplog):
    with caplog.at_level("WARNING", logger="pipeline.ingest"):
        trial = mini(kinematics="unknown_coordinate.mot", model_coordinates=["pelvis_tx", "knee_angle_r"])
    assert trial.coordinate_names == ["pelvis_tx", "knee_angle_r"]
    warnings = [r for r in caplog.records if "not coordinates of the model" in r.getMessage()]
    assert len(warnings) == 1 and "brace_angle_r" in warnings[0].getMessage()


def test_the_strict_coordinate_check_still_names_the_column():
    from pipeline.ingest import check_model_coordinates
    from pipeline.opensim.storage import read_storage

    with pytest.raises(UnloaderError) as info:
        check_model_coordinates(read_storage(DATA / "unknown_coordinate.mot"), ["pelvis_tx", "knee_angle_r"])
    error = info.value
    assert Path(error.file).name == "unknown_coordinate.mot" and error.line == 7 and error.column == 4
    assert "brace_angle_r" in str(error)


def test_model_coordinate_mapping_decides_the_rotational_columns():
    trial = mini(model_coordinates={"pelvis_tx": False, "knee_angle_r": True})
    np.testing.assert_array_equal(trial.coordinate("pelvis_tx"), [0.5, 0.55, 0.6, 0.65, 0.7])


def test_angles_in_degrees_declared_as_radians():
    error = error_of(kinematics="degrees_declared_radians.mot")
    assert error.line == 12 and error.column == 3
    assert "inDegrees=no" in str(error) and "knee_angle_r" in str(error)


def test_angles_in_radians_declared_as_degrees():
    error = error_of(kinematics="radians_declared_degrees.mot")
    assert error.line == 5 and "look like radians" in str(error)


def test_too_few_rows_in_the_kinematics():
    error = error_of(kinematics="too_few_rows.mot")
    assert "at least 4" in str(error) and Path(error.file).name == "too_few_rows.mot"
    trial = mini(kinematics="too_few_rows.mot", gait=GaitEventConfig(min_rows=3))
    assert trial.coordinates.shape == (3, 2)


@pytest.mark.parametrize(("mass", "height"), [(0.0, 1.7), (-70.0, 1.7), (70.0, 0.0), (70.0, float("nan"))])
def test_non_positive_mass_or_height(mass, height):
    with pytest.raises(UnloaderError, match="subject (mass|height) must be a positive number"):
        mini(mass=mass, height=height)


def test_outputs_that_do_not_overlap_the_kinematics():
    lenhart_id = shipped_file("datasets", "lenhart2015/walking_inverse_dynamics.sto")
    error = error_of(inverse_dynamics=lenhart_id)
    assert Path(error.file).name == "walking_inverse_dynamics.sto" and "does not overlap" in str(error)


def test_malformed_kinematics_error_comes_through_load_trial():
    error = error_of(kinematics="nan_cell.mot")
    assert (error.line, error.column) == (11, 3)


def test_no_load_on_the_tracked_side():
    with pytest.raises(UnloaderError, match="no ExternalForce acts on a body of side 'l'"):
        mini(xml=DATA / "disabled_left.xml", gait=GaitEventConfig(side="l"))


@pytest.mark.parametrize(
    "changes", [dict(side="x"), dict(threshold_n=-1.0), dict(min_rows=1), dict(min_contact_s=float("nan"))]
)
def test_gait_config_is_validated(changes):
    with pytest.raises(UnloaderError, match=r"\[gait\]"):
        GaitEventConfig(**changes)


def test_gait_section_is_part_of_the_run_configuration():
    from pipeline.config import config_to_toml, default_config

    config = default_config()
    assert config.gait == GaitEventConfig()
    text = config_to_toml(config)
    assert "[gait]" in text and "threshold_n = 20.0" in text


# --------------------------------------------------------------------------- events and cycles


def test_contact_hysteresis_bridges_gaps_and_drops_blips():
    t = np.arange(0, 1.0, 0.01)
    force = np.where((t > 0.2) & (t < 0.7), 500.0, 0.0)
    force[45] = 5.0  # a one-sample drop below threshold inside stance: bridged
    force[85] = 100.0  # a 10 ms spike in swing: dropped
    assert contact_intervals(t, force, 20.0, min_contact_s=0.1, min_gap_s=0.05) == [(21, 69)]


PLATE_HZ = 1200.0  # DM's force plates


def _three_stances():
    """(time s, vertical GRF N) of a clean plate at PLATE_HZ over 3 s: stances of 0.65 s at 0.4,
    1.5 and 2.6 s (1.1-s strides), each rising to 700 N (~a body weight), exact zeros between."""
    t = np.arange(0, 3.0, 1 / PLATE_HZ)
    clean = np.zeros_like(t)
    for strike in (0.4, 1.5, 2.6):
        phase = (t - strike) / 0.65
        inside = (phase > 0) & (phase < 1)
        clean[inside] = 700.0 * np.sin(np.pi * phase[inside]) ** 0.5
    return t, clean


def test_plate_noise_in_swing_is_no_contact():
    """A raw export's unloaded plate: white noise σ 8 N (+ 3 N of 50-Hz hum) crossing 20 N for
    longer than 0.1 s once bridged (the red team's case gave a 0.49-s "stride" and first peaks of
    0.46 BW). Only the stances, peaking at body weight, are contacts; their heel strikes are the
    clean plate's within two samples (bridged noise no longer moves them 38 ms early)."""
    rng = np.random.default_rng(6)
    t, clean = _three_stances()
    noisy = clean + rng.normal(0.0, 8.0, t.size) + 3.0 * np.sin(2 * np.pi * 50 * t)
    config = GaitEventConfig()
    assert len(contact_intervals(t, np.abs(noisy), 20.0, min_contact_s=0.1)) == 3
    strikes, _ = foot_events(t, noisy, config)
    clean_strikes, _ = foot_events(t, clean, config)
    assert len(strikes) == 3 and np.abs(strikes - clean_strikes).max() < 2 / PLATE_HZ


def test_one_glitch_sample_does_not_set_the_scale_of_a_stance():
    """A single 5000-N sample in a stance (a plate glitch): the contacts are still the three stances
    (judged against the most loaded lasting run's median load, not its highest sample), and a treadmill
    plate both feet share, never unloaded, has no 'unloaded level'."""
    t, clean = _three_stances()
    glitch = clean.copy()
    glitch[int(0.7 * PLATE_HZ)] = 5000.0
    strikes, _ = foot_events(t, glitch, GaitEventConfig())
    np.testing.assert_allclose(strikes, foot_events(t, clean, GaitEventConfig())[0])
    both_feet = 575.0 + 300.0 * np.abs(np.sin(2 * np.pi * t / 1.1))
    assert unloaded_level(both_feet) is None


def test_a_plate_not_zeroed_still_gives_the_stances(caplog):
    """25 N on the unloaded plate (above the 20-N threshold): the foot was 'in contact' all along,
    the cycle taken from periodicity and no first peak. The plate's unloaded level is found and
    the threshold taken above it, with a warning; a stance-only record has no such level."""
    t, clean = _three_stances()
    with caplog.at_level("WARNING"):
        strikes, offs = foot_events(t, clean + 25.0, GaitEventConfig(), "l")
    clean_strikes, clean_offs = foot_events(t, clean, GaitEventConfig())
    assert len(strikes) == 3 and np.abs(strikes - clean_strikes).max() < 0.005 and np.abs(offs - clean_offs).max() < 0.005
    assert any("reads 25 N while unloaded" in r.message for r in caplog.records)
    strikes, offs = foot_events(t, clean - 25.0, GaitEventConfig(), "l")  # reading below zero: no late heel strike
    assert np.abs(strikes - clean_strikes).max() < 0.005 and np.abs(offs - clean_offs).max() < 0.005
    # 15 N of offset with σ 3 N of noise: bursts over 20 N all along, bridged onto the stances
    noisy = clean + 15.0 + np.random.default_rng(15).normal(0.0, 3.0, t.size)
    strikes, offs = foot_events(t, noisy, GaitEventConfig(), "l")
    assert len(strikes) == 3 and np.abs(strikes - clean_strikes).max() < 0.005 and np.abs(offs - clean_offs).max() < 0.005
    stance = (t > 0.4) & (t < 1.05)
    assert unloaded_level(clean[stance] + 30.0) is None and unloaded_level(clean) == 0.0


def test_contacts_cut_by_the_record_are_kept():
    t = np.arange(10) * 0.01
    force = np.array([100, 100, 0, 0, 0, 0, 0, 0, 100, 100.0])
    intervals = contact_intervals(t, force, 20.0, min_contact_s=0.1)
    assert intervals == [(0, 1), (8, 9)]
    strikes, offs = foot_events(t, force, GaitEventConfig())
    assert len(strikes) == 1 and len(offs) == 1  # neither record edge is an event


def test_threshold_crossing_is_interpolated():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    force = np.array([0.0, 10.0, 30.0, 300.0, 30.0, 10.0, 0.0])
    strikes, offs = foot_events(t, force, GaitEventConfig(min_contact_s=0.0))
    assert strikes == pytest.approx([0.15]) and offs == pytest.approx([0.45])


def test_gait_cycle_rules():
    assert gait_cycle(np.array([0.2, 1.2, 2.2]), np.array([]), (1.0, 2.0)) == (1.2, 2.2, "stride")
    assert gait_cycle(np.array([0.2, 1.2, 2.2]), np.array([]), (0.0, 1.1)) == (0.2, 1.2, "stride")
    start, end, rule = gait_cycle(np.array([0.5]), np.array([0.0, 1.1, 2.1]), (0.0, 2.0))
    assert (start, rule) == (0.5, "contralateral stride") and end == pytest.approx(1.55)
    assert gait_cycle(np.array([0.5]), np.array([]), (0.0, 2.0)) == (0.0, 2.0, "window")


def test_normalisation_is_exact_for_linear_data_and_nan_where_uncovered():
    events = GaitEvents("r", np.array([1.0, 2.0]), np.array([1.6]), 20.0, 1.0, 2.0, "stride")
    time = np.linspace(0.5, 1.8, 131)
    values = np.column_stack([3.0 * time, -time])
    percent, out = normalise_to_gait_cycle(time, values, events)
    assert percent.shape == (101,) and out.shape == (101, 2)
    covered = percent <= 80.0 + 1e-9
    np.testing.assert_allclose(out[covered, 0], 3.0 * (1.0 + percent[covered] / 100.0), rtol=1e-12)
    assert np.isnan(out[~covered]).all()
    assert cycle_coverage(time, events) == (0.0, 80.0)


def test_a_record_starting_a_fraction_of_a_frame_after_the_heel_strike_has_its_0_percent():
    """IK at 120 Hz starting 2.4 ms (0.3 frame) after the heel strike, as a crop at the plate
    contact gives (red team 6, DM): 0 % takes the first frame instead of a NaN; a point half a
    frame or more outside stays NaN."""
    events = GaitEvents("l", np.array([2.4059, 3.5541]), np.array([3.1]), 120.0, 2.4059, 3.5541, "stride")
    time = 2.4083 + np.arange(100) / 120.0  # ends at 3.2333 s, long before the cycle's end
    percent, out = normalise_to_gait_cycle(time, 3.0 * time, events)
    assert out[0] == 3.0 * time[0] and np.isfinite(out[: int(percent[percent <= 71.5][-1]) + 1]).all()
    assert np.isnan(out[percent > 72.0]).all()
    late = GaitEvents("l", np.array([2.4083 - 0.6 / 120.0, 3.5541]), np.array([3.1]), 120.0, 2.4083 - 0.6 / 120.0, 3.5541, "stride")
    assert np.isnan(normalise_to_gait_cycle(time, 3.0 * time, late)[1][0])


def test_subject01_knee_over_the_gait_cycle():
    trial = load_shipped_trial("subject01_walk1")
    percent, knee = normalise_to_gait_cycle(trial.time, trial.coordinate("knee_angle_r"), trial.events)
    lo, hi = cycle_coverage(trial.time, trial.events)
    assert lo == 0.0 and hi == pytest.approx(100 * (1.6 - 0.6182) / (1.8522 - 0.6182), abs=0.1)
    assert np.isfinite(knee[percent <= 80]).all() and np.isnan(knee[percent >= 81]).all()  # 80 %: 5 ms past the last frame
    # near heel strike the knee is nearly straight (gait2392: flexion negative), in swing flexed ~-60 deg
    assert abs(math.degrees(knee[0])) < 15 and math.degrees(np.nanmin(knee)) < -50


def test_detect_events_on_the_whole_record_without_window():
    loads = read_external_loads(shipped_file("datasets", "subject01/subject01_walk1_grf.xml"))
    left = detect_gait_events(loads, GaitEventConfig(side="l"))
    # the record starts at a left heel strike: 20.5 N on its first sample, rising (10 % of the contact's peak at most)
    assert left.heel_strikes == pytest.approx([0.0, 1.2453, 2.4590], abs=2e-3)
    assert left.cycle_rule == "stride"
