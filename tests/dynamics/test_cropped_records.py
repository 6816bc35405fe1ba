"""IK and GRF exported over the same window, the IK's times rounded as exporters write them.

A lab exporting one stride from its c3d writes IK and GRF over the same 0.5-1.5 s, the IK's time
stamps with three decimals (0.517, 0.533, ...). The steps are then uneven, so OpenSim resamples
the coordinates on the smallest step from its padded start, and its grid's first frame falls
a fraction of a frame before the IK's (and the GRF's) first sample; OpenSim holds the GRF's end
value there and computes. So must we (it was refused: red team 4, R4-1). Expected values: OpenSim
4.6's InverseDynamicsTool on the same files, run here.
"""

from __future__ import annotations

import shutil

import pytest

from pipeline.datasets import trial_files
from _opensim import ours_and_opensims_inverse_dynamics, worst_error_percent

WINDOW_S = (0.5, 1.5)


def crop(source, target, decimals: int | None) -> None:
    """``source``'s rows in WINDOW_S written to ``target``, the time column with ``decimals``."""
    lines = source.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    head, names, rows = lines[: end + 1], lines[end + 1], lines[end + 2:]
    kept = []
    for row in rows:
        cells = row.split("\t")
        if not row.strip() or not WINDOW_S[0] - 1e-9 <= float(cells[0]) <= WINDOW_S[1] + 1e-9:
            continue
        if decimals is not None:
            cells[0] = f"{float(cells[0]):.{decimals}f}"
        kept.append("\t".join(cells))
    head = [f"nRows={len(kept)}" if line.startswith("nRows") else line for line in head]
    target.write_text("\n".join([*head, names, *kept]) + "\n")


@pytest.fixture
def cropped(tmp_path):
    files = trial_files("subject01_walk1")
    folder = files.kinematics.parent
    crop(folder / "subject01_walk1_ik.mot", tmp_path / "walk_ik.mot", decimals=3)
    crop(folder / "subject01_walk1_grf.mot", tmp_path / "subject01_walk1_grf.mot", decimals=None)
    shutil.copy(folder / "subject01_walk1_grf.xml", tmp_path / "walk_grf.xml")
    shutil.copy(folder / "subject01_simbody.osim", tmp_path / "model.osim")
    return tmp_path


def test_a_stride_cropped_with_rounded_times_runs_as_opensim_runs_it(cropped, osim, monkeypatch):
    monkeypatch.chdir(cropped)  # OpenSim may write its log beside the working directory
    ours, reference = ours_and_opensims_inverse_dynamics(osim, cropped, window=WINDOW_S)  # the data's own window
    assert ours.time[0] < WINDOW_S[0]  # OpenSim's grid: a fraction of a frame before the data
    assert ours.time[0] == pytest.approx(reference.time[0], abs=1e-6) and len(ours.time) == len(reference.time)
    assert worst_error_percent(ours, reference) < 0.1


def test_the_grf_spline_continues_along_its_end_tangent_outside_the_record():
    """Outside its samples the natural cubic GRF spline goes on along its end tangent (what OpenSim's
    first frame above needs), inside it is scipy's natural cubic spline; one point alone too."""
    import numpy as np
    from scipy.interpolate import CubicSpline

    from pipeline.dynamics import _extrapolate_linearly, natural_cubic_window

    knots = np.cumsum(np.random.default_rng(1).uniform(0.8, 1.2, 50)) / 600.0  # ~600 Hz, uneven
    values = np.random.default_rng(2).normal(size=(50, 3)) * 100.0
    spline = CubicSpline(knots, values, bc_type="natural")
    at = np.array([knots[0] - 0.004, knots[10], knots[-1] + 0.003])
    sampled = natural_cubic_window(knots, [values], np.clip(at, knots[0], knots[-1]))
    _extrapolate_linearly(knots, [values], at, sampled)
    expected = [values[0] + (at[0] - knots[0]) * spline(knots[0], 1), spline(at[1]),
                values[-1] + (at[2] - knots[-1]) * spline(knots[-1], 1)]
    np.testing.assert_allclose(sampled, expected, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(natural_cubic_window(knots, [values], at[1:2]), spline(at[1:2]), rtol=1e-12)
