"""`unloader run` on a single-stride trial: one heel strike of the braced foot on the plates.

subject01 walk1 with its GRF record cut to 0.1-1.7 s keeps one right heel strike (0.618 s) and toe
off (1.409 s), and one left heel strike (1.245 s): no stride of either foot (the full record starts
at a left heel strike, which the cut at 0.1 s, mid-loading, removes). The run must
complete (the normative adduction curve needs heel_strike and stride_time: the events carry
them), and the results and the cohort summary say which gait-cycle source was used.
"""

from __future__ import annotations

import shutil

import h5py
import pytest

from pipeline.cli import main
from pipeline.datasets import trial_files
from pipeline.opensim.storage import read_storage, write_storage
from pipeline.results import read_provenance

FILES = trial_files("subject01_walk1")


def _single_stride_copy(tmp_path, end_s: float = 1.7, start_s: float = 0.1):
    d = tmp_path / "trial"
    d.mkdir()
    for name in ("subject01_walk1_ik.mot", "subject01_walk1_grf.xml"):
        shutil.copy(FILES.kinematics.parent / name, d / name)
    grf = read_storage(FILES.kinematics.parent / "subject01_walk1_grf.mot", rotational=())
    keep = (grf.time >= start_s) & (grf.time <= end_s)
    grf.time, grf.data = grf.time[keep], grf.data[keep]
    write_storage(d / "subject01_walk1_grf.mot", grf)
    return d


def _run(d, *extra):
    return main(["-q", "run", "--kinematics", str(d / "subject01_walk1_ik.mot"), "--loads", str(d / "subject01_walk1_grf.xml"),
                 "--mass", "72.6", "--height", "1.8", "-o", str(d / "out"), "--no-html", "--no-plots", *extra])


@pytest.fixture(scope="module")
def single_stride_run(tmp_path_factory):
    d = _single_stride_copy(tmp_path_factory.mktemp("single"))
    assert _run(d) == 0
    return d / "out" / "trial" / "subject01_walk1.h5"


def test_single_stride_trial_runs_and_says_its_cycle_source(single_stride_run):
    provenance = read_provenance(single_stride_run)
    assert provenance["gait_cycle_source"] == "event ratios"
    assert provenance["gait_cycle_anchor"] == "heel strike"
    start, end = provenance["gait_cycle_s"]
    assert start == pytest.approx(0.618, abs=2e-3)
    assert end - start == pytest.approx(1.234, rel=0.05)  # the measured stride of the uncut trial
    assert provenance["adduction_source"].startswith("normative")
    with h5py.File(single_stride_run, "r") as h5:
        assert h5["summary"].attrs["gait_cycle_source"] == "event ratios"


def test_a_stated_stride_time_is_used_and_recorded(tmp_path):
    d = _single_stride_copy(tmp_path)
    assert _run(d, "--stride-time", "1.25") == 0
    provenance = read_provenance(d / "out" / "trial" / "subject01_walk1.h5")
    assert provenance["gait_cycle_source"] == "stride_time"
    start, end = provenance["gait_cycle_s"]
    assert end - start == pytest.approx(1.25)


def test_too_little_of_the_cycle_is_refused_before_the_dynamics(tmp_path, monkeypatch, capsys):
    import pipeline.dynamics

    def must_not_run(*args, **kwargs):
        raise AssertionError("inverse dynamics ran before the cycle-coverage check")

    monkeypatch.setattr(pipeline.dynamics, "inverse_dynamics", must_not_run)
    d = _single_stride_copy(tmp_path)
    assert _run(d, "--stride-time", "2.4") != 0  # the kinematics (0.4-1.6 s) cover 41 % of it
    err = capsys.readouterr().err
    assert "covers only 41 %" in err and "inverse dynamics ran" not in err
