"""The validated trial: what the ingest stage hands to every later stage.

All arrays are SI: time in s, rotational coordinates in rad, translational coordinates in m,
forces in N, moments in N·m, points in m. Vectors from OpenSim files stay in OpenSim's
ground frame (Y up, X forward, Z to the subject's right) until the dynamics stage converts
them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.params import quantity


def mean_rate_hz(time) -> float:
    """Mean sampling rate (Hz) of time stamps ``time`` (s): (samples - 1) / duration; nan with
    fewer than two samples or no duration.

    Example
    -------
    >>> mean_rate_hz([0.0, 0.5, 1.0])
    2.0
    """
    t = np.asarray(time, dtype=float)
    return float((len(t) - 1) / (t[-1] - t[0])) if len(t) > 1 and t[-1] > t[0] else float("nan")


@dataclass
class Table:
    """A storage file (.mot/.sto) as read: one time column and named data columns (SI units).

    ``data[:, j]`` is column ``columns[j]``; rotational columns have been converted to rad
    when the file declared ``inDegrees=yes``.
    """

    time: np.ndarray = quantity("s", "time column")
    columns: list[str] = quantity("", "data column names")
    data: np.ndarray = quantity("SI", "(N, C): rad for angles, m, N, N·m as the column is")
    in_degrees: bool  # what the file declared (the data here are always SI)
    header: dict[str, str] = field(default_factory=dict)
    path: Path | None = None
    raw_columns: list[str] = field(default_factory=list)  # names as written in the file
    rotational: list[bool] = field(default_factory=list)  # per column: an angle? (converted when in_degrees)
    row_lines: np.ndarray | None = None  # (N,) line number of each data row in the file
    column_line: int | None = None  # line number of the column names
    header_lines: dict[str, int] = field(default_factory=dict)  # header key (lower case) -> line

    def column(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r} in {self.path or 'table'}") from None

    @property
    def rate_hz(self) -> float:
        """Mean sampling rate (Hz): (rows - 1) / duration (nan with fewer than two rows)."""
        return mean_rate_hz(self.time)


@dataclass
class ExternalLoad:
    """One OpenSim ExternalForce resolved against its data file (all in ``expressed_in`` frames).

    ``force`` N, ``point`` m, ``torque`` N·m, each (M, 3), sampled at ``time`` (M,) s.
    """

    name: str
    body: str  # applied_to_body, e.g. "calcn_r"
    time: np.ndarray = quantity("s", "time stamps of the GRF record")
    force: np.ndarray = quantity("N", "force (M, 3), in force_expressed_in (ground: Y up)")
    point: np.ndarray = quantity("m", "point of application (M, 3), in point_expressed_in")
    torque: np.ndarray = quantity("N·m", "free torque (M, 3), in force_expressed_in")
    force_expressed_in: str = "ground"
    point_expressed_in: str = "ground"
    side: str = ""  # "r"/"l": the leg of ``body`` in the model's tree ("" when not known: from its name)


@dataclass
class GaitEvents:
    """Heel strikes and toe offs (s) of the tracked foot, detected on the vertical GRF, and its gait cycle.

    The cycle (``cycle_start``-``cycle_end``) is always complete when any source found it
    (``cycle_source``: see :mod:`pipeline.gait_events`), so that ``heel_strike`` and
    ``stride_time`` are defined even for a trial with a single heel strike of the foot.
    """

    side: str  # "r" or "l"
    heel_strikes: np.ndarray = quantity("s", "heel strikes of the tracked foot")
    toe_offs: np.ndarray = quantity("s", "toe offs of the tracked foot")
    threshold_n: float = quantity("N", "the vertical-force threshold used")
    cycle_start: float = float("nan")  # s, start (heel strike) of the gait cycle used for normalisation
    cycle_end: float = float("nan")  # s, its end (next heel strike, or the estimate, see cycle_rule)
    cycle_rule: str = ""  # the cycle's source: pipeline.gait_events.CYCLE_SOURCES
    cycle_anchor: str = "heel strike"  # what placed cycle_start: "heel strike", "toe off", ...
    other_heel_strikes: np.ndarray = quantity("s", "heel strikes of the other foot", default_factory=lambda: np.array([]))
    other_toe_offs: np.ndarray = quantity("s", "toe offs of the other foot", default_factory=lambda: np.array([]))

    @property
    def cycle_source(self) -> str:
        """How the cycle was found (``"stride"``, ``"contralateral stride"``, ``"event ratios"``, ...)."""
        return self.cycle_rule

    @property
    def stride_number(self) -> tuple[int, int] | None:
        """(k, n): the cycle is the k-th of the n strides measured between the braced foot's heel
        strikes (1-based); None when it is not one of them (an estimated cycle).

        >>> GaitEvents("r", np.array([0.1, 1.3, 2.5]), np.array([]), 20.0, 1.3, 2.5, "stride").stride_number
        (2, 2)
        """
        strikes = np.asarray(self.heel_strikes, dtype=float)
        if self.cycle_rule != "stride" or strikes.size < 2:
            return None
        k = np.flatnonzero(np.abs(strikes[:-1] - self.cycle_start) < 1e-9)
        return (int(k[0]) + 1, strikes.size - 1) if k.size else None

    @property
    def heel_strike(self) -> float:
        """Start of the gait cycle (s): the braced heel strike it begins with."""
        return float(self.cycle_start)

    @property
    def stride_time(self) -> float:
        """Duration of the gait cycle (s)."""
        return float(self.cycle_end - self.cycle_start)


@dataclass
class Trial:
    """A gait trial ready for the pipeline."""

    name: str
    time: np.ndarray = quantity("s", "the kinematics' time stamps")
    coordinate_names: list[str] = quantity("", "OpenSim coordinate names, the columns of coordinates")
    coordinates: np.ndarray = quantity("rad or m", "(N, C): rad for rotational coordinates, m for translations")
    external_loads: list[ExternalLoad] = quantity("", "the ExternalLoads file's forces, resolved")
    subject_mass: float = quantity("kg", "subject mass")
    subject_height: float = quantity("m", "subject height (NaN when not known)")
    events: GaitEvents | None = None
    inverse_dynamics: Table | None = None  # OpenSim ID generalized forces, when given
    joint_reaction: Table | None = None  # OpenSim JointReaction loads, when given
    muscle_forces: Table | None = None  # muscle forces (e.g. static optimization), when given
    sources: dict[str, Path] = field(default_factory=dict)  # role -> input file
    window: tuple[float, float] | None = quantity("s", "the analysed time range (ingest: within the kinematics and GRF)",
                                                  default=None)

    def coordinate(self, name: str) -> np.ndarray:
        return self.coordinates[:, self.coordinate_names.index(name)]
