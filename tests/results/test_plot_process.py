"""The run's plotting process (pipeline.job._PlotProcess): forked before the trial is computed,
it draws the stages it is sent, reports its failures, and is stopped when the run stops first."""

from __future__ import annotations

import os

import pytest

from pipeline.errors import UnloaderError
from pipeline.job import _PlotProcess


@pytest.fixture(scope="module")
def stages():
    from pipeline.config import default_config
    from pipeline.job import compute_stages, config_for, shipped_spec

    spec = shipped_spec("subject01_walk1")
    return compute_stages(spec, config_for(spec, default_config())).stages


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_the_child_draws_every_plot(stages, tmp_path):
    plotter = _PlotProcess()
    assert plotter.process is not None and plotter.process.pid != os.getpid()  # a process of its own
    pid = plotter.process.pid
    plotter.draw(stages, tmp_path / "plots")
    figures = plotter.wait()
    assert [p.name for p in figures] == ["knee_moments.png", "penetration_depth.png", "compartment_forces.png",
                                         "separation_angle.png", "adduction_tracking.png", "brace_torque.png",
                                         "torque_sweep.png", "unloading_per_torque.png"]
    assert all(p.is_file() and p.stat().st_size > 10_000 for p in figures)
    plotter.stop()
    assert _gone(pid)


def test_a_failure_in_the_child_is_an_unloader_error(stages, tmp_path):
    plotter = _PlotProcess()
    broken = {k: v for k, v in stages.items() if k != "ingest"}  # the gait events are missing
    plotter.draw(broken, tmp_path / "plots")
    with pytest.raises(UnloaderError, match="plots in .*KeyError"):
        plotter.wait()
    plotter.stop()


def test_stopped_before_the_stages_arrive_it_draws_nothing(tmp_path):
    plotter = _PlotProcess()
    pid = plotter.process.pid
    plotter.stop()  # the computation failed: the run ends
    assert _gone(pid) and plotter.process is None
    plotter.stop()  # idempotent


def test_stages_that_cannot_be_pickled_are_drawn_here(stages, tmp_path):
    plotter = _PlotProcess()
    pid = plotter.process.pid
    plotter.draw({**stages, "note": lambda: None}, tmp_path / "plots")  # a lambda does not pickle
    assert plotter.process is None and _gone(pid)
    assert len(plotter.wait()) == 8
