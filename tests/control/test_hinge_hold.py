"""A tracked θ_des that reaches the brace's hinge stops is held inside them, not refused.

lenhart2015 driven by its plain IK (the 6-DOF knee's adduction before COMAK settles it) with the
mesh arms forced: θ_des reaches −4.9°, past the ±4° stops. The run used to stop there with an
error; the brace can only hold near its stops, which is what it is now asked to do.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from pipeline.control_cycle import within_hinge_stops

ROOT = Path(__file__).resolve().parents[2]
STOP = np.radians(4.0)


def test_a_cycle_past_the_stops_is_held_inside_them_and_unchanged_away_from_them():
    t = np.linspace(0.0, 1.1, 401)
    theta = np.radians(5.0) * np.sin(2 * np.pi * t / 1.1)
    held, changed = within_hinge_stops(theta, t[1] - t[0], STOP, 6.0)
    assert np.max(np.abs(held)) < STOP
    far = np.abs(theta) < np.radians(2.0)
    assert np.max(np.abs(held - theta)[far]) < np.radians(0.05) and changed.any() and not changed.all()
    assert abs(held[0] - held[-1]) < 1e-12  # still one period
    # smooth: no kink where it was held (a plain clip's corner has ~60x the sine's second difference here)
    assert np.max(np.abs(np.diff(held, 2))) < 3.0 * np.max(np.abs(np.diff(theta, 2)))
    clipped = np.clip(theta, -STOP, STOP)
    assert np.max(np.abs(np.diff(clipped, 2))) > 20.0 * np.max(np.abs(np.diff(theta, 2)))
    inside, none = within_hinge_stops(0.5 * theta, t[1] - t[0], STOP, 6.0)
    np.testing.assert_array_equal(inside, 0.5 * theta)
    assert not none.any()


def test_a_run_whose_correction_reaches_the_stops_completes(tmp_path, caplog):
    from pipeline.cli import main
    from pipeline.control import ControlResult
    from pipeline.results import read_stage

    folder = ROOT / "datasets" / "lenhart2015"
    config = tmp_path / "mesh.toml"
    config.write_text('[contact]\narms = "mesh"\n')
    with caplog.at_level(logging.WARNING, logger="pipeline.job"):
        code = main(["-q", "run", "-c", str(config), "--model", str(folder / "lenhart2015.osim"),
                     "--kinematics", str(folder / "overground_17_ik.mot"), "--loads", str(folder / "overground_17_ext_loads.xml"),
                     "--mass", "62", "--height", "1.6", "--subject", "me", "-o", str(tmp_path / "out"), "--no-html", "--no-plots"])
    assert code == 0
    assert any("past the brace's hinge stops" in r.message for r in caplog.records)
    control = read_stage(next((tmp_path / "out" / "me").glob("*.h5")), "control", ControlResult)
    assert np.max(np.abs(control.theta_des)) < STOP
