"""The ingest stage: OpenSim gait files -> a validated :class:`~pipeline.trial.Trial` (SI units).

:func:`load_trial` composes the readers (:mod:`pipeline.opensim`: the kinematics, IK ``.mot``
or states ``.sto``; the ExternalLoads xml and its GRF file; optionally OpenSim's inverse
dynamics, joint reaction and muscle-force outputs), the checks a biomechanist would make
before trusting them (this module), and the gait events and cycle of the braced side
(:mod:`pipeline.gait_events`). Describing files for ``unloader inspect`` is
:mod:`pipeline.describe`. Names that used to live here are re-exported.

Input checks (each an UnloaderError naming file, line and column): those of
:func:`~pipeline.opensim.storage.read_storage` (header, counts, cells, NaN/inf, time), too few
rows (``min_rows``), a GRF record not covering the analysed window (within a tenth of a GRF
sample), angles implausible for the unit the file is read in (``max_abs_angle_rad``,
``min_peak_angle_deg``), non-positive subject mass or height. Kinematics columns the model
does not have (markers, coordinates of another model) are ignored, as OpenSim ignores them,
with one warning listing them.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from pipeline.describe import describe, storage_kind  # noqa: F401 - re-exported (unloader inspect)
from pipeline.errors import UnloaderError
from pipeline.gait_events import (  # noqa: F401 - re-exported: other modules import them from here
    GaitEventConfig,
    contact_intervals,
    cycle_coverage,
    detect_gait_events,
    foot_events,
    gait_cycle,
    kinematics_period,
    normalise_to_gait_cycle,
    side_of_body,
    vertical_grf,
)
from pipeline.opensim.external_loads import loads_element, read_external_loads, read_grf
from pipeline.opensim.storage import read_storage, units_note
from pipeline.trial import Table, Trial

log = logging.getLogger(__name__)

__all__ = [  # this module's own, and the names other code imports from here (re-exported)
    "GaitEventConfig", "analysed_window", "check_angle_units", "check_covers", "check_model_coordinates",
    "contact_intervals", "cycle_coverage", "describe", "detect_gait_events", "drop_unknown_columns", "foot_events",
    "gait_cycle", "kinematics_period", "load_trial", "normalise_to_gait_cycle", "restrict_to_grf", "side_of_body",
    "storage_kind",
    "unknown_columns", "vertical_grf",
]

#: Time tolerance (s) when comparing time ranges of different files (float rounding in files).
TIME_TOLERANCE_S = 1e-6

#: Fraction of a GRF sample by which the analysed window may pass the GRF record's ends (the
#: GRF is then held at its end value): OpenSim's padded 6 Hz window starts at -2e-6 s on a
#: record starting at 0.
GRF_END_TOLERANCE_SAMPLES = 0.1


# --------------------------------------------------------------------------- load_trial


def load_trial(
    kinematics: str | os.PathLike,
    external_loads_xml: str | os.PathLike,
    *,
    mass: float,
    height: float | None,
    name: str | None = None,
    inverse_dynamics: str | os.PathLike | None = None,
    joint_reaction: str | os.PathLike | None = None,
    muscle_forces: str | os.PathLike | None = None,
    model_coordinates: Iterable[str] | Mapping[str, bool] | None = None,
    gait: GaitEventConfig = GaitEventConfig(),
    window: tuple[float | None, float | None] | None = None,
    body_sides: Mapping[str, str | None] | None = None,
    gait_events: bool = True,
) -> Trial:
    """Read and validate a gait trial: kinematics, external loads, optional OpenSim outputs.

    ``mass`` kg and ``height`` m of the subject (``height=None``: not known, e.g. for inverse
    dynamics alone). ``model_coordinates``: the model's coordinate names; kinematics columns
    that are not one of them (nor ``<name>_speed``) are dropped with one warning, as OpenSim
    ignores them. A mapping ``name -> is_rotational`` also tells which columns are angles
    (otherwise the naming rule of :func:`~pipeline.opensim.storage.is_rotational_name`
    decides). ``gait``: event detection, gait cycle and validation thresholds. ``window``:
    the analysed time range (s; ``--start/--end``, a setup's ``time_range``, None for an open
    end), clipped to the kinematics; the GRF must cover it, not the whole kinematics. The
    trial keeps every kinematics row (the filter sees the whole record, as OpenSim's does).
    ``body_sides``: the model's body → leg (:func:`pipeline.model.sides.body_sides`), so that a
    force on ``footL`` is the left foot's; without it the body's name decides (``calcn_l``).
    ``gait_events=False``: no heel strikes, toe offs or cycle (``trial.events`` is None), for plain
    inverse dynamics, which needs none (nor a force on the braced side's foot).

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> d = lambda f: shipped_file("datasets", "subject01/" + f)
    >>> trial = load_trial(d("subject01_walk1_ik.mot"), d("subject01_walk1_grf.xml"), mass=72.6, height=1.8)
    >>> trial.name, trial.coordinates.shape, [round(float(t), 3) for t in trial.events.heel_strikes]
    ('subject01_walk1_ik', (73, 23), [0.618, 1.852])
    """
    _check_subject(mass, height)
    rotational = _rotational_set(model_coordinates)
    kinematics_table = read_storage(kinematics, rotational=rotational, min_rows=gait.min_rows)
    if model_coordinates is not None:
        kinematics_table = drop_unknown_columns(kinematics_table, model_coordinates)
    check_angle_units(kinematics_table, gait)
    analysed = analysed_window(kinematics_table, window)
    xml_path = Path(external_loads_xml)
    element = loads_element(xml_path)  # the xml parsed once
    grf = read_grf(xml_path, min_rows=gait.min_rows, element=element)
    analysed = restrict_to_grf(grf, kinematics_table, analysed, window)
    check_covers(grf, kinematics_table, what="GRF", window=analysed)
    loads = read_external_loads(xml_path, grf, element=element)
    if body_sides:
        for load in loads:
            if load.body not in body_sides:  # OpenSim cannot connect such a force either
                raise UnloaderError(f"ExternalForce {load.name!r} is applied to {load.body!r}, which is not a body of the "
                                    f"model (its bodies: {', '.join(sorted(b for b in body_sides if not b.endswith(('_link', '_carrier'))))})",
                                    file=xml_path)
        loads = [dataclasses.replace(load, side=body_sides.get(load.body) or "") for load in loads]
    outputs = {
        "inverse_dynamics": inverse_dynamics,
        "joint_reaction": joint_reaction,
        "muscle_forces": muscle_forces,
    }
    tables = {role: _read_output(p, kinematics_table, gait, analysed, allow_nan=role == "joint_reaction")
              for role, p in outputs.items()}
    jr = tables["joint_reaction"]
    prefer = (float(jr.time[0]), float(jr.time[-1])) if jr is not None and len(jr.time) else None  # the stride it covers
    events = (detect_gait_events(loads, gait, window=analysed, xml_path=xml_path, kinematics=kinematics_table,
                                 prefer=prefer) if gait_events else None)
    sources = {"kinematics": Path(kinematics), "external_loads": xml_path}
    if grf.path is not None:
        sources["grf"] = grf.path
    sources.update({role: Path(p) for role, p in outputs.items() if p is not None})
    return Trial(
        name=name or Path(kinematics).stem,
        time=kinematics_table.time,
        coordinate_names=list(kinematics_table.columns),
        coordinates=kinematics_table.data,
        external_loads=loads,
        subject_mass=float(mass),
        subject_height=float("nan") if height is None else float(height),
        events=events,
        sources=sources,
        window=analysed,
        **tables,
    )


def analysed_window(kinematics: Table, window: tuple[float | None, float | None] | None) -> tuple[float, float]:
    """The analysed time range (s): ``window`` clipped to the kinematics, as OpenSim's tools clip it.

    A window entirely outside the kinematics is an UnloaderError.

    Example
    -------
    >>> t = Table(np.array([0.4, 1.0, 1.6]), ["knee_angle_r"], np.zeros((3, 1)), False)
    >>> analysed_window(t, (0.5, None)), analysed_window(t, (-float("inf"), 9.0))
    ((0.5, 1.6), (0.4, 1.6))
    """
    k0, k1 = float(kinematics.time[0]), float(kinematics.time[-1])
    start, end = window if window is not None else (None, None)
    start = k0 if start is None else max(float(start), k0)
    end = k1 if end is None else min(float(end), k1)
    if not start <= end:
        raise UnloaderError(
            f"the analysed window ({window[0]}-{window[1]} s) is outside the kinematics ({k0:g}-{k1:g} s)",
            file=kinematics.path,
        )
    return start, end


def restrict_to_grf(
    grf: Table, kinematics: Table, analysed: tuple[float, float], window: tuple[float | None, float | None] | None
) -> tuple[float, float]:
    """The analysed window, each end the user did not give clipped to the GRF record.

    OpenSim's ID tool would evaluate the GRF outside its record over the whole kinematics (a
    recording's IK often runs longer than the force plates'); a user who gave no window means
    "the part the loads cover". An end given explicitly (``--start/--end``, a setup's
    ``time_range``) is kept: :func:`check_covers` then refuses it if the GRF does not cover it.
    One warning when the window is restricted by more than a couple of kinematics frames (an
    info line for the records' edges).

    Example
    -------
    >>> t = lambda a, b: Table(np.array([a, b]), ["x"], np.zeros((2, 1)), False)
    >>> restrict_to_grf(t(0.0, 2.5), t(0.5, 4.0), (0.5, 4.0), None)
    (0.5, 2.5)
    >>> ik = Table(np.arange(0.5, 4.01, 0.5), ["x"], np.zeros((8, 1)), False)  # samples every 0.5 s
    >>> restrict_to_grf(t(1.0, 2.5), ik, (0.5, 4.0), None)  # starts a kinematics sample inside the GRF
    (1.5, 2.5)
    >>> restrict_to_grf(t(0.0, 2.5), t(0.5, 4.0), (0.5, 3.0), (None, 3.0))  # explicit end kept
    (0.5, 3.0)
    """
    given = (None, None) if window is None else window
    open_end = [v is None or not math.isfinite(float(v)) for v in given]
    g0, g1 = float(grf.time[0]), float(grf.time[-1])
    start, end = analysed
    tolerance = _end_tolerance(grf)  # a fraction of a sample beyond the record is covered (check_covers)
    # the dynamics stage, as OpenSim's ID tool (Storage::findIndex), starts at the last processed
    # sample at or before the window start: start a kinematics sample after the GRF does
    step = float(np.median(np.diff(kinematics.time))) if len(kinematics.time) > 1 else 0.0
    new_start = min(g0 + step, end) if open_end[0] and start < g0 - tolerance else start
    new_end = g1 if open_end[1] and end > g1 + tolerance else end
    if (new_start, new_end) == (start, end):
        return analysed
    if not new_start < new_end:  # no overlap at all: check_covers says so, naming both records
        return analysed
    cut = (new_start - start) + (end - new_end)
    edges = step > 0 and cut <= 2.5 * step and cut <= 0.01 * (end - start)  # a frame or two of a long record
    level = logging.INFO if edges else logging.WARNING
    log.log(
        level,
        "%s spans %g-%g s but the GRF (%s) %g-%g s: analysing %g-%g s, the part the GRF covers "
        "(give --start/--end or the setup's time_range to choose another)",
        kinematics.path or "kinematics", float(kinematics.time[0]), float(kinematics.time[-1]),
        grf.path or "GRF", g0, g1, new_start, new_end,
    )
    return new_start, new_end


def _check_subject(mass: float, height: float | None) -> None:
    checks = [("mass", mass, "kg")] + ([] if height is None else [("height", height, "m")])
    for label, value, unit in checks:
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
            raise UnloaderError(f"subject {label} must be a positive number of {unit}, not {value!r}")


def _rotational_set(model_coordinates: Iterable[str] | Mapping[str, bool] | None) -> set[str] | None:
    if isinstance(model_coordinates, Mapping):
        return {name for name, rotates in model_coordinates.items() if rotates}
    return None


def _read_output(
    path: str | os.PathLike | None, kinematics: Table, gait: GaitEventConfig, window: tuple[float, float],
    allow_nan: bool = False,
) -> Table | None:
    """An OpenSim output (ID, JointReaction, forces) that overlaps the analysed window. A
    JointReaction file may hold NaN rows where the static optimisation failed (``allow_nan``):
    the contact stage leaves them out."""
    if path is None:
        return None
    # OpenSim outputs hold no angles; a short JointReaction file is judged by the contact stage (set aside
    # when it covers too little of the cycle), not refused here
    table = read_storage(path, rotational=(), min_rows=2 if allow_nan else gait.min_rows, allow_nan=allow_nan)
    k0, k1 = window
    if table.time[-1] < k0 - TIME_TOLERANCE_S or table.time[0] > k1 + TIME_TOLERANCE_S:
        raise UnloaderError(
            f"time {table.time[0]:g}-{table.time[-1]:g} s does not overlap the analysed window "
            f"({kinematics.path}: {k0:g}-{k1:g} s)",
            file=table.path,
            line=table.column_line,
        )
    return table


# --------------------------------------------------------------------------- checks


def check_covers(
    outer: Table, inner: Table, *, what: str, window: tuple[float, float] | None = None
) -> None:
    """``outer``'s time range must contain the analysed ``window`` (default: ``inner``'s whole range).

    Within a tolerance of :data:`GRF_END_TOLERANCE_SAMPLES` of ``outer``'s sampling interval
    (and at least 1 µs): beyond its ends the record is held at its end value, which for a
    fraction of a sample changes nothing. Else an UnloaderError on ``outer`` (its first or last
    data line).

    Example
    -------
    >>> t = lambda a, b: Table(np.array([a, b]), ["x"], np.zeros((2, 1)), False)
    >>> check_covers(t(0.0, 2.5), t(0.4, 1.6), what="GRF")  # fine: no error
    >>> check_covers(t(0.0, 1.0), t(0.4, 1.6), what="GRF", window=(0.4, 0.9))  # the window is covered
    """
    o0, o1 = float(outer.time[0]), float(outer.time[-1])
    i0, i1 = window if window is not None else (float(inner.time[0]), float(inner.time[-1]))
    tolerance = _end_tolerance(outer)
    if o0 > i0 + tolerance or o1 < i1 - tolerance:
        line = None
        if outer.row_lines is not None and len(outer.row_lines):
            line = int(outer.row_lines[0] if o0 > i0 + tolerance else outer.row_lines[-1])
        span = "analysed window" if window is not None else "kinematics"
        raise UnloaderError(
            f"the {what} record covers {o0:g}-{o1:g} s but the {span} ({inner.path}) spans "
            f"{i0:g}-{i1:g} s: the {what} must cover the analysed window (restrict it with --start/--end "
            "or the setup's time_range)",
            file=outer.path,
            line=line,
        )


def _end_tolerance(record: Table) -> float:
    """How far (s) a window may pass ``record``'s ends: a tenth of its sample, at least 1 µs."""
    step = float(np.median(np.diff(record.time))) if len(record.time) > 1 else 0.0
    return max(TIME_TOLERANCE_S, GRF_END_TOLERANCE_SAMPLES * step)


def drop_unknown_columns(table: Table, model_coordinates: Iterable[str]) -> Table:
    """``table`` without the columns that are not model coordinates (nor ``<coordinate>_speed``).

    OpenSim's tools ignore such columns (markers, another model's coordinates); so does this,
    with one warning listing them.

    Example
    -------
    >>> t = Table(np.array([0.0, 1.0]), ["knee_angle_r", "RASI_x"], np.zeros((2, 2)), False, rotational=[True, False])
    >>> drop_unknown_columns(t, ["knee_angle_r"]).columns
    ['knee_angle_r']
    """
    known = set(model_coordinates)
    unknown = unknown_columns(table, known)
    if not unknown:
        return table
    log.warning(
        "%s: %d column(s) are not coordinates of the model and are ignored, as OpenSim ignores them: %s",
        table.path or "kinematics", len(unknown), ", ".join(unknown),
    )
    keep = [j for j, c in enumerate(table.columns) if c not in unknown]
    pick = lambda values: [values[j] for j in keep] if len(values) == len(table.columns) else values  # noqa: E731
    return dataclasses.replace(
        table,
        columns=[table.columns[j] for j in keep],
        data=table.data[:, keep],
        raw_columns=pick(table.raw_columns),
        rotational=pick(table.rotational),
    )


def unknown_columns(table: Table, model_coordinates: Iterable[str]) -> list[str]:
    """Columns of ``table`` that are neither a model coordinate nor ``<coordinate>_speed``."""
    known = set(model_coordinates)
    return [c for c in table.columns if c not in known and not (c.endswith("_speed") and c[:-6] in known)]


def check_model_coordinates(table: Table, model_coordinates: Iterable[str]) -> None:
    """Strict check: every column of ``table`` must be a model coordinate (or ``<coordinate>_speed``).

    :func:`load_trial` does not use it (it drops such columns, as OpenSim does); it is for
    callers that want to refuse them.

    Example
    -------
    >>> t = Table(np.array([0.0, 1.0]), ["knee_angle_r"], np.zeros((2, 1)), False)
    >>> check_model_coordinates(t, ["knee_angle_r", "hip_flexion_r"])  # fine: no error
    """
    known = set(model_coordinates)
    unknown = unknown_columns(table, known)
    if unknown:
        first = table.columns.index(unknown[0]) + 2  # +1 for 1-based, +1 for the time column
        raise UnloaderError(
            f"{len(unknown)} column(s) are not coordinates of the model: {', '.join(unknown)} "
            f"(the model has {len(known)} coordinates)",
            file=table.path,
            line=table.column_line,
            column=first,
        )


def check_angle_units(table: Table, gait: GaitEventConfig = GaitEventConfig()) -> None:
    """Angles must be plausible for the unit the file is read in (``inDegrees``, as OpenSim reads it:
    :func:`~pipeline.opensim.storage.units_note`).

    Read as radians, rotational coordinates beyond ``max_abs_angle_rad`` (2π: a joint does not
    turn a full revolution in a gait trial) mean the file is really in degrees, when they are at
    least a third of the moving ones (fewer get a warning: a unit error moves every angle).
    Read as degrees, if no rotational coordinate ever exceeds ``min_peak_angle_deg``
    (5°) the values are really radians (a walking knee flexes ~60°). Speeds are not checked.

    Example
    -------
    >>> import numpy as np
    >>> t = Table(np.array([0.0, 1.0]), ["knee_angle_r"], np.array([[0.1], [1.1]]), False, rotational=[True])
    >>> check_angle_units(t)  # 1.1 rad is a plausible knee flexion: no error
    """
    mask = _angle_mask(table)
    if not mask.any() or table.data.shape[0] == 0:
        return
    angles = np.abs(table.data[:, mask])
    names = [c for c, m in zip(table.columns, mask) if m]
    row, col = np.unravel_index(int(np.argmax(angles)), angles.shape)
    peak = float(angles[row, col])
    line = None if table.row_lines is None else int(table.row_lines[row])
    column = table.columns.index(names[col]) + 2
    note = units_note(table)
    column_peaks = angles.max(axis=0)
    beyond = [n for n, p in zip(names, column_peaks) if p > gait.max_abs_angle_rad]
    moving = int(np.count_nonzero(np.ptp(table.data[:, mask], axis=0) > 0))
    if not table.in_degrees and beyond and len(beyond) * 3 < max(moving, 1):
        # a unit error moves every angle; one or two wild columns (e.g. an unconstrained coupled
        # coordinate such as Rajagopal's knee_angle_r_beta) are the file's, not the unit's
        log.warning("%s: %s beyond %.4g rad, implausible for an angle (kept as written)",
                    table.path, ", ".join(beyond), gait.max_abs_angle_rad)
    elif not table.in_degrees and peak > gait.max_abs_angle_rad:
        raise UnloaderError(
            f"{names[col]!r} reaches {peak:.4g}, read as radians ({note}): more than "
            f"{gait.max_abs_angle_rad:.4g} rad, so the angles look like degrees (write inDegrees=yes)",
            file=table.path,
            line=line,
            column=column,
        )
    peak_deg = math.degrees(peak)
    if table.in_degrees and peak_deg < gait.min_peak_angle_deg:
        raise UnloaderError(
            f"the angles are read as degrees ({note}) but none exceeds {peak_deg:.3g} deg "
            f"(largest: {names[col]!r}); below {gait.min_peak_angle_deg:g} deg the values look like "
            f"radians (write {'version=1 and ' if 'version' in note else ''}inDegrees=no)",
            file=table.path,
            line=_header_line(table, "indegrees"),
        )


def _angle_mask(table: Table) -> np.ndarray:
    if len(table.rotational) != len(table.columns):
        return np.zeros(len(table.columns), dtype=bool)
    return np.array([r and not c.endswith("_speed") for c, r in zip(table.columns, table.rotational)], dtype=bool)


def _header_line(table: Table, key: str) -> int | None:
    """Line of a header key (lower case), when the reader recorded it."""
    return table.header_lines.get(key)


