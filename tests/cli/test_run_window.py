"""`unloader run --start/--end`: the analysed window, as an ID setup's time_range."""

from __future__ import annotations

import h5py
import pytest

from pipeline.cli import main
from pipeline.paths import data_dir

GAIT2392 = data_dir("datasets") / "gait2392"


def _own(out, *extra):
    return ["run", "--model", str(GAIT2392 / "subject01_gait2392.osim"), "--kinematics", str(GAIT2392 / "subject01_walk1_ik.mot"),
            "--loads", str(GAIT2392 / "subject01_walk1_grf.xml"), "--mass", "72.6", "--height", "1.8",
            "-o", str(out), "--no-plots", "--no-html", *extra]


def test_start_and_end_restrict_the_analysed_window(tmp_path):
    assert main(_own(tmp_path, "--start", "0.6", "--end", "2.2")) == 0
    with h5py.File(tmp_path / "gait2392" / "subject01_walk1.h5") as h5:
        attrs = h5["provenance"].attrs
        start, end = float(attrs["start_time_s"]), float(attrs["end_time_s"])
    # the kinematics are sampled at 60 Hz: the window's ends fall within a sample of the asked times
    assert start == pytest.approx(0.6, abs=1 / 60) and end == pytest.approx(2.2, abs=1 / 60)


def test_an_end_beyond_the_grf_is_one_line(tmp_path, capsys):
    assert main(_own(tmp_path, "--end", "3.0")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "subject01_walk1_grf.mot" in err[0] and "covers 0-2.5 s" in err[0]
    assert not (tmp_path / "gait2392").exists()
