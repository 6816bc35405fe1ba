"""The peaks a run reports are its braced knee's, in its gait cycle: subject01 on Gait2392 analysed
over 0.5-2.5 s holds the right knee's cycle (0.62-1.85 s) and part of the next stance, whose
medial peak is higher. The summary's peaks are the cycle's, and the unloading stage's first and
second MCF peaks (Table 1's "at the second peak") lie in the first and second half of the
cycle's stance."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def gait2392_right(tmp_path_factory):
    from pipeline.config import default_config
    from pipeline.job import compute_stages, config_for, shipped_spec
    from pipeline.trial_summary import summarise

    spec = dataclasses.replace(shipped_spec("gait2392_walk1"), side="r", joint_reaction=None)
    outputs = compute_stages(spec, config_for(spec, default_config()))
    return spec, outputs, summarise(spec, outputs, tmp_path_factory.mktemp("s") / "x.h5", 0.0)


def test_the_window_holds_a_higher_medial_peak_outside_the_cycle(gait2392_right):
    _, outputs, _ = gait2392_right
    contact, events = outputs.stages["contact"], outputs.stages["ingest"].events
    outside = (contact.time < events.cycle_start) | (contact.time > events.cycle_end)
    assert outside.sum() > 10
    assert np.max(contact.MCF[outside]) > np.max(contact.MCF[~outside])  # what the test is about


def test_the_summary_peaks_are_the_cycles(gait2392_right):
    spec, outputs, row = gait2392_right
    contact, events = outputs.stages["contact"], outputs.stages["ingest"].events
    cycle = (contact.time >= events.cycle_start) & (contact.time <= events.cycle_end)
    assert row.peak_mcf_n == pytest.approx(np.max(contact.MCF[cycle]), rel=1e-12)
    assert row.peak_lcf_n == pytest.approx(np.max(contact.LCF[cycle]), rel=1e-12)
    assert row.peak_total_bw * spec.mass * 9.80665 == pytest.approx(np.max(contact.F_axial[cycle]), rel=1e-9)


def test_the_two_mcf_peaks_are_in_the_cycles_stance_halves(gait2392_right):
    from pipeline.gait_events import stance_window

    _, outputs, _ = gait2392_right
    contact, events = outputs.stages["contact"], outputs.stages["ingest"].events
    start, end = stance_window(events)
    middle = 0.5 * (start + end)
    first, second = (contact.time[i] for i in outputs.stages["unloading"].peaks)
    assert start <= first <= middle <= second <= end
    assert events.cycle_start <= start < end < events.cycle_end


def test_the_correction_is_judged_on_the_cycle(gait2392_right):
    """The limits hold on the cycle's frames, where the controller tracks the correction; judged on
    every frame of the window (the next stride's stance included) the same search finds none
    (LCF 3.01 BW at 2.43 s, past the 3-BW limit, with the cycle's own peak 2.82 BW)."""
    from pipeline.load_shift import minimal_correction
    from pipeline.units import STANDARD_GRAVITY

    spec, outputs, _ = gait2392_right
    contact, unloading = outputs.stages["contact"], outputs.stages["unloading"]
    events = outputs.stages["ingest"].events
    cycle = (contact.time >= events.cycle_start) & (contact.time <= events.cycle_end)
    chosen = unloading.chosen
    assert chosen is not None and chosen.meets_medial and chosen.meets_lateral
    bw = spec.mass * STANDARD_GRAVITY
    assert np.max(chosen.LCF[cycle]) <= unloading.config.lateral_max_force_bw * bw
    everywhere, _, message = minimal_correction(contact, unloading.adduction_angle, unloading.profile, unloading.config,
                                                bw, unloading.peaks)
    assert everywhere is None and "no correction meets both limits" in message
