"""Gait events and the gait cycle of the braced foot, from the ground reaction forces and the kinematics.

Gait events
    OpenSim's ground frame has Y up, so the vertical GRF of a foot is the sum of the ``y``
    force components of every ExternalForce applied to a body of that side (``calcn_r``,
    ``toes_r``, ... for ``side="r"``). The foot is in contact while that force exceeds
    ``threshold_n`` (20 N). Hysteresis in time: contact gaps shorter than ``min_gap_s`` are
    bridged and contacts shorter than ``min_contact_s`` or peaking below a fifth of the record's
    highest contact dropped, so noise around the threshold (a noisy unloaded plate) creates no events. Heel strike and toe off are the threshold crossings, interpolated
    linearly between samples. A contact already under way at the start of the GRF record is
    not a heel strike (and one still under way at its end not a toe off), unless the record
    was cut at the plate contact itself: its first (last) sample carries at most
    ``EDGE_EVENT_FRACTION`` of that contact's peak, so the event is that sample (a stance-only
    export; walking loads the foot at ~10-20 BW/s, so the true event is within ~10 ms of it).

Gait cycle (for :func:`normalise_to_gait_cycle` and every later stage), from what the trial has,
in this order of preference (``GaitEvents.cycle_source`` says which one was used):

    1. ``"stride"``: two heel strikes of the braced foot; of several strides, the one
       overlapping the analysed window the most (to the millisecond) — of those, the one a
       JointReaction file covers the most, then the first clear of the data's edges by
       :data:`EDGE_CLEARANCE_S` (the low-pass bends the first and last frames), then the first —
       or the stride time they measure, from the first or last of them, when the window covers
       that cycle's stance more. The summary says which stride of how many.
    2. ``"contralateral stride"``: one heel strike of the braced foot, and the other foot's
       stride time (median time between its heel strikes); left and right stride times of
       steady walking agree within a few percent.
    3. ``"stride_time"``: ``[gait] stride_time_s`` / ``unloader run --stride-time`` when given.
       A stated stride time is used over the estimates below (the user knows the trial), never
       over a measured stride of the braced foot (a warning when the two differ by > 10 %).
    4. ``"event ratios"``: the braced heel strike, and the braced foot's toe off and/or the
       other foot's events, placed at their usual phase of the cycle (Whittle, *Gait
       Analysis: an introduction*, 4th ed. 2007, Fig. 2.2: opposite toe off 12 %, opposite
       initial contact 50 %, toe off 62 %; Perry & Burnfield 2010 give 10 / 50 / 60 %). The
       stride time is the least-squares fit ``t_event - t_hs = phase * T`` over those events.
    5. ``"periodicity"``: the period of the kinematics (autocorrelation of the hip and knee
       angles over the trial), when the trial lasts at least 1.5 periods.
    6. ``"window"``: none of these: the analysed window itself (not a gait cycle; a warning).

    A cycle of a known duration (2-5) either starts at a braced heel strike or ends at one,
    whichever the analysed window covers more (a trial from mid-stance to the next heel strike
    is the cycle ending there). When the braced foot has no heel strike, the cycle's start is placed from another event
    (its toe off at 62 %, else the other foot's heel strike at 50 %), else at the window's
    start; ``GaitEvents.cycle_anchor`` says which. Percentages the kinematics do not cover are
    NaN, never extrapolated.

    Shipped trials: subject01 walk1 (IK 0.4-1.6 s, GRF 0-2.5 s) has right heel strikes at
    0.618 s and 1.852 s, a true stride of which the kinematics cover 0-79 % (stance, toe off at
    64 %, and early swing); lenhart2015 overground 17 has one right heel strike (1.263 s) on
    force plate 2 and uses the left stride (plates 1 and 3), giving 1.263-2.310 s.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.params import param
from pipeline.trial import ExternalLoad, GaitEvents, Table

log = logging.getLogger(__name__)

#: Usual phases (fraction of the cycle from the braced heel strike) of the other gait events
#: (Whittle 2007, Fig. 2.2): opposite toe off, opposite heel strike, toe off.
OPPOSITE_TOE_OFF_PHASE = 0.12
OPPOSITE_HEEL_STRIKE_PHASE = 0.50
TOE_OFF_PHASE = 0.62

#: A contact under way at the GRF record's first (last) sample still has its heel strike (toe off)
#: at that sample when the sample carries at most this fraction of the contact's peak vertical force.
EDGE_EVENT_FRACTION = 0.10

CYCLE_SOURCES = ("stride", "contralateral stride", "stride_time", "event ratios", "periodicity", "window")

#: s: a stride starting or ending nearer than this to the analysed data's edge is passed over for one
#: inside: the coordinates' low-pass bends its frames (half a period of 6 Hz is 83 ms).
EDGE_CLEARANCE_S = 0.1


@dataclasses.dataclass(frozen=True)
class GaitEventConfig:
    """Ingest: gait-event detection on the vertical GRF, the gait cycle and input-validation thresholds."""

    side: str = param("r", "", "foot/knee whose gait events are detected (the braced side): 'r' or 'l'")
    threshold_n: float = param(
        20.0,
        "N",
        "vertical GRF above which the foot is in contact (heel strike / toe off are its crossings)",
        "issue #2 default; force-plate contact thresholds of 10-50 N are common practice",
    )
    min_contact_s: float = param(0.1, "s", "contacts shorter than this are noise, not stance (walking stance ~0.6 s)")
    min_gap_s: float = param(0.05, "s", "contact gaps shorter than this are bridged (noise around the threshold)")
    min_rows: int = param(4, "", "fewest time steps a kinematics/GRF/output file may have")
    max_abs_angle_rad: float = param(
        2 * math.pi,
        "rad",
        "with inDegrees=no, a rotational coordinate beyond this is taken to be in degrees (an error)",
    )
    min_peak_angle_deg: float = param(
        5.0,
        "deg",
        "with inDegrees=yes, if no rotational coordinate ever exceeds this the file is taken to be in "
        "radians (an error): walking flexes the knee ~60 deg, while radian values stay below ~1.5",
    )
    stride_time_s: float = param(
        0.0,
        "s",
        "stride time of the braced foot when the trial has one heel strike of it (0: not stated; "
        "then estimated from the other events or the kinematics' periodicity)",
    )
    min_stride_s: float = param(0.5, "s", "shortest plausible stride time (running ~0.7 s) for the estimates")
    max_stride_s: float = param(2.5, "s", "longest plausible stride time (slow walking ~1.6 s) for the estimates")

    def __post_init__(self) -> None:
        if self.side not in ("r", "l"):
            raise UnloaderError(f"[gait] side must be 'r' or 'l', not {self.side!r}")
        for name in ("threshold_n", "min_contact_s", "min_gap_s", "max_abs_angle_rad", "min_peak_angle_deg",
                     "stride_time_s", "min_stride_s", "max_stride_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise UnloaderError(f"[gait] {name} must be a finite non-negative number, not {value!r}")
        if not (isinstance(self.min_rows, int) and self.min_rows >= 2):
            raise UnloaderError(f"[gait] min_rows must be an integer >= 2, not {self.min_rows!r}")
        if not self.min_stride_s < self.max_stride_s:
            raise UnloaderError(f"[gait] min_stride_s ({self.min_stride_s:g}) must be below max_stride_s ({self.max_stride_s:g})")


# --------------------------------------------------------------------------- events on the GRF


MIN_PEAK_FRACTION = 0.2  # a stance loads the foot to ~1-1.2 BW; plate noise in swing reaches tens of N
MAX_OFFSET_FRACTION = 0.1  # an unloaded plate's offset is tens of N, a stance's load hundreds
MAX_RIPPLE_SAMPLES = 2  # a dip under the threshold this short, on a contact's edge, is ripple, not a gap


def contact_intervals(
    time: np.ndarray,
    vertical_force: np.ndarray,
    threshold_n: float,
    *,
    min_contact_s: float = 0.1,
    min_gap_s: float = 0.05,
    unloaded_n: float = 0.0,
) -> list[tuple[int, int]]:
    """Index ranges ``(first, last)`` (inclusive) where ``vertical_force`` (N) exceeds ``threshold_n``.

    1. The runs above the threshold that carry load: peaking at ``MIN_PEAK_FRACTION`` of the most
       loaded run lasting ``min_contact_s`` (its median: ~a body weight for a stance, which one
       glitch sample of thousands of newtons does not set), and the runs next to them across a
       dip of a sample or two that stays above halfway from the plate's unloaded level
       ``unloaded_n`` (threshold ripple on a contact's edge). Noise of an unloaded plate crossing
       the threshold (tens of N) is none of them, however often it does.
       A run cut by the start or end of the record is kept whatever its load.
    2. Those runs bridged across gaps shorter than ``min_gap_s``, then contacts shorter than
       ``min_contact_s`` dropped (s), except a contact cut by the start or end of the record.

    Example
    -------
    >>> t = np.arange(10) * 0.1
    >>> contact_intervals(t, np.array([0, 50, 60, 0, 70, 80, 90, 0, 0, 0.0]), 20.0)
    [(1, 2), (4, 6)]
    """
    force = np.asarray(vertical_force, dtype=float)
    on = force > threshold_n
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    runs = list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist()))
    if not runs:
        return []
    last = len(on) - 1
    peaks = [float(force[a:b + 1].max()) for a, b in runs]
    lasting = [float(np.median(force[a:b + 1])) for a, b in runs if time[b] - time[a] >= min_contact_s]
    scale = max(lasting) if lasting else max(peaks)
    # a run cut by the start or end of the record is a contact's visible part, whatever its load
    loaded = [peak >= MIN_PEAK_FRACTION * scale or a == 0 or b == last for peak, (a, b) in zip(peaks, runs)]
    halfway = 0.5 * (threshold_n + unloaded_n)

    def ripple(i: int) -> bool:  # the dip between runs i and i + 1: a sample or two, above halfway
        gap = force[runs[i][1] + 1:runs[i + 1][0]]
        return len(gap) <= MAX_RIPPLE_SAMPLES and float(gap.min()) >= halfway

    for i in range(len(runs) - 1):  # forward, then backward: ripple next to a loaded run is loaded
        loaded[i + 1] = loaded[i + 1] or (loaded[i] and ripple(i))
    for i in range(len(runs) - 2, -1, -1):
        loaded[i] = loaded[i] or (loaded[i + 1] and ripple(i))
    merged: list[tuple[int, int]] = []
    for (first, end), keep in zip(runs, loaded):
        if not keep:
            continue
        if merged and time[first] - time[merged[-1][1]] < min_gap_s:
            merged[-1] = (merged[-1][0], end)
        else:
            merged.append((first, end))
    # a contact cut by the start or end of the record is kept whatever its length
    return [(int(a), int(b)) for a, b in merged if time[b] - time[a] >= min_contact_s or a == 0 or b == last]


def _crossing(time: np.ndarray, force: np.ndarray, below: int, above: int, threshold: float) -> float:
    """Time (s) at which ``force`` crosses ``threshold`` between two neighbouring samples."""
    f0, f1 = force[below], force[above]
    if f1 == f0:
        return float(time[above])
    fraction = (threshold - f0) / (f1 - f0)
    return float(time[below] + fraction * (time[above] - time[below]))


def unloaded_level(force: np.ndarray) -> float | None:
    """The vertical force (N) a plate reads while the foot is off it, when the record shows one:
    its lowest 30 % of samples flat (spread under 2 % of the peak, or 5 N) and small (under
    ``MAX_OFFSET_FRACTION`` of the peak: a plate both feet share never unloads); None otherwise (a
    stance-only record's lowest samples lie on its steep edges)."""
    force = np.asarray(force, dtype=float)
    if force.size < 20:
        return None
    # the lowest 30 %: most of a walking record's unloaded samples (swing is ~40 % of a foot's
    # cycle), so their median sits near the plate's level, not in its noise's lower tail
    low = force[force <= np.percentile(force, 30)]
    level, peak = float(np.median(low)), float(np.percentile(force, 99))
    # flat, and an offset (tens of N), not a load: both feet on one treadmill plate never unload it
    if np.std(low) < max(5.0, 0.02 * peak) and abs(level) < MAX_OFFSET_FRACTION * peak:
        return level
    return None


def foot_events(time: np.ndarray, vertical_force: np.ndarray, gait: GaitEventConfig,
                side: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Heel strikes and toe offs (s) of one foot from its vertical GRF (N).

    A plate reading the threshold or more while unloaded (not zeroed: :func:`unloaded_level`)
    would hold the foot in contact throughout, and one reading less than minus half of it would
    delay every heel strike; the threshold is then taken above that level, with a warning.

    Example
    -------
    >>> t = np.arange(8) * 0.1
    >>> hs, to = foot_events(t, np.array([0, 0, 100, 300, 300, 100, 0, 0.0]), GaitEventConfig())
    >>> [round(float(x), 4) for x in hs], [round(float(x), 4) for x in to]
    ([0.12], [0.58])
    """
    force = np.asarray(vertical_force, dtype=float)
    threshold = gait.threshold_n
    floor = unloaded_level(force)
    if floor is not None and (floor >= threshold or floor <= -0.5 * threshold):
        threshold = floor + gait.threshold_n  # the threshold above the plate's own level
        log.warning("the %s foot's vertical GRF reads %.0f N while unloaded (a plate not zeroed): contact is "
                    "taken above %.0f N", {"r": "right", "l": "left"}.get(side, "tracked"), floor, threshold)
    else:
        floor = 0.0
    intervals = contact_intervals(time, force, threshold, min_contact_s=gait.min_contact_s, min_gap_s=gait.min_gap_s,
                                  unloaded_n=floor)
    last = len(force) - 1
    strikes = [_crossing(time, force, a - 1, a, threshold) for a, _ in intervals if a > 0]
    offs = [_crossing(time, force, b + 1, b, threshold) for _, b in intervals if b < last]
    if intervals and intervals[0][0] == 0 and _cut_at_contact(force, *intervals[0], edge=0):
        strikes.insert(0, float(time[0]))
        log.info("the GRF record starts at a heel strike (%.0f N at %.3f s): the heel strike is its first sample",
                 force[0], time[0])
    if intervals and intervals[-1][1] == last and last > 0 and _cut_at_contact(force, *intervals[-1], edge=last):
        offs.append(float(time[last]))
        log.info("the GRF record ends at a toe off (%.0f N at %.3f s): the toe off is its last sample",
                 force[last], time[last])
    return np.array(strikes), np.array(offs)


def _cut_at_contact(force: np.ndarray, first: int, last: int, *, edge: int) -> bool:
    """Whether the contact ``force[first:last+1]`` (N) was cut by the record at its contact event:
    the edge sample carries at most :data:`EDGE_EVENT_FRACTION` of the contact's peak (a record
    starting in the falling tail of a stance has its largest force there, and so does not count)."""
    return bool(force[edge] <= EDGE_EVENT_FRACTION * np.max(force[first : last + 1]))


def side_of_body(body: str) -> str | None:
    """``"r"``/``"l"`` from an OpenSim body name's suffix (``calcn_r`` -> ``"r"``), else None.

    Example
    -------
    >>> side_of_body("calcn_l"), side_of_body("platform")
    ('l', None)
    """
    lowered = body.lower()
    for side in ("r", "l"):
        if lowered.endswith("_" + side):
            return side
    return None


def side_from_text(text: str) -> str:
    """A braced knee as labs write it (``r``, ``L``, ``Right``, ``left``) as ``"r"``/``"l"``; any
    other text comes back stripped and lower-cased, for the caller to refuse.

    >>> side_from_text(" Left"), side_from_text("R"), side_from_text("both")
    ('l', 'r', 'both')
    """
    word = str(text).strip().lower()
    return {"right": "r", "left": "l"}.get(word, word)


def vertical_grf(loads: list[ExternalLoad], side: str) -> tuple[np.ndarray, np.ndarray] | None:
    """Time (s) and summed vertical force (N, ground Y) of the loads on ``side``'s bodies (None if none):
    a load's ``side`` from the model's tree when ingest set it, else its body's name.

    A force expressed in a body (an instrumented shoe's) counts with its magnitude: its vertical
    part would need the body's orientation, and a floor's reaction is mostly vertical (at the
    20-N contact threshold the shear changes the magnitude by well under a newton).
    """
    chosen = [load for load in loads if (getattr(load, "side", "") or side_of_body(load.body)) == side]
    if not chosen:
        return None
    parts = [load.force[:, 1] if load.force_expressed_in == "ground" else np.linalg.norm(load.force, axis=1)
             for load in chosen]
    return chosen[0].time, np.sum(parts, axis=0)


def detect_gait_events(
    loads: list[ExternalLoad],
    gait: GaitEventConfig = GaitEventConfig(),
    *,
    window: tuple[float, float] | None = None,
    xml_path: str | os.PathLike | None = None,
    kinematics: Table | None = None,
    prefer: tuple[float, float] | None = None,
) -> GaitEvents:
    """Heel strikes, toe offs and the gait cycle of ``gait.side`` from the external loads.

    ``window``: the analysed time range (s), to choose the cycle (see the module docstring);
    None uses the whole GRF record. ``prefer``: the time range (s) of a record the cycle should
    lie in among equally covered strides (a JointReaction file's). ``kinematics``: the trial's
    coordinates, for the periodicity rule. ``xml_path`` only names the file in errors.

    Example
    -------
    >>> from pipeline.opensim.external_loads import read_external_loads
    >>> from pipeline.paths import shipped_file
    >>> loads = read_external_loads(shipped_file("datasets", "subject01/subject01_walk1_grf.xml"))
    >>> events = detect_gait_events(loads, window=(0.4, 1.6))
    >>> events.cycle_source, round(events.cycle_start, 3), round(events.cycle_end, 3)
    ('stride', 0.618, 1.852)
    """
    tracked = vertical_grf(loads, gait.side)
    if tracked is None:
        bodies = ", ".join(sorted({load.body for load in loads})) or "none"
        raise UnloaderError(
            f"no ExternalForce acts on a body of side {gait.side!r} (bodies: {bodies}); "
            f"brace the loaded knee (--side {'l' if gait.side == 'r' else 'r'}, or [gait] side) or fix applied_to_body",
            file=xml_path,
        )
    time, force = tracked
    strikes, offs = foot_events(time, force, gait, gait.side)
    other_side = "l" if gait.side == "r" else "r"
    other = vertical_grf(loads, other_side)
    other_strikes, other_offs = (foot_events(other[0], other[1], gait, other_side) if other is not None
                                 else (np.array([]), np.array([])))
    if window is None:
        window = (float(time[0]), float(time[-1]))
    cycle = build_gait_cycle(
        FootEvents(strikes, offs), FootEvents(other_strikes, other_offs), window, gait, kinematics=kinematics,
        prefer=prefer,
    )
    return GaitEvents(
        side=gait.side,
        heel_strikes=strikes,
        toe_offs=offs,
        threshold_n=gait.threshold_n,
        cycle_start=cycle.start,
        cycle_end=cycle.end,
        cycle_rule=cycle.source,
        cycle_anchor=cycle.anchor,
        other_heel_strikes=other_strikes,
        other_toe_offs=other_offs,
    )


# --------------------------------------------------------------------------- the gait cycle


@dataclasses.dataclass(frozen=True)
class FootEvents:
    """Heel strikes and toe offs (s) of one foot."""

    heel_strikes: np.ndarray
    toe_offs: np.ndarray


@dataclasses.dataclass(frozen=True)
class GaitCycle:
    """One gait cycle (s) and how it was found (:data:`CYCLE_SOURCES`, anchor of its start)."""

    start: float
    end: float
    source: str
    anchor: str = "heel strike"

    @property
    def stride_time(self) -> float:
        return self.end - self.start


def _stride_rank(stride: tuple[float, float], window: tuple[float, float], prefer) -> tuple:
    """How well a stride (s) suits as the cycle: the share of it the analysed window covers, then the
    preferred record inside it, to 0.1 % (so that sampling rates and strides a millisecond longer do
    not break ties), then whether it is clear of the window's edges by :data:`EDGE_CLEARANCE_S`
    (``max`` takes the first best)."""
    def overlap(a: float, b: float) -> float:
        return round(max(0.0, min(stride[1], b) - max(stride[0], a)) / (stride[1] - stride[0]), 3)

    a, b = window
    preferred = overlap(max(a, prefer[0]), min(b, prefer[1])) if prefer is not None else 0.0
    clear = stride[0] - a >= EDGE_CLEARANCE_S and b - stride[1] >= EDGE_CLEARANCE_S
    return overlap(a, b), preferred, clear


def build_gait_cycle(
    braced: FootEvents,
    other: FootEvents,
    window: tuple[float, float],
    gait: GaitEventConfig = GaitEventConfig(),
    *,
    kinematics: Table | None = None,
    prefer: tuple[float, float] | None = None,
) -> GaitCycle:
    """The gait cycle of the braced foot by the rules of the module docstring (``prefer``: as
    :func:`detect_gait_events`'s).

    Example
    -------
    >>> none = np.array([])
    >>> build_gait_cycle(FootEvents(np.array([1.0]), np.array([1.62])), FootEvents(none, none), (0.9, 2.1))
    GaitCycle(start=1.0, end=2.0, source='event ratios', anchor='heel strike')
    """
    a, b = window

    def overlap(start: float, end: float) -> float:
        return min(end, b) - max(start, a)

    strikes = np.asarray(braced.heel_strikes, dtype=float)
    def coverage(c) -> tuple[float, float]:
        # how much of the cycle's stance the window covers, then of the whole cycle (shares, to 0.1 %:
        # a cycle a millisecond longer is not better covered)
        duration = c[1] - c[0]
        return (round(overlap(c[0], c[0] + TOE_OFF_PHASE * duration) / (TOE_OFF_PHASE * duration), 3),
                round(overlap(c[0], c[1]) / duration, 3))

    def best_cycle(fits, source: str) -> GaitCycle:
        # each (heel strike, duration) gives the cycle starting there and the one ending there; the
        # one whose stance the window covers more (then the whole cycle), forward on a tie
        cycles = [c for h, d in fits for c in ((h, h + d, "heel strike"), (h - d, h, "next heel strike"))]
        start, end, anchor = max(cycles, key=coverage)
        return GaitCycle(start, end, source, anchor)

    strides = [(float(s), float(e)) for s, e in zip(strikes[:-1], strikes[1:])]
    if strides:
        start, end = max(strides, key=lambda c: _stride_rank(c, window, prefer))
        _warn_if_stated_differs(end - start, gait)
        # the measured stride time from its first or last heel strike, when the window covers that
        # cycle's stance better (a GRF record starting at a heel strike well before the kinematics)
        (s0, e0), (s1, e1) = strides[0], strides[-1]
        beyond = max([(s0 - (e0 - s0), s0, "next heel strike"), (e1, e1 + (e1 - s1), "heel strike")], key=coverage)
        if coverage(beyond) > coverage((start, end)):
            return GaitCycle(beyond[0], beyond[1], "stride", beyond[2])
        return GaitCycle(start, end, "stride")
    other_strikes = np.asarray(other.heel_strikes, dtype=float)
    anchors = [float(h) for h in strikes]

    if len(anchors) and len(other_strikes) >= 2 and not gait.stride_time_s:
        duration = float(np.median(np.diff(other_strikes)))
        if gait.min_stride_s <= duration <= gait.max_stride_s:
            return best_cycle([(h, duration) for h in anchors], "contralateral stride")
    if gait.stride_time_s:
        if len(anchors):
            return best_cycle([(h, gait.stride_time_s) for h in anchors], "stride_time")
        return _anchored(gait.stride_time_s, "stride_time", braced, other, window)
    if len(anchors):
        fits = [(h, _stride_from_event_ratios(h, braced, other, gait)) for h in anchors]
        fits = [(h, t) for h, t in fits if t is not None]
        if fits:
            return best_cycle(fits, "event ratios")
    period = None if kinematics is None else kinematics_period(kinematics, gait)
    if period is not None:
        return _anchored(period, "periodicity", braced, other, window)
    log.warning(
        "no gait cycle found (braced heel strikes %s, no stride time): the analysed window %.3f-%.3f s "
        "stands for the cycle; give --stride-time or [gait] stride_time_s",
        strikes.round(3).tolist(), a, b,
    )
    return GaitCycle(float(a), float(b), "window", "window start")


def _warn_if_stated_differs(measured: float, gait: GaitEventConfig) -> None:
    if gait.stride_time_s and abs(measured - gait.stride_time_s) > 0.1 * measured:
        log.warning(
            "the braced foot's measured stride (%.3f s) is used, not the stated stride_time_s = %.3f s",
            measured, gait.stride_time_s,
        )


def _anchored(duration: float, source: str, braced: FootEvents, other: FootEvents, window) -> GaitCycle:
    """A cycle of ``duration`` s whose start is a braced heel strike, else placed from another event."""
    a, b = window

    def overlap(start: float) -> float:
        return min(start + duration, b) - max(start, a)

    candidates = [(float(h), "heel strike") for h in braced.heel_strikes]
    if not candidates:
        candidates = [(float(t) - TOE_OFF_PHASE * duration, "toe off") for t in braced.toe_offs]
    if not candidates:
        candidates = [(float(h) - OPPOSITE_HEEL_STRIKE_PHASE * duration, "contralateral heel strike") for h in other.heel_strikes]
    if not candidates:
        return GaitCycle(float(a), float(a) + duration, source, "window start")
    start, anchor = max(candidates, key=lambda c: overlap(c[0]))
    return GaitCycle(start, start + duration, source, anchor)


def _stride_from_event_ratios(heel_strike: float, braced: FootEvents, other: FootEvents, gait: GaitEventConfig) -> float | None:
    """Least-squares stride time (s) from the events around ``heel_strike`` at their usual phases.

    Used: the braced foot's next toe off (62 %), the other foot's next heel strike (50 %) and
    toe off (12 %), and its previous heel strike (-50 %), each only if it gives a plausible
    stride on its own; the braced foot's previous toe off (-38 %) only when none of the first
    three does (a trial ending at this heel strike). At least one event at ±50 %, 62 % or -38 % is needed: the 12 % toe off alone
    is too close to the heel strike to scale to a whole cycle.
    """
    lo, hi = gait.min_stride_s, gait.max_stride_s
    pairs: list[tuple[float, float]] = []  # (phase, time after the heel strike)

    def nearest(times, phase: float) -> None:
        # the event whose implied stride is plausible and closest to the phase's window
        for t in sorted(np.asarray(times, dtype=float), key=lambda t: abs(t - heel_strike)):
            d = t - heel_strike
            if d * phase > 0 and lo <= d / phase <= hi:
                pairs.append((phase, d))
                return

    nearest(braced.toe_offs, TOE_OFF_PHASE)
    nearest(other.heel_strikes, OPPOSITE_HEEL_STRIKE_PHASE)
    nearest(other.heel_strikes, -OPPOSITE_HEEL_STRIKE_PHASE)
    if not pairs:  # the previous cycle's toe off, only when nothing else tells (its phase varies with the stance's length)
        nearest(braced.toe_offs, TOE_OFF_PHASE - 1.0)
    if not pairs:
        return None
    nearest(other.toe_offs, OPPOSITE_TOE_OFF_PHASE)
    phases, delays = np.array(pairs).T
    return float(phases @ delays / (phases @ phases))


def kinematics_period(kinematics: Table, gait: GaitEventConfig = GaitEventConfig()) -> float | None:
    """The stride period (s) of the hip and knee angles, by autocorrelation; None when not periodic.

    Each rotational ``hip``/``knee`` column moving more than 5 deg is resampled uniformly (at
    most 200 Hz) and centred; the Pearson correlation of the signal with itself shifted by a lag is averaged
    over those columns, for lags between ``min_stride_s`` and ``max_stride_s`` that leave at
    least a third of the trial overlapping. The period is the lag of the largest correlation
    (refined by a parabola through its neighbours), kept when that correlation is >= 0.8.

    Example
    -------
    >>> t = np.arange(0, 3.0, 0.01)
    >>> table = Table(t, ["knee_angle_r"], np.deg2rad(30 * np.sin(2 * np.pi * t / 1.1))[:, None], False, rotational=[True])
    >>> round(kinematics_period(table), 3)
    1.1
    """
    time = np.asarray(kinematics.time, dtype=float)
    if len(time) < 8 or len(kinematics.rotational) != len(kinematics.columns):
        return None
    names = [c for c, rot in zip(kinematics.columns, kinematics.rotational)
             if rot and not c.endswith("_speed") and ("hip" in c.lower() or "knee" in c.lower())]
    columns = [kinematics.column(c) for c in names]
    columns = [x for x in columns if np.ptp(x) > math.radians(5.0)]
    if not columns:
        return None
    dt = max(float(np.median(np.diff(time))), 0.005)  # 200 Hz is plenty (the parabola refines the lag)
    grid = np.arange(time[0], time[-1] + dt / 2, dt)
    signals = [np.interp(grid, time, x) for x in columns]
    signals = [x - x.mean() for x in signals]
    n = len(grid)
    lags = np.arange(max(1, int(gait.min_stride_s / dt)), min(int(gait.max_stride_s / dt), (2 * n) // 3) + 1)
    if len(lags) < 3:
        return None
    score = np.array([np.mean([_pearson(x[:-k], x[k:]) for x in signals]) for k in lags])
    best = int(np.argmax(score))
    if score[best] < 0.8 or best in (0, len(lags) - 1):
        return None
    y0, y1, y2 = score[best - 1 : best + 2]
    shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) if (y0 - 2 * y1 + y2) != 0 else 0.0
    return float((lags[best] + shift) * dt)


def _pearson(x: np.ndarray, y: np.ndarray) -> float:
    x, y = x - x.mean(), y - y.mean()
    denominator = math.sqrt(float(x @ x) * float(y @ y))
    return float(x @ y) / denominator if denominator > 0 else 0.0


def gait_cycle(
    heel_strikes: np.ndarray, other_heel_strikes: np.ndarray, window: tuple[float, float]
) -> tuple[float, float, str]:
    """``(start, end, source)`` of the gait cycle (s) from heel strikes alone (rules 1, 2 and 6).

    Example
    -------
    >>> gait_cycle(np.array([0.618, 1.853]), np.array([1.247, 2.46]), (0.4, 1.6))
    (0.618, 1.853, 'stride')
    >>> gait_cycle(np.array([1.263]), np.array([0.741, 1.7885]), (1.21, 2.32))[2]
    'contralateral stride'
    """
    none = np.array([])
    cycle = build_gait_cycle(FootEvents(np.asarray(heel_strikes), none), FootEvents(np.asarray(other_heel_strikes), none), window)
    return cycle.start, cycle.end, cycle.source


def normalise_to_gait_cycle(
    time: np.ndarray, values: np.ndarray, events: GaitEvents, n: int = 101
) -> tuple[np.ndarray, np.ndarray]:
    """Resample ``values`` (sampled at ``time``, s) on 0-100 % of the gait cycle of ``events``.

    Returns ``(percent, resampled)``: ``percent`` (n,) from 0 to 100, ``resampled`` (n, ...)
    by linear interpolation; percentages outside ``time`` are NaN (no extrapolation), except
    within half a sample step of its first or last sample, which take that sample (a record cut
    at the heel strike often starts a fraction of a frame after it: 0 % is then the first frame,
    not a NaN). The cycle is ``events.cycle_start``-``events.cycle_end`` (see ``events.cycle_source``).

    Example
    -------
    >>> ev = GaitEvents("r", np.array([1.0, 2.0]), np.array([1.6]), 20.0, 1.0, 2.0, "stride")
    >>> pct, v = normalise_to_gait_cycle(np.array([1.0, 1.5]), np.array([0.0, 5.0]), ev, n=5)
    >>> pct.tolist(), v.tolist()[:3], bool(np.isnan(v[3]))
    ([0.0, 25.0, 50.0, 75.0, 100.0], [0.0, 2.5, 5.0], True)
    """
    if n < 2:
        raise ValueError("n must be at least 2")
    start, end = events.cycle_start, events.cycle_end
    if not (math.isfinite(start) and math.isfinite(end) and end > start):
        raise ValueError(f"events carry no gait cycle (start {start}, end {end})")
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.shape[0] != time.shape[0]:
        raise ValueError(f"values have {values.shape[0]} rows, time has {time.shape[0]}")
    percent = np.linspace(0.0, 100.0, n)
    query = start + percent / 100.0 * (end - start)
    if len(time) > 1:
        half_step = 0.5 * float(np.median(np.diff(time)))
        query = np.where((query < time[0]) & (query > time[0] - half_step), time[0], query)
        query = np.where((query > time[-1]) & (query < time[-1] + half_step), time[-1], query)
    flat = values.reshape(len(time), -1)
    out = np.column_stack([np.interp(query, time, flat[:, j], left=np.nan, right=np.nan) for j in range(flat.shape[1])])
    return percent, out.reshape((n,) + values.shape[1:])


def cycle_coverage(time: np.ndarray, events: GaitEvents) -> tuple[float, float]:
    """The part of the gait cycle (%, from-to) that samples at ``time`` (s) cover.

    Example
    -------
    >>> ev = GaitEvents("r", np.array([1.0, 2.0]), np.array([]), 20.0, 1.0, 2.0, "stride")
    >>> cycle_coverage(np.array([0.5, 1.8]), ev)
    (0.0, 80.0)
    """
    start, end = events.cycle_start, events.cycle_end
    span = end - start
    lo = (max(float(time[0]), start) - start) / span * 100.0
    hi = (min(float(time[-1]), end) - start) / span * 100.0
    return round(lo, 6), round(max(hi, lo), 6)


def stance_window(events: GaitEvents) -> tuple[float, float]:
    """The braced foot's stance in its gait cycle (s): from the cycle's heel strike to the first toe
    off after it, or to ``TOE_OFF_PHASE`` of the cycle when no toe off was found in it.

    Example
    -------
    >>> ev = GaitEvents("r", np.array([1.0, 2.0]), np.array([1.62]), 20.0, 1.0, 2.0, "stride")
    >>> stance_window(ev)
    (1.0, 1.62)
    """
    start = float(events.cycle_start)
    return start, stance_end(start, float(events.cycle_end), events.toe_offs)[0]


def stance_end(start: float, end: float, toe_offs) -> tuple[float, bool]:
    """(the toe off (s) ending the stance of the cycle ``start``-``end``: the first of ``toe_offs``
    inside it, else ``TOE_OFF_PHASE`` of the cycle; whether it was estimated so).

    >>> stance_end(1.0, 2.0, [0.4, 1.6]), stance_end(1.0, 2.0, [])
    ((1.6, False), (1.62, True))
    """
    toe_offs = np.asarray(toe_offs, dtype=float)
    inside = toe_offs[(toe_offs > start) & (toe_offs < end)]
    return (float(inside[0]), False) if inside.size else (start + TOE_OFF_PHASE * (end - start), True)


def frames_in(time, window) -> np.ndarray:
    """Boolean mask of the frames of ``time`` (s) inside ``window`` (s, from-to, e.g. the gait cycle);
    every frame without a window or when fewer than two fall in it.

    >>> frames_in(np.array([0.0, 0.5, 1.0, 1.5]), (0.4, 1.2)).tolist()
    [False, True, True, False]
    """
    t = np.asarray(time, dtype=float)
    if window is None:
        return np.ones(t.shape, bool)
    inside = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    return inside if inside.sum() >= 2 else np.ones(t.shape, bool)
