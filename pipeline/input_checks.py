"""What a trial's inputs must satisfy, checked on plain data before and after the dynamics.

Each check takes the trial's spec (for the file names its messages give), the model and the
ingested trial (or the dynamics stage's output) and either returns quietly, logs a warning for
inputs that run but mislead, or raises an :class:`~pipeline.errors.UnloaderError` naming the file
for inputs whose numbers would be wrong: a GRF across gravity, in millimetres, on the plate, far
from every foot; a column in degrees in a radians file; a cycle the data barely cover.
OpenSim is Y-up; the checks that need up take it against the model's gravity (:func:`model_up`).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from pipeline.config import RunConfig
from pipeline.errors import UnloaderError
from pipeline.units import STANDARD_GRAVITY

if TYPE_CHECKING:
    from pipeline.job import TrialSpec

log = logging.getLogger(__name__)


MIN_GRF_RATE_HZ = 100.0  # a walking GRF sampled at this or more loses nothing (force plates record 100-2000 Hz)


def check_sample_rates(spec: TrialSpec, trial) -> None:
    """Warn when the GRF is sampled more coarsely than the kinematics and under
    :data:`MIN_GRF_RATE_HZ`: the loads are then interpolated between samples further apart than
    the motion's (e.g. 7 Hz under 60 Hz). A force plate's 600 Hz under kinematics upsampled to
    1 kHz (the OpenSim tutorial's) is not."""
    from pipeline.trial import mean_rate_hz

    kinematics_hz = mean_rate_hz(trial.time)
    for load in trial.external_loads:
        grf_hz = mean_rate_hz(load.time)
        if grf_hz < kinematics_hz and grf_hz < MIN_GRF_RATE_HZ:
            log.warning(
                "%s: the force %r is sampled at %.3g Hz, below the kinematics' %.3g Hz: the loads are "
                "interpolated between coarse samples (export the GRF at its recorded rate)",
                spec.external_loads, load.name, grf_hz, kinematics_hz,
            )


def check_cycle_clear_of_filter_edges(spec: TrialSpec, config: RunConfig, trial) -> None:
    """Warn when the gait cycle's heel strike (or its stance's toe off) lies within half a filter
    period (0.5 / cutoff: 83 ms at 6 Hz) of the analysed data's start (end): the low-pass of the
    coordinates, OpenSim's own with its padding, bends the first and last frames (a crop at the
    heel strike: the compressive force 0.45 BW off on its first frame), and the loading response
    with them."""
    from pipeline.gait_events import stance_window

    cutoff = config.dynamics.filter.cutoff_hz
    events = getattr(trial, "events", None)
    if cutoff <= 0 or events is None or not (np.isfinite(events.cycle_start) and np.isfinite(events.cycle_end)):
        return
    edge = 0.5 / cutoff
    start = max(float(trial.time[0]), config.dynamics.start_time)
    end = min(float(trial.time[-1]), config.dynamics.end_time)
    heel_strike, toe_off = stance_window(events)

    def detected(t, events_s) -> bool:  # an event of the GRF, not a cycle estimated from periodicity
        return bool(np.any(np.abs(np.asarray(events_s, dtype=float) - t) < 1e-9))

    def where(t, edge_t, name) -> str:
        return f"{abs(t - edge_t):.3f} s {'after' if t >= edge_t else 'before'} the data's {name}"

    close = ([f"its heel strike {where(heel_strike, start, 'start')}"]
             if abs(heel_strike - start) < edge and detected(heel_strike, events.heel_strikes) else [])
    close += ([f"its toe off {where(toe_off, end, 'end')}"]
              if abs(end - toe_off) < edge and detected(toe_off, events.toe_offs) else [])
    if close:
        log.warning("%s: the gait cycle has %s: the %g-Hz low-pass of the coordinates (OpenSim's, with its padding) "
                    "bends the first and last %.2f s of the data, and the stance's loads with them; export %.1f s "
                    "or more around the stance, or give kinematics already filtered with [dynamics.filter] cutoff_hz = -1",
                    spec.kinematics, " and ".join(close), cutoff, edge, 2 * edge)


MASS_MISMATCH = 0.15  # relative difference between the subject's mass and the model's that gets a warning


GRF_PEAK_BW = (0.6, 3.5)  # summed vertical GRF peak, body weights: below a stance's, above a run's


def check_subject_and_loads(spec: TrialSpec, trial, kmodel) -> None:
    """Warn about inputs that run but mislead: a subject mass far from the scaled model's (every BW
    figure, and ``unloader compare``, divides by it) or from what the ground reaction weighs (its
    summed vertical peak outside :data:`GRF_PEAK_BW` body weights), and a vertical ground reaction mostly
    downward (a force plate's sign convention: OpenSim wants the force of the ground on the foot,
    +Y up in ground; with it negated no heel strike is found and the loads are wrong)."""
    from pipeline.inverse_dynamics_tool import model_mass as mass_of

    model_mass = mass_of(kmodel)
    if model_mass > 0 and abs(spec.mass - model_mass) > MASS_MISMATCH * model_mass:
        log.warning("%s: the subject's mass %.1f kg differs from the model's %.1f kg by %.0f %%: the BW figures use %.1f kg "
                    "(--mass)", spec.kinematics, spec.mass, model_mass, 100 * abs(spec.mass - model_mass) / model_mass, spec.mass)
    up = model_up(kmodel)
    vertical = [np.asarray(load.force, dtype=float) @ up for load in trial.external_loads
                if load.force_expressed_in == "ground" and len(load.force)]
    weight = spec.mass * STANDARD_GRAVITY
    if vertical and all(len(v) == len(vertical[0]) for v in vertical):
        peak = float(np.max(np.sum(vertical, axis=0))) / weight
        if 0 < peak < GRF_PEAK_BW[0] or peak > GRF_PEAK_BW[1]:
            log.warning("%s: the vertical ground reaction peaks at %.2f body weights of %.1f kg (walking: 1.0-1.3, running "
                        "2-3): is that the subject's mass (--mass, or the model's when none is given)?",
                        spec.external_loads, peak, spec.mass)
    _check_vertical_axis(spec, trial, weight, up)
    if vertical:
        rising, down = max(float(np.max(v)) for v in vertical), -min(float(np.min(v)) for v in vertical)
        if down > 0.5 * weight and down > 2.0 * max(rising, 0.0):
            raise UnloaderError(f"the vertical ground reaction is mostly downward (down to {-down:.0f} N, up to "
                                f"{rising if rising > 0 else 0.0:.0f} N): OpenSim wants the force of the ground on the foot, "
                                "up against gravity; the force plates' sign is flipped (the force on the plate)",
                                file=spec.external_loads)


def model_up(kmodel) -> np.ndarray:
    """Up in ground (unit): against the model's gravity (OpenSim's models: +Y)."""
    gravity = np.asarray(getattr(getattr(getattr(kmodel, "model", None), "gravity", None), "linear", (0.0, -9.80665, 0.0)),
                         dtype=float)
    norm = float(np.linalg.norm(gravity))
    return -gravity / norm if norm > 0 else np.array([0.0, 1.0, 0.0])


def _check_vertical_axis(spec: TrialSpec, trial, weight: float, up: np.ndarray) -> None:
    """Refuse ground reactions that lie mostly level, across the model's gravity (``up``; OpenSim's
    models: Y): a Z-up lab's GRF not rotated to a Y-up model gives knee loads of 10+ BW. Judged on the
    samples where the summed ground-expressed reaction exceeds half the body weight (stance): there a
    floor's reaction is mostly vertical in any gait."""
    forces = [np.asarray(load.force, dtype=float) for load in trial.external_loads
              if load.force_expressed_in == "ground" and len(load.force)]
    if not forces or any(f.shape != forces[0].shape for f in forces):
        return
    total = np.sum(forces, axis=0)
    loaded = np.linalg.norm(total, axis=1) > 0.5 * weight
    if loaded.sum() < 3:
        return
    along_up = float(np.mean(np.abs(total[loaded] @ up)))
    mean = np.mean(np.abs(total[loaded]), axis=0)
    axis = int(np.argmax(mean))
    if along_up < 0.5 * float(mean[axis]):
        raise UnloaderError(f"the ground reaction lies mostly along ground {'XYZ'[axis]} (mean {mean[axis]:.0f} N in stance "
                            f"against {along_up:.0f} N against gravity, ground {_axis_words(up)}): rotate the lab's GRF "
                            "(and its points and torques) to the model's ground", file=spec.external_loads)


def _axis_words(up: np.ndarray) -> str:
    k = int(np.argmax(np.abs(up)))
    return f"{'+' if up[k] > 0 else '-'}{'XYZ'[k]} up" if abs(up[k]) > 0.999 else "up " + np.array2string(up, precision=2)


def check_knee_coordinates(spec: TrialSpec, kmodel, trial) -> None:
    """The braced knee's flexion must come from the trial, not from a default (OpenSim's ID would default it)."""
    knee = kmodel.knee.flexion_coordinate
    if knee not in trial.coordinate_names:
        raise UnloaderError(f"the kinematics have no column {knee!r}, the braced knee's flexion", file=spec.kinematics)
    missing = [name for name in kmodel.coordinate_names if name not in trial.coordinate_names]
    if missing:
        log.warning("%s: coordinates not in the kinematics, held at the model's defaults: %s", spec.kinematics, ", ".join(missing))


FOOT_REACH_M = 0.35  # median horizontal COP-to-body distance, m, beyond which a force is not that foot's


NO_FOOT_NEAR_M = 1.0  # m: no loaded body of the trial this near the force: not one frame, or not metres


FOOT_CHECK_FRAMES = 200  # frames of the analysed window the check looks at, at most


def centre_of_pressure(force: np.ndarray, point: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """(N, 2) m: where the line of action of each ground reaction pierces the floor's plane at the
    point's height, in ground X and Z (OpenSim is Y-up: the floor is X-Z).

    The force ``F`` applied at ``p`` with the torque ``T`` is the wrench (F, p × F + T) about the
    origin; on the plane y = p_y only a vertical free moment is left, so the centre of pressure is
    c_x = (M_z + p_y F_x)/F_y, c_z = (p_y F_z − M_x)/F_y. It is ``p`` itself when ``T`` is vertical
    (a file with the true centre of pressure and the free moment); it is the true one also when the
    file gives the plate's origin and the whole moment about it.

    Example
    -------
    >>> F, p = np.array([[10.0, 700.0, 5.0]]), np.array([[0.3, 0.0, 0.1]])
    >>> centre_of_pressure(F, p, np.array([[0.0, 2.0, 0.0]])).round(12).tolist()  # free moment only
    [[0.3, 0.1]]
    >>> T = np.cross(p, F)  # the same force given at the origin with its moment
    >>> centre_of_pressure(F, np.zeros((1, 3)), T).round(12).tolist()
    [[0.3, 0.1]]
    """
    moment = np.cross(point, force) + torque
    fy = force[:, 1]
    return np.column_stack([(moment[:, 2] + point[:, 1] * force[:, 0]) / fy,
                            (point[:, 1] * force[:, 2] - moment[:, 0]) / fy])


def _loads_in_ground(load, t: np.ndarray, poses: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(force, point, torque) of an external load at the times ``t``, in ground: a force or point the
    file expresses in a body taken to ground with that body's poses ``poses[body] = (R (N, 3, 3), o (N, 3))``."""
    at = lambda x: np.column_stack([np.interp(t, load.time, np.asarray(x, dtype=float)[:, j]) for j in range(3)])  # noqa: E731
    from pipeline.dynamics import expressed_in_ground

    return expressed_in_ground(load, at(load.force), at(load.point), at(load.torque), poses.__getitem__)


def check_loads_on_their_feet(spec: TrialSpec, kmodel, trial, dynamics) -> None:
    """Warn when an ExternalForce's centre of pressure lies far from the body it is applied to while
    it carries load (median horizontal distance over the frames above 50 N > :data:`FOOT_REACH_M`):
    a force plate assigned to the other foot (a copy-paste slip in the ExternalLoads file) runs, but
    loads the wrong leg. When no loaded body of the trial is within :data:`NO_FOOT_NEAR_M` of it, the
    point columns are not in metres (a CoP in millimetres), the GRF is in another frame than the
    kinematics, or a point the file expresses in a body is not in that body's frame: the trial is
    refused. Loads expressed in a body are taken to ground first. For models whose ground is Y-up."""
    if abs(model_up(kmodel)[1]) < 0.999:
        return  # the centre of pressure below is on a level X-Z floor
    loads = [load for load in trial.external_loads if load.body in kmodel.body_names
             and {load.force_expressed_in, load.point_expressed_in} <= {"ground", *kmodel.body_names}]
    if not loads:
        return
    t = np.asarray(dynamics.time, dtype=float)
    every = max(1, t.size // FOOT_CHECK_FRAMES)  # a median needs no more: the body poses of a long trial stay cheap
    t, q = t[::every], np.asarray(dynamics.q)[::every]
    names = list(dict.fromkeys([load.body for load in loads] + [b for load in loads for b in
                                (load.force_expressed_in, load.point_expressed_in) if b != "ground"]))
    from pipeline.control.plant import scratch_data
    from pipeline.model.kinematics import body_poses

    origins, rotations, _ = body_poses(kmodel, q, names, data=scratch_data(kmodel))
    poses = {name: (rotations[:, k], origins[:, k]) for k, name in enumerate(names)}
    feet = list(dict.fromkeys(load.body for load in loads))
    for load in loads:
        _check_body_point(spec, load, t)
        force, point, torque = _loads_in_ground(load, t, poses)
        loaded = np.linalg.norm(force, axis=1) > 50.0
        vertical = loaded & (np.abs(force[:, 1]) > 0.5 * np.linalg.norm(force, axis=1))  # a floor's reaction
        if vertical.sum() < 3:
            continue
        cop = centre_of_pressure(force[vertical], point[vertical], torque[vertical])
        reach = {body: float(np.median(np.linalg.norm(cop - poses[body][1][vertical][:, [0, 2]], axis=1))) for body in feet}
        nearest = min(reach.values())
        if nearest > NO_FOOT_NEAR_M:
            size = float(np.median(np.abs(point[vertical][:, [0, 2]])))
            why = ("its point columns look like millimetres: OpenSim reads metres" if size > 20.0
                   else "the GRF and the kinematics are not in one frame, or a point is not in the frame the file says")
            raise UnloaderError(f"ExternalForce {load.name!r} acts {reach[load.body]:.3g} m (median, while loaded) from "
                                f"{load.body}, the body it is applied to, and no loaded body is within {NO_FOOT_NEAR_M:g} m "
                                f"of it: {why}", file=spec.external_loads)
        if reach[load.body] > FOOT_REACH_M:
            log.warning("%s: ExternalForce %r acts %.2f m (median, while loaded) from %s, the body it is applied to: is it "
                        "the other foot's force plate?", spec.external_loads, load.name, reach[load.body], load.body)


def _check_body_point(spec: TrialSpec, load, t: np.ndarray) -> None:
    """Refuse a point the ExternalLoads file expresses in a body that lies farther from that body's
    origin than :data:`FOOT_REACH_M` while loaded (median): no foot is that long; such columns are
    typically the ground's centre of pressure with ``point_expressed_in_body`` mistyped."""
    if load.point_expressed_in == "ground":
        return
    force = np.linalg.norm(np.asarray(load.force, dtype=float), axis=1)
    loaded = np.interp(t, load.time, force) > 50.0
    if loaded.sum() < 3:
        return
    point = np.column_stack([np.interp(t[loaded], load.time, np.asarray(load.point, dtype=float)[:, j]) for j in range(3)])
    distance = float(np.median(np.linalg.norm(point, axis=1)))
    if distance > FOOT_REACH_M:
        raise UnloaderError(f"ExternalForce {load.name!r}: its point, which the file expresses in {load.point_expressed_in} "
                            f"(point_expressed_in_body), lies {distance:.2f} m from that body's origin (median, while "
                            f"loaded): no foot is that long; if the columns are ground coordinates, write "
                            f"point_expressed_in_body = ground", file=spec.external_loads)


ID_DISAGREEMENT = 0.10  # RMS difference / peak of the braced knee's flexion moment that earns a warning


def check_against_your_inverse_dynamics(spec: TrialSpec, kmodel, trial, dynamics) -> dict:
    """Compare the user's own ID file (``--inverse-dynamics``) with the run's RNEA; log the outcome.

    A warning when the file shares no column or frame with the run, or when the braced knee's
    flexion moment differs by more than :data:`ID_DISAGREEMENT` of its peak (another filter,
    model or GRF application). Returns the provenance entry: the compared columns (none when
    not compared) with their RMS differences (N·m or N) and relative differences; {} without a file.
    """
    from pipeline.id_agreement import id_agreement

    if trial.inverse_dynamics is None:
        return {}
    source = spec.inverse_dynamics or "the inverse-dynamics file"
    agreement = id_agreement(trial.inverse_dynamics, dynamics.time, dynamics.force_names, dynamics.generalized_forces)
    if agreement is None:
        log.warning("%s: not compared with the run's inverse dynamics: no column named like the model's "
                    "(%s, ...) over the analysed %.3f-%.3f s", source, dynamics.force_names[0],
                    dynamics.time[0], dynamics.time[-1])
        return {"columns": []}
    worst = int(np.argmax(agreement.relative))
    knee = f"{kmodel.knee.flexion_coordinate}_moment"
    line = (f"{source} against the run's inverse dynamics ({len(agreement.columns)} columns, "
            f"{agreement.start_time:.3f}-{agreement.end_time:.3f} s): ")
    knee_diff = agreement.of(knee)
    if knee_diff is not None:
        line += f"{knee} RMS difference {knee_diff[0]:.2f} N·m ({100 * knee_diff[1]:.1f} % of its peak); "
    line += (f"the largest: {agreement.columns[worst]} {agreement.rms_difference[worst]:.2f} "
             f"({100 * agreement.relative[worst]:.1f} %)")
    if knee_diff is not None and knee_diff[1] > ID_DISAGREEMENT:
        log.warning("%s — check the filter ([dynamics] filter), the model and where the GRF is applied", line)
    else:
        log.info("%s", line)
    return {"columns": agreement.columns, "rms_difference": agreement.rms_difference.tolist(),
            "relative": agreement.relative.tolist()}


def check_wild_angles(spec: TrialSpec, config: RunConfig, kmodel, trial) -> None:
    """A rotational coordinate the model moves by (not a coupler's dependent, which the model
    recomputes) beyond ``[gait] max_abs_angle_rad`` is refused: one column written in degrees in a
    radians file turns that joint by tens of radians and every load after it is wrong. (Ingest
    only warns when a few columns are wild: they may be such dependents, e.g. a patella angle.)"""
    from pipeline.knee_compression import coupler_constraints

    dependent = {c.dependent for c in coupler_constraints(spec.model)}
    rotational = dict(zip(kmodel.coordinate_names, kmodel.rotational.tolist()))
    limit = config.gait.max_abs_angle_rad
    for j, name in enumerate(trial.coordinate_names):
        if rotational.get(name) and name not in dependent:
            peak = float(np.max(np.abs(trial.coordinates[:, j]), initial=0.0))
            if peak > limit:
                raise UnloaderError(
                    f"{name!r} reaches {peak:.4g} rad, more than {limit:.4g}: this column looks like degrees in a "
                    f"file read as radians; convert it (or the whole file, with inDegrees=yes)", file=spec.kinematics)


def check_cycle_coverage(spec: TrialSpec, config: RunConfig, trial, time) -> float:
    """Percent of the braced foot's gait cycle the loads cover; too little is an error, little a warning."""
    covered = cycle_coverage_pct(trial, time)
    if covered < config.unloading.min_cycle_coverage_pct:
        raise UnloaderError(
            f"the trial covers only {covered:.0f} % of the {spec.side} gait cycle "
            f"({trial.events.cycle_start:.3f}-{trial.events.cycle_end:.3f} s); at least "
            f"{config.unloading.min_cycle_coverage_pct:g} % is needed (unloading.min_cycle_coverage_pct)",
            file=spec.kinematics,
        )
    if covered < 75.0:  # below about the stance phase plus early swing
        log.warning("%s: the loads cover %.1f %% of the gait cycle; the rest of the cycle the brace tracks is uncorrected", spec.kinematics, covered)
    return covered


def cycle_coverage_pct(trial, time) -> float:
    """Percent of the braced foot's gait cycle that ``time`` (s) covers (0 for fewer than two frames)."""
    from pipeline.ingest import cycle_coverage

    if len(time) < 2:
        return 0.0
    start, end = cycle_coverage(np.asarray(time), trial.events)
    return float(end - start)


def stance_peaks_not_covered(events, analysed: tuple[float, float], record_time, vertical_grf) -> str:
    """Which peak of the braced stance a record (a JointReaction file's times, s) does not span, in
    words; "" when it spans both. The peaks are the braced foot's vertical GRF's in the first and
    second half of its stance (heel strike to toe off; :func:`pipeline.load_shift.stance_peaks`, the
    unloading stage's rule), inside the ``analysed`` time (s): a file
    ending before one (or starting after it) would leave that peak's load to the estimate. Rows
    missing inside the span (failed optimisation frames) are bridged by the contact stage, matched
    to the file at both edges.

    >>> from pipeline.trial import GaitEvents
    >>> ev = GaitEvents("l", np.array([2.406, 3.554]), np.array([3.13]), 20.0, 2.406, 3.554, "stride")
    >>> t = np.linspace(2.3, 3.3, 1001); grf = (t, 800 * np.exp(-((t - 2.55) / 0.05) ** 2) + 700 * np.exp(-((t - 2.95) / 0.05) ** 2))
    >>> stance_peaks_not_covered(ev, (2.0, 4.0), np.arange(2.70, 3.90, 0.01), grf)
    'the first peak of stance (2.550 s)'
    >>> stance_peaks_not_covered(ev, (2.0, 4.0), np.arange(2.43, 3.0, 0.01), grf)  # ends before the toe off, after the peaks
    ''
    """
    from pipeline.gait_events import stance_window
    from pipeline.load_shift import stance_peaks

    if events is None or vertical_grf is None or not np.isfinite(events.cycle_start) or len(record_time) < 2:
        return ""
    start, end = stance_window(events)
    start, end = max(start, analysed[0]), min(end, analysed[1])
    if end <= start:
        return ""
    t, force = (np.asarray(x, dtype=float) for x in vertical_grf)
    inside = (t >= start - 1e-9) & (t <= end + 1e-9)
    first, last = float(np.min(record_time)), float(np.max(record_time))
    missed = []
    for name, k in zip(("first", "second"), stance_peaks(t[inside], force[inside], (start, end))):
        peak = float(t[inside][k]) if k >= 0 else None
        if peak is not None and not first <= peak <= last:
            missed.append(f"the {name} peak of stance ({peak:.3f} s)")
    return " and ".join(missed)


def check_joint_reaction_clock(spec: TrialSpec, trial) -> None:
    """Warn when the JointReaction file's clock looks re-zeroed: it starts at 0 s and lasts as long as
    the kinematics (within 5 %), which start 0.2 s or more later (an export that reset the time)."""
    table = getattr(trial, "joint_reaction", None)
    if table is None or len(table.time) < 2 or len(trial.time) < 2:
        return
    jr0, jr1, ik0, ik1 = float(table.time[0]), float(table.time[-1]), float(trial.time[0]), float(trial.time[-1])
    if abs(jr0) < 1e-6 and ik0 >= 0.2 and abs((jr1 - jr0) - (ik1 - ik0)) <= 0.05 * (ik1 - ik0):
        log.warning("%s: the JointReaction file starts at 0 s and lasts %.3f s, as the kinematics do, which start at "
                    "%.3f s: re-zeroed? Its times must be the kinematics' (add %.3f s)",
                    getattr(table, "path", None) or spec.joint_reaction, jr1 - jr0, ik0, ik0)


def analysed_time(trial, config: RunConfig) -> np.ndarray:
    """The kinematics' time stamps inside the configured analysis window (the dynamics stage's)."""
    t = np.asarray(trial.time)
    start, end = config.dynamics.start_time, config.dynamics.end_time
    if trial.window is not None:  # ingest's analysed window: within the kinematics and the GRF
        start, end = max(start, trial.window[0]), min(end, trial.window[1])
    inside = (t >= start - 1e-9) & (t <= end + 1e-9)
    return t[inside] if inside.any() else t
