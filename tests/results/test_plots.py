"""The run's PNG plots (pipeline.plots) drawn the fast way are pixel for pixel matplotlib's default.

``plot_all`` pauses the garbage collector, fixes each title at y = 1 instead of matplotlib's
automatic placement, draws the gait-cycle figures of one layout into one reused figure and
writes PNGs at zlib level 1, after a warm-up figure (as the run's plotting process draws one
while the trial is computed, ``ahead_of_time``). None of these may change a pixel: the figures of both
shipped trials are compared with the same ones drawn the plain way (a new figure each, the
collector on, matplotlib's defaults) in this process.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from PIL import Image

from pipeline import plots


@pytest.fixture(scope="module", params=["subject01_walk1", "lenhart2015_overground17"])
def stages(request):
    from pipeline.config import default_config
    from pipeline.job import compute_stages, config_for, shipped_spec

    spec = shipped_spec(request.param)
    return compute_stages(spec, config_for(spec, default_config())).stages


def _pixels(path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGBA"))


def test_fast_plots_have_matplotlibs_default_pixels(stages, tmp_path, monkeypatch):
    with monkeypatch.context() as m:  # the plain way: collector on, automatic titles, new figures, default compression
        m.setattr(plots, "_drawing", contextlib.nullcontext)
        m.setattr(plots, "PNG_OPTIONS", {})
        reference = plots.plot_all(stages, tmp_path / "default")
    with plots._drawing():  # the warm-up figure the run's plotting process draws ahead (plots.ahead_of_time)
        plots._throwaway_figure()
    fast = plots.plot_all(stages, tmp_path / "fast")
    assert [p.name for p in fast] == [p.name for p in reference] and len(fast) == 8
    for a, b in zip(reference, fast):
        assert np.array_equal(_pixels(a), _pixels(b)), a.name


def test_figures_made_ahead_have_matplotlibs_default_pixels(stages, tmp_path, monkeypatch):
    """What the run's plotting process does while it waits (plots.ahead_of_time: a throwaway
    figure, the pool's one-row figure, the sweep's and the unloading's empty figures) changes no
    pixel of the figures drawn afterwards, each group of stages as it comes."""
    with monkeypatch.context() as m:
        m.setattr(plots, "_drawing", contextlib.nullcontext)
        m.setattr(plots, "PNG_OPTIONS", {})
        reference = plots.plot_all(stages, tmp_path / "default")
    drawn = {}
    with plots._drawing():
        for work in plots.ahead_of_time():
            work()
        assert set(plots._SPARE) == {"torque_sweep", "unloading_per_torque"} and 1 in plots._POOL
        sent = {}
        for names in (("ingest", "dynamics"), ("contact", "unloading"), ("control",), ("control_sweep",), ("brace_unloading",)):
            sent.update({name: stages[name] for name in names})
            plots.draw_missing(sent, tmp_path / "ahead", drawn)
        assert not plots._SPARE  # each made figure used by its own drawing
        ahead = plots.draw_missing(stages, tmp_path / "ahead", drawn)
    assert [p.name for p in ahead] == [p.name for p in reference]
    for a, b in zip(reference, ahead):
        assert np.array_equal(_pixels(a), _pixels(b)), a.name
