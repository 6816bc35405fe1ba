"""The numpy recursions that keep scipy.signal off the run path equal scipy on real gait data.

``pipeline.filtering._direct_form_2t`` replaces ``scipy.signal.lfilter`` in OpenSim's IIR
low-pass, ``pipeline.load_shift.find_prominent_peaks`` replaces ``scipy.signal.find_peaks``
with a prominence; both are compared with scipy on every column of the shipped trials'
kinematics and ground reaction forces (real, noisy, with flat tops), and on quantised noise.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, find_peaks, lfilter

from pipeline.datasets import trial_files
from pipeline.filtering import _direct_form_2t, _one_pass, lowpass_iir
from pipeline.load_shift import find_prominent_peaks
from pipeline.opensim.storage import read_storage

TRIALS = ("subject01_walk1", "lenhart2015_overground17")


def _columns(name):
    files = trial_files(name)
    from pipeline.opensim.external_loads import external_loads_datafile

    tables = [read_storage(files.kinematics), read_storage(external_loads_datafile(files.external_loads))]
    return [np.asarray(t.data, dtype=float) for t in tables]


@pytest.mark.parametrize("name", TRIALS)
def test_lfilter_replacement_equals_scipy_on_real_data(name):
    for data in _columns(name):
        b, a = butter(3, 0.12)
        zi = np.stack([data[0] * 0.3, data[1] * -0.2, data[2] * 0.1])
        mine = _direct_form_2t(b, a, data, zi)
        ref, _ = lfilter(b, a, data, axis=0, zi=zi)
        assert np.allclose(mine, ref, rtol=1e-13, atol=1e-12 * np.max(np.abs(data)))
        assert np.ptp(mine) > 0


@pytest.mark.parametrize("name", TRIALS)
def test_find_peaks_replacement_equals_scipy_on_real_data(name):
    rng = np.random.default_rng(3)
    signals = [column for data in _columns(name) for column in data.T]
    signals += [np.round(rng.normal(size=400), 1) for _ in range(20)]  # many plateaus
    found = 0
    for x in signals:
        x = np.concatenate([[0.0], x, [0.0]])
        for fraction in (0.0, 0.05, 0.3):
            threshold = fraction * np.max(np.abs(x))
            ref, props = find_peaks(x, prominence=threshold)
            mine, prominences = find_prominent_peaks(x, threshold)
            assert np.array_equal(mine, ref)
            assert np.allclose(prominences, props["prominences"], rtol=0, atol=0)
            found += ref.size
    assert found > 100


@pytest.mark.parametrize("name", TRIALS)
def test_banded_one_pass_equals_the_recursion_and_scipy(name):
    """OpenSim's start-up pass as one banded triangular solve equals the sample-by-sample
    recursion and scipy's lfilter (state primed by y = x on the first three samples) on every
    column of the shipped kinematics and GRF (measured: 1e-15 relative)."""
    from pipeline.filtering import _one_pass_recursive, butterworth3_coefficients

    for data in _columns(name):
        for dt in (0.01, 1 / 600):
            b, a = butterworth3_coefficients(dt, 6.0)
            fast = _one_pass(b, a, data)
            slow = _one_pass_recursive(b, a, data)
            c = b - a
            zi = np.stack([c[1] * data[2] + c[2] * data[1] + c[3] * data[0], c[2] * data[2] + c[3] * data[1], c[3] * data[2]])
            ref = np.concatenate([data[:3], lfilter(b, a, data[3:], axis=0, zi=zi)[0]])
            scale = np.max(np.abs(data))
            assert np.allclose(fast, slow, rtol=1e-12, atol=1e-12 * scale)
            assert np.allclose(fast, ref, rtol=1e-12, atol=1e-12 * scale)
            assert np.ptp(fast) > 0
    assert np.array_equal(_one_pass(b, a, data[:2]), data[:2])  # too short to filter: as OpenSim copies
