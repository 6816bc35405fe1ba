"""pipeline.cycle_peaks: first and second peaks of stance against curves of known peaks."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.cycle_peaks import cycle_peaks, first_and_second_peak, stance_percent

BW_N = 700.0  # a 71.4-kg subject, N
PERCENT = np.linspace(0.0, 100.0, 101)


def two_humps(first_bw, first_pct, second_bw, second_pct):
    """A walking-like curve (N): two Gaussian humps of known height and place, zero in swing."""
    return BW_N * (first_bw * np.exp(-((PERCENT - first_pct) / 6.0) ** 2)
                   + second_bw * np.exp(-((PERCENT - second_pct) / 7.0) ** 2))


@pytest.mark.parametrize("humps", [(1.6, 15, 2.7, 47), (2.4, 18, 1.9, 50), (1.2, 12, 1.2, 52)])
def test_peaks_are_the_humps(humps):
    first, second = first_and_second_peak(PERCENT, two_humps(*humps), 62.0, BW_N)
    assert (first.value_bw, first.percent) == pytest.approx(humps[:2], abs=0.01)
    assert (second.value_bw, second.percent) == pytest.approx(humps[2:], abs=0.01)


def test_a_higher_second_peak_does_not_hide_the_first():
    """The first peak is the first half's prominent maximum, not the rising flank of the second
    peak at mid-stance (which is higher than the first peak here)."""
    y = two_humps(0.9, 14, 3.0, 36)
    first, second = first_and_second_peak(PERCENT, y, 62.0, BW_N)
    assert first.percent == 14 and y[31] / BW_N > first.value_bw  # the flank at 31 % is higher
    assert second.percent == 36


def test_nan_past_the_data_is_left_out():
    y = two_humps(1.6, 15, 2.7, 47)
    y[80:] = np.nan  # the cycle runs past the data
    peaks = cycle_peaks({"percent": PERCENT, "MCF": y}, 62.0, BW_N)
    assert peaks["mcf_peak2_bw"] == pytest.approx(2.7, abs=0.01) and "lcf_peak1_bw" not in peaks
    assert np.isnan(first_and_second_peak(PERCENT, np.full(101, np.nan), 62.0, BW_N)[0].value_bw)


def test_stance_percent():
    assert stance_percent(0.618, 1.852, 1.409) == pytest.approx(64.1, abs=0.05)


def test_a_record_starting_after_the_first_peak_has_no_first_peak():
    """Data from 25 % of the cycle on: the first half's highest sample is the edge of a falling
    curve (or the other peak's flank), not a peak; the second peak is kept."""
    y = two_humps(1.6, 15, 2.7, 47)
    y[:25] = np.nan
    first, second = first_and_second_peak(PERCENT, y, 62.0, BW_N)
    assert np.isnan(first.value_bw) and np.isnan(first.percent)
    assert (second.value_bw, second.percent) == pytest.approx((2.7, 47), abs=0.01)


def test_a_partly_covered_half_keeps_a_prominent_peak_and_a_record_ending_early_loses_the_second():
    y = two_humps(1.6, 15, 2.7, 47)
    y[:8] = np.nan  # from 8 %: the first peak at 15 % is still in the data
    first, _ = first_and_second_peak(PERCENT, y, 62.0, BW_N)
    assert (first.value_bw, first.percent) == pytest.approx((1.6, 15), abs=0.01)
    y = two_humps(1.6, 15, 2.7, 47)
    y[40:] = np.nan  # ends at 39 %, rising towards the second peak
    first, second = first_and_second_peak(PERCENT, y, 62.0, BW_N)
    assert first.percent == 15 and np.isnan(second.value_bw)
