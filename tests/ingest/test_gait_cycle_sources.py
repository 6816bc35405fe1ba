"""The gait cycle of single-stride trials (issue #11 item 3): each source, its order, its accuracy.

Accuracy is measured against something the estimate did not use: trials whose braced foot has
two heel strikes are given only the first, and the estimate is compared with the measured
stride (heel strike to heel strike on the force plates).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.datasets import load_shipped_trial
from pipeline.gait_events import (
    FootEvents,
    GaitEventConfig,
    build_gait_cycle,
    detect_gait_events,
    kinematics_period,
)
from pipeline.ingest import load_trial
from pipeline.opensim.storage import read_storage
from pipeline.paths import data_dir

DATASETS = data_dir("datasets")
NONE = np.array([])

# (kinematics, external loads, braced side): trials whose braced foot has two heel strikes
TWO_STRIDE_TRIALS = {
    "walk_armless r": ("walk_armless/subject_walk_armless_coordinates.mot", "walk_armless/subject_walk_armless_external_loads.xml", "r"),
    "subject01 r": ("subject01/subject01_walk1_ik.mot", "subject01/subject01_walk1_grf.xml", "r"),
    "subject01 l": ("subject01/subject01_walk1_ik.mot", "subject01/subject01_walk1_grf.xml", "l"),
    "rajagopal r": ("rajagopal_walk/coordinates.sto", "rajagopal_walk/grf_walk.xml", "r"),
}


def trial_events(name: str):
    kinematics, loads, side = TWO_STRIDE_TRIALS[name]
    trial = load_trial(DATASETS / kinematics, DATASETS / loads, mass=70.0, height=1.75, gait=GaitEventConfig(side=side))
    return trial, trial.events


def first_stride_only(events):
    """The braced foot's first heel strike and what follows; the other foot's events as they are."""
    hs = float(events.heel_strikes[0])
    measured = float(events.heel_strikes[1] - hs)
    braced = FootEvents(np.array([hs]), events.toe_offs[events.toe_offs > hs])
    other = FootEvents(events.other_heel_strikes, events.other_toe_offs)
    return hs, measured, braced, other


@pytest.mark.parametrize("name", sorted(TWO_STRIDE_TRIALS))
def test_event_ratios_estimate_the_measured_stride_within_5_percent(name):
    trial, events = trial_events(name)
    hs, measured, braced, other = first_stride_only(events)
    one_plate_other = FootEvents(other.heel_strikes[:1], other.toe_offs)  # no contralateral stride either
    cycle = build_gait_cycle(braced, one_plate_other, (trial.time[0], trial.time[-1]))
    assert cycle.source == "event ratios" and cycle.start == hs
    assert cycle.stride_time == pytest.approx(measured, rel=0.05)


@pytest.mark.parametrize(
    ("kinematics", "measured"),
    [
        ("walk_armless/subject_walk_armless_coordinates.mot", 1.1443),  # right heel strikes 0.2674, 1.4117 s
        ("gait2392/subject01_walk1_ik.mot", 1.2343),  # subject01 right heel strikes 0.618, 1.852 s
        ("lenhart2015/overground_17_ik.mot", 1.0477),  # lenhart2015 left heel strikes 0.7407, 1.7884 s
    ],
)
def test_kinematics_periodicity_matches_the_measured_stride_within_2_percent(kinematics, measured):
    period = kinematics_period(read_storage(DATASETS / kinematics))
    assert period == pytest.approx(measured, rel=0.02)


def test_periodicity_needs_one_and_a_half_periods():
    table = read_storage(DATASETS / "rajagopal_walk/coordinates.sto")  # 1.35 s of a 1.14 s stride
    assert kinematics_period(table) is None


def test_periodicity_is_used_when_no_event_gives_the_stride():
    table = read_storage(DATASETS / "walk_armless/subject_walk_armless_coordinates.mot")
    cycle = build_gait_cycle(FootEvents(np.array([0.2674]), NONE), FootEvents(NONE, NONE), (0.0, 2.37), kinematics=table)
    assert cycle.source == "periodicity" and cycle.start == 0.2674
    assert cycle.stride_time == pytest.approx(1.1443, rel=0.02)


def test_a_toe_off_places_the_cycle_when_the_heel_strike_is_missing():
    cycle = build_gait_cycle(FootEvents(NONE, np.array([1.62])), FootEvents(NONE, NONE), (0.5, 2.5),
                             GaitEventConfig(stride_time_s=1.0))
    assert cycle.source == "stride_time" and cycle.anchor == "toe off"
    assert cycle.start == pytest.approx(1.0) and cycle.end == pytest.approx(2.0)


def test_the_order_of_preference():
    two = FootEvents(np.array([1.0, 2.1]), np.array([1.65]))
    one = FootEvents(np.array([1.0]), np.array([1.65]))
    other_two = FootEvents(np.array([0.45, 1.5]), np.array([0.6, 1.12]))
    other_one = FootEvents(np.array([1.5]), np.array([1.12]))
    window = (0.9, 2.2)
    stated = GaitEventConfig(stride_time_s=1.2)
    assert build_gait_cycle(two, other_two, window, stated).source == "stride"  # measured beats stated
    assert build_gait_cycle(two, other_two, window, stated).stride_time == pytest.approx(1.1)
    assert build_gait_cycle(one, other_two, window).source == "contralateral stride"
    assert build_gait_cycle(one, other_two, window).stride_time == pytest.approx(1.05)
    assert build_gait_cycle(one, other_two, window, stated).source == "stride_time"  # stated beats estimates
    assert build_gait_cycle(one, other_one, window).source == "event ratios"
    lone = build_gait_cycle(FootEvents(NONE, NONE), FootEvents(NONE, NONE), window)
    assert (lone.source, lone.start, lone.end) == ("window", 0.9, 2.2)


def test_implausible_event_delays_are_not_stretched_into_a_stride():
    # a toe off 3 s after the heel strike is another contact, not this stride's 62 %
    cycle = build_gait_cycle(FootEvents(np.array([1.0]), np.array([4.0])), FootEvents(NONE, NONE), (0.9, 5.0))
    assert cycle.source == "window"


def test_lenhart_single_heel_strike_gets_a_complete_cycle():
    trial = load_shipped_trial("lenhart2015_overground17")
    events = trial.events
    assert len(events.heel_strikes) == 1 and events.cycle_source == "contralateral stride"
    assert events.heel_strike == pytest.approx(1.2628, abs=1e-3)
    assert events.stride_time == pytest.approx(1.0477, abs=1e-3)


def test_events_always_carry_heel_strike_and_stride_time():
    trial, events = trial_events("walk_armless r")
    loads = [l for l in trial.external_loads]
    one_plate = [l for l in loads if l.body.endswith("_r")]  # the braced foot's plate only: 2 heel strikes
    ev = detect_gait_events(one_plate, GaitEventConfig(), window=(0.0, 2.37))
    assert ev.cycle_source == "stride" and ev.stride_time == pytest.approx(1.1443, abs=1e-3)
    left = detect_gait_events(loads, GaitEventConfig(side="l"), window=(0.0, 2.37), kinematics=read_storage(
        DATASETS / "walk_armless/subject_walk_armless_coordinates.mot"))
    assert len(left.heel_strikes) == 1 and np.isfinite(left.heel_strike) and left.stride_time > 0
    assert left.cycle_source == "contralateral stride"


# --------------------------------------------------------------------------- records cut at the plate


def cut_loads(loads, start: float, end: float):
    """The external loads with only their samples in [start, end] s (a lab's crop)."""
    import dataclasses

    out = []
    for load in loads:
        keep = (load.time >= start) & (load.time <= end)
        out.append(dataclasses.replace(load, time=load.time[keep], force=load.force[keep], point=load.point[keep],
                                       torque=load.torque[keep]))
    return out


def right_stance():
    """subject01 walk1's right foot: heel strike 0.618 s, toe off 1.409 s, next heel strike 1.852 s
    (600 Hz force plates), and its loads."""
    trial = load_shipped_trial("subject01_walk1")
    return trial.external_loads, trial.events


def test_a_record_cut_at_the_plate_contact_has_its_heel_strike_and_toe_off_at_its_ends():
    """A stance-only export whose GRF starts with the foot already on the plate (first sample above
    the 20-N threshold) keeps its heel strike there, and its toe off at its last sample: within
    one 600-Hz sample of the full record's, and the cycle from their usual phases (was: the
    stance taken for the whole cycle)."""
    loads, full = right_stance()
    hs, to = float(full.heel_strikes[0]), float(full.toe_offs[full.toe_offs > full.heel_strikes[0]][0])
    first_loaded = min(t for t in loads[0].time if t > hs)
    last_loaded = max(t for t in loads[0].time if t < to)
    cut = cut_loads(loads, first_loaded, last_loaded)
    events = detect_gait_events(cut, GaitEventConfig(side="r"))
    assert events.heel_strikes[0] == pytest.approx(hs, abs=1 / 600) and events.toe_offs[-1] == pytest.approx(to, abs=1 / 600)
    assert events.cycle_rule == "event ratios"
    assert events.cycle_end - events.cycle_start == pytest.approx(full.heel_strikes[1] - hs, rel=0.05)


def test_a_record_starting_in_the_falling_tail_of_a_stance_has_no_heel_strike_there():
    loads, full = right_stance()
    to = float(full.toe_offs[full.toe_offs > full.heel_strikes[0]][0])
    events = detect_gait_events(cut_loads(loads, to - 0.02, 2.5), GaitEventConfig(side="r"))  # 20 ms before toe off
    assert not np.any(np.isclose(events.heel_strikes, to - 0.02, atol=1e-3))
    assert events.toe_offs[0] == pytest.approx(to, abs=1 / 600)


def test_a_trial_from_mid_stance_to_the_next_heel_strike_takes_the_cycle_ending_there():
    """The right foot from its mid-stance (1.0 s) to its next heel strike (1.852 s) and a little
    after: the cycle ending at that heel strike (75 % of it covered), not the one starting there
    (3 %), with the measured stride within 5 % (from the toe off before it at -38 % and the left
    heel strike at -50 %; one left heel strike only, so no contralateral stride)."""
    loads, full = right_stance()
    hs2 = float(full.heel_strikes[1])
    events = detect_gait_events(cut_loads(loads, 1.0, hs2 + 0.03), GaitEventConfig(side="r"))
    assert events.cycle_rule == "event ratios" and len(events.other_heel_strikes) == 1
    assert events.cycle_anchor == "next heel strike" and events.cycle_end == pytest.approx(hs2)
    assert events.cycle_end - events.cycle_start == pytest.approx(hs2 - full.heel_strikes[0], rel=0.05)


def test_a_stride_before_the_kinematics_lends_its_time_to_the_heel_strike_they_cover():
    """subject01's left foot with the GRF record cut at 2.3 s: heel strikes at 0.0 s (the record's
    first sample) and 1.245 s only. The stride 0-1.245 s lies mostly before the IK (0.4-1.6 s
    analysed from 0.5 s); its measured time, from the heel strike at 1.245 s, gives the cycle the
    window covers (red team 5: R5-1), not the stride itself."""
    loads, _ = right_stance()
    events = detect_gait_events(cut_loads(loads, 0.0, 2.3), GaitEventConfig(side="l"), window=(0.5, 2.3))
    assert events.heel_strikes == pytest.approx([0.0, 1.2453], abs=2e-3)
    assert events.cycle_rule == "stride" and events.cycle_anchor == "heel strike"
    assert (events.cycle_start, events.cycle_end) == pytest.approx((1.2453, 2 * 1.2453), abs=3e-3)


# --------------------------------------------------------------------------- which of several strides


def _strides(strikes, window, prefer=None):
    none = np.array([])
    return build_gait_cycle(FootEvents(np.asarray(strikes), none), FootEvents(none, none), window, prefer=prefer)


def test_of_equal_strides_the_first_clear_of_the_data_edges_whatever_the_sampling():
    """Treadmill-like: heel strikes every 1.214 s from the data's first sample (red team 10: the first, edge,
    stride at 200 Hz and the second at 100 Hz, by a rounding tie). A stride 1 ms longer does not win."""
    for strikes in ([0.0, 1.214, 2.4275, 3.641], [0.0, 1.2145, 2.427, 3.6415], [0.0, 1.2135, 2.428, 3.641]):
        cycle = _strides(strikes, (0.0, 4.85))
        assert (cycle.start, cycle.source) == (strikes[1], "stride"), strikes
    inside = _strides([0.3, 1.514, 2.728], (0.0, 4.0))  # the first stride is clear of the edges: it is taken
    assert inside.start == 0.3


def test_a_jointreaction_file_draws_the_cycle_to_the_stride_it_covers():
    strikes = [0.0, 1.214, 2.427, 3.641]
    assert _strides(strikes, (0.3, 4.85), prefer=(2.415, 3.649)).start == 2.427
    assert _strides(strikes, (0.3, 4.85), prefer=(1.2, 2.43)).start == 1.214
    # the analysed window still rules: a file over a stride the window cuts does not move the cycle off a whole one
    assert _strides(strikes, (0.3, 3.0), prefer=(2.415, 3.649)).start == 1.214


def test_the_summary_names_the_stride_of_the_trial():
    from pipeline.trial import GaitEvents

    events = GaitEvents("l", np.array([0.0, 1.214, 2.427, 3.641]), np.array([]), 20.0, 1.214, 2.427, "stride")
    assert events.stride_number == (2, 3)
    assert GaitEvents("l", np.array([1.0]), np.array([]), 20.0, 1.0, 2.2, "event ratios").stride_number is None
