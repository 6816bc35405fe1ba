"""The run's plotting process (pipeline.side_processes.PlotProcess): forked before the trial is computed,
it draws the stages it is sent, reports its failures, and is stopped when the run stops first."""

from __future__ import annotations

import os

import pytest

from pipeline.errors import UnloaderError
from pipeline.side_processes import PlotProcess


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
    plotter = PlotProcess()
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


def _pixels(path):
    import numpy as np
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGBA"))


def test_figures_drawn_as_the_stages_come_have_the_pixels_of_one_plain_plot_all(stages, tmp_path, monkeypatch):
    """The run sends the stages in groups as they are computed (compute_stages' on_stages) and the
    child draws each figure when its stages are there, making figures ahead while it waits: the
    files are pixel for pixel matplotlib's default drawing of all the stages at once."""
    import contextlib
    import time

    import numpy as np

    from pipeline import plots

    plotter = PlotProcess()
    groups = [("ingest", "dynamics"), ("contact", "unloading"), ("control",), ("control_sweep",), ("brace_unloading",)]
    for names in groups:
        plotter.send_stages({name: stages[name] for name in names}, tmp_path / "plots")
        time.sleep(0.3)  # the child waits for the next group: its work ahead runs meanwhile
    plotter.draw(stages, tmp_path / "plots")  # the rest (gait_cycle), and the end
    figures = plotter.wait()
    with monkeypatch.context() as m:  # the plain way: collector on, automatic titles, new figures
        m.setattr(plots, "_drawing", contextlib.nullcontext)
        m.setattr(plots, "PNG_OPTIONS", {})
        reference = plots.plot_all(stages, tmp_path / "plain")
    assert [p.name for p in figures] == [p.name for p in reference] and len(figures) == 8
    for a, b in zip(reference, figures):
        assert np.array_equal(_pixels(a), _pixels(b)), a.name


def test_the_run_sends_each_group_of_stages_once_computed():
    from pipeline.config import default_config
    from pipeline.job import compute_stages, config_for, shipped_spec

    spec = shipped_spec("subject01_walk1")
    seen = []
    outputs = compute_stages(spec, config_for(spec, default_config()), on_stages=lambda group: seen.append(dict(group)))
    assert [sorted(group) for group in seen] == [["dynamics", "ingest"], ["contact", "unloading"], ["control"],
                                                 ["control_sweep"], ["brace_unloading"]]
    for group in seen:  # the very objects of the outputs, complete when sent
        assert all(outputs.stages[name] is stage for name, stage in group.items())


def test_a_failure_in_the_child_is_an_unloader_error(stages, tmp_path):
    plotter = PlotProcess()
    broken = {k: v for k, v in stages.items() if k != "ingest"}  # the gait events are missing
    plotter.draw(broken, tmp_path / "plots")
    with pytest.raises(UnloaderError, match="plots in .*KeyError"):
        plotter.wait()
    plotter.stop()


def test_stopped_before_the_stages_arrive_it_draws_nothing(tmp_path):
    plotter = PlotProcess()
    pid = plotter.process.pid
    plotter.stop()  # the computation failed: the run ends
    assert _gone(pid) and plotter.process is None
    plotter.stop()  # idempotent


def test_stages_that_cannot_be_pickled_are_drawn_here(stages, tmp_path):
    plotter = PlotProcess()
    pid = plotter.process.pid
    plotter.draw({**stages, "note": lambda: None}, tmp_path / "plots")  # a lambda does not pickle
    assert plotter.process is None and _gone(pid)
    assert len(plotter.wait()) == 8
