"""The knee adduction angle the correction is subtracted from: the trial's own, else a normative curve.

Reads the shipped normative curve (``datasets/normative/knee_adduction.csv``, its source in
``datasets/normative/SOURCE.md``) and puts it on a trial's clock. Angles in rad inside.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError

def normative_curve_path() -> Path:
    """The shipped normative knee adduction curve (``datasets/normative/knee_adduction.csv``)."""
    from pipeline.paths import shipped_file

    return shipped_file("datasets", "normative/knee_adduction.csv")


def load_normative_adduction(path: str | Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(percent gait cycle 0–100, knee adduction angle rad) from the normative csv.

    Example
    -------
    >>> pct, ang = load_normative_adduction()
    >>> float(pct[0]), float(pct[-1]), bool(np.all(np.abs(ang) < np.deg2rad(10)))
    (0.0, 100.0, True)
    """
    path = Path(path) if path is not None else normative_curve_path()
    with open(path, newline="") as fh:
        rows = [r for r in csv.DictReader(line for line in fh if not line.startswith("#"))]
    try:
        pct = np.array([float(r["percent_gait"]) for r in rows])
        deg = np.array([float(r["knee_adduction_deg"]) for r in rows])
    except (KeyError, ValueError) as exc:
        raise UnloaderError(f"normative curve needs numeric percent_gait, knee_adduction_deg ({exc})", file=path) from exc
    return pct, np.deg2rad(deg)


def normative_adduction_angle(time, heel_strike: float, stride_time: float, path=None) -> np.ndarray:
    """The normative adduction angle, rad, on ``time`` s, with the cycle starting at ``heel_strike`` s.

    The cycle is periodic: times before the heel strike or after the stride wrap around.

    Example
    -------
    >>> a = normative_adduction_angle([1.0, 2.0], heel_strike=1.0, stride_time=1.0)
    >>> bool(np.isclose(a[0], a[1]))
    True
    """
    if not stride_time > 0:
        raise UnloaderError(f"stride time must be positive, not {stride_time}")
    pct, ang = load_normative_adduction(path)
    phase = np.mod((np.asarray(time, dtype=float) - heel_strike) / stride_time * 100.0, 100.0)
    return np.interp(phase, pct, ang)


def adduction_angle_for_trial(
    trial, time, *, side: str = "r", heel_strike=None, stride_time=None, neutral: float = 0.0,
    coordinate: str | None = None,
) -> tuple[np.ndarray, str]:
    """Knee adduction angle, rad, on ``time``: the trial's adduction coordinate when it has one
    (``coordinate``: the braced knee's frontal-plane coordinate found by the model's structure,
    e.g. ``tf_adduction_l``; default ``knee_add_<side>``), else the normative curve (needs
    ``heel_strike`` and ``stride_time``, s). Returns (angle, source).

    ``neutral`` (rad): the model's default value of ``knee_add_<side>``, its neutral alignment;
    the measured angle is taken from it, as the brace's hinge is fitted at the knee's neutral (an
    OpenSim-JAM TKA model holds its implant at a default of several degrees, e.g. DM's -4.1°).
    """
    name = coordinate or f"knee_add_{side}"
    if trial is not None and name in trial.coordinate_names:
        angle = np.interp(time, trial.time, trial.coordinate(name)) - float(neutral)
        note = f" (from the model's neutral {np.degrees(neutral):.2f} deg)" if neutral else ""
        return angle, f"measured {name}{note}"
    if heel_strike is None or stride_time is None:
        events = getattr(trial, "events", None)
        if events is not None and len(events.heel_strikes) >= 2:
            heel_strike = float(events.heel_strikes[0])
            stride_time = float(events.heel_strikes[1] - events.heel_strikes[0])
        else:
            raise UnloaderError("no knee_add coordinate: the normative curve needs heel_strike and stride_time")
    return normative_adduction_angle(time, heel_strike, stride_time), "normative (datasets/normative/SOURCE.md)"
