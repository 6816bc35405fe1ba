"""One trial through every stage: the composition that ``unloader run`` and the batch share.

This module only composes stages (ingest → model → dynamics → contact → unloading →
control → results); it computes no physics itself.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import logging
import threading
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from pipeline.units import STANDARD_GRAVITY
from pipeline import __version__
from pipeline.config import RunConfig, config_to_toml
from pipeline.errors import UnloaderError
from pipeline.model.checked import load_checked_model
from pipeline.results import is_complete, sha256

log = logging.getLogger(__name__)

STAGES = ("ingest", "dynamics", "contact", "unloading", "control", "control_sweep", "brace_unloading", "gait_cycle", "summary")


@dataclasses.dataclass
class TrialSpec:
    """Everything needed to run one trial: files, subject data, per-subject overrides.

    Paths are absolute; ``model`` is a shipped model name, a URDF or an ``.osim`` path.
    ``oa_fraction`` (P_OA, 0–1) overrides the contact configuration for this subject.
    """

    subject: str
    trial: str
    kinematics: Path
    external_loads: Path
    mass: float | None  # kg (None: not given; the model's total mass, :func:`with_subject_mass`)
    height: float | None  # m (None: not given; nothing is computed from it)
    model: str = "subject01"
    side: str = "r"  # the braced knee
    inverse_dynamics: Path | None = None
    joint_reaction: Path | None = None
    muscle_forces: Path | None = None
    oa_fraction: float | None = None

    def __post_init__(self) -> None:
        _check_subject(self)

    def input_files(self) -> dict[str, Path]:
        roles = ("kinematics", "external_loads", "inverse_dynamics", "joint_reaction", "muscle_forces")
        files = {role: Path(getattr(self, role)) for role in roles if getattr(self, role) is not None}
        if files["external_loads"].is_file():  # the GRF data the ExternalLoads file names
            from pipeline.opensim.external_loads import external_loads_datafile

            grf = external_loads_datafile(files["external_loads"])
            if grf is not None and grf.is_file():
                files["grf"] = grf
        if self.model.endswith((".osim", ".urdf")):
            files["model"] = Path(self.model)
        return files


MASS_RANGE_KG = (1.0, 700.0)  # an infant to the heaviest person recorded; 1e308 kg would make BW infinite
HEIGHT_RANGE_M = (0.3, 3.0)  # the shortest and tallest people recorded lie inside


def mass_of_model(model: str, side: str = "r") -> float:
    """The subject's mass (kg) when none is given: the total mass of the model's bodies (an OpenSim
    scaled model carries the subject's), said in a warning since every BW figure divides by it."""
    from pipeline.inverse_dynamics_tool import model_mass

    mass = model_mass(load_checked_model(model, geometry=False, side=side))
    low, high = MASS_RANGE_KG
    if not low <= mass <= high:
        raise UnloaderError(f"no subject mass given, and the model's total mass {mass:g} kg is outside {low:g}-{high:g} kg: "
                            f"give the subject's mass (--mass, or a manifest's mass)", file=model)
    log.warning("%s", model_mass_note(mass, model))
    return mass


def model_mass_note(mass: float, model: str) -> str:
    """The warning (and report-page line) of a body weight taken from the model's mass."""
    return f"no subject mass given: the body-weight figures use the model's total mass, {mass:.2f} kg ({model})"


def with_subject_mass(spec: TrialSpec) -> TrialSpec:
    """``spec`` itself when it gives the subject's mass, else with the model's total mass."""
    return spec if spec.mass is not None else dataclasses.replace(spec, mass=mass_of_model(spec.model, spec.side))


def _check_subject(spec: TrialSpec) -> None:
    """Subject values a body weight and a scaled model can be made from, and a braced side r or l."""
    for label, value, (low, high), unit in (("mass", spec.mass, MASS_RANGE_KG, "kg"), ("height", spec.height, HEIGHT_RANGE_M, "m")):
        if value is None:  # not given: the height is used by nothing, the mass is the model's
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise UnloaderError(f"subject {label} must be a number, not {value!r}")
        if not low <= float(value) <= high:
            raise UnloaderError(f"subject {label} {float(value):g} {unit} is outside {low:g}-{high:g} {unit}")
    for label in ("subject", "trial", "model"):
        text = getattr(spec, label)
        if not isinstance(text, str) or any(ord(c) < 32 or ord(c) == 127 for c in text):
            raise UnloaderError(f"the {label} name {text!r} must be text without control characters (NUL, newline, ...)")
    if spec.side not in ("r", "l"):
        raise UnloaderError(f"side must be 'r' or 'l' (the braced knee), not {spec.side!r}")
    if spec.oa_fraction is not None and not (
        isinstance(spec.oa_fraction, (int, float, np.floating)) and 0.0 <= float(spec.oa_fraction) <= 1.0
    ):
        raise UnloaderError(f"oa_fraction (P_OA) must be a number in 0-1, not {spec.oa_fraction!r}")


@dataclasses.dataclass
class TrialSummary:
    """One row of the cohort summary (forces in N and body weights, angles in degrees)."""

    subject: str
    trial: str
    status: str  # "done", "skipped" or "failed"
    error: str = ""  # why a trial failed (empty for a done one)
    note: str = ""  # what a done trial's reader must know: no correction meets both limits
    result_file: str = ""
    mass_kg: float = float("nan")
    peak_mcf_n: float = float("nan")
    peak_lcf_n: float = float("nan")
    peak_mcf_after_n: float = float("nan")
    peak_lcf_after_n: float = float("nan")
    peak_mcf_bw: float = float("nan")
    peak_lcf_bw: float = float("nan")
    peak_mcf_after_bw: float = float("nan")
    peak_lcf_after_bw: float = float("nan")
    correction_deg: float = float("nan")
    required_torque_nm: float = float("nan")
    elapsed_s: float = float("nan")
    gait_cycle_source: str = ""  # how the gait cycle was found (pipeline.gait_events.CYCLE_SOURCES)
    cycle_start_s: float = float("nan")  # the braced foot's gait cycle: its heel strike, s (trial clock)
    cycle_end_s: float = float("nan")  # ... and the next heel strike (measured or estimated), s
    peak_tissue_moment_nm: float = float("nan")  # frontal moment the collateral soft tissue carries at lift-off, in stance
    lift_off_fraction: float = float("nan")  # stance frames (braced foot loaded) with one condyle lifted off
    lateral_lift_off_fraction: float = float("nan")  # stance frames with the lateral condyle lifted off
    medial_lift_off_fraction: float = float("nan")  # stance frames with the medial condyle lifted off
    axial_source: str = ""  # where F_axial came from: "joint_reaction" (the trial's file) or "estimate" (IK + GRF)
    peak_total_bw: float = float("nan")  # unbraced peak compressive force F_axial
    peak_estimate_bw: float = float("nan")  # the IK + GRF estimate's peak, also when F_axial is a JointReaction's
    # unbraced first and second peak of stance (BW) and where each falls (% of the gait cycle), per
    # compartment and total (pipeline.cycle_peaks; NaN where the cycle's curves have no such half)
    mcf_peak1_bw: float = float("nan")
    mcf_peak1_pct: float = float("nan")
    mcf_peak2_bw: float = float("nan")
    mcf_peak2_pct: float = float("nan")
    lcf_peak1_bw: float = float("nan")
    lcf_peak1_pct: float = float("nan")
    lcf_peak2_bw: float = float("nan")
    lcf_peak2_pct: float = float("nan")
    total_peak1_bw: float = float("nan")
    total_peak1_pct: float = float("nan")
    total_peak2_bw: float = float("nan")
    total_peak2_pct: float = float("nan")

    @classmethod
    def failure(cls, spec: TrialSpec, message: str) -> "TrialSummary":
        return cls(subject=spec.subject, trial=spec.trial, status="failed", error=message,
                   mass_kg=spec.mass if spec.mass is not None else float("nan"))

    @classmethod
    def from_results(cls, spec: TrialSpec, path: Path) -> "TrialSummary":
        """The summary stored in an existing results file (for resumed batches)."""
        with h5py.File(path, "r") as h5:
            stored = dict(h5["summary"].attrs) if "summary" in h5 else {}
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in stored.items() if k in known}
        values.update(subject=spec.subject, trial=spec.trial, status="done", result_file=str(path))
        return cls(**values)


def result_path(out_dir: Path, spec: TrialSpec) -> Path:
    """Where a trial's results file goes: ``OUT/<subject>/<trial>.h5`` (names made plain file names)."""
    from pipeline.files import safe_component

    subject, trial = safe_component(spec.subject, "subject name"), safe_component(spec.trial, "trial name")
    return Path(out_dir) / subject / f"{trial}.h5"


def check_inputs_readable(spec: TrialSpec, config: RunConfig) -> None:
    """Every input file of the trial is a regular file within the size limit, checked before
    any parser opens it (a FIFO would block, /dev/zero never end)."""
    from pipeline.errors import check_input_file

    for role, path in run_input_files(spec, config).items():
        check_input_file(path, f"the trial's {role.replace('_', ' ')} file")


def config_for(spec: TrialSpec, config: RunConfig) -> RunConfig:
    """The configuration with the trial's own settings applied: its braced side, its subject's OA grade."""
    if "gait" in config.sections and config.gait.side != spec.side:
        config = config.replace("gait", side=spec.side)
    if spec.oa_fraction is not None and "contact" in config.sections:
        config = config.replace("contact", oa_fraction=float(spec.oa_fraction))
    return config


@functools.cache
def code_digest() -> str:
    """A hash of the pipeline's own source (every ``pipeline/**/*.py``): results made by other code
    (an update, a local change at the same version number) are not taken as done."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        relative = path.relative_to(root)
        if relative.parts[0] == "_data":  # an installed package's data (its scripts are not the pipeline)
            continue
        digest.update(relative.as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def input_key(spec: TrialSpec, config: RunConfig) -> str:
    """A hash of everything a trial's results depend on: input bytes, config, version, the code."""
    description = {
        "version": __version__,
        "code": code_digest(),
        "config": config_to_toml(config_for(spec, config), documented=False),
        "spec": {k: str(v) for k, v in dataclasses.asdict(spec).items()},
        "inputs": {role: sha256(path) for role, path in run_input_files(spec, config).items()},
    }
    return hashlib.sha256(json.dumps(description, sort_keys=True).encode()).hexdigest()


def run_input_files(spec: TrialSpec, config: RunConfig) -> dict[str, Path]:
    """Every file a trial's results depend on: its own, the model's, and files the config names."""
    files = spec.input_files()
    if spec.model.endswith(".urdf"):
        from pipeline.model.loader import sidecar_path

        sidecar = sidecar_path(Path(spec.model))
        if sidecar.is_file():
            files["model_sidecar"] = sidecar
    disturbance = config_for(spec, config).control.disturbance_file if "control" in config.sections else ""
    if disturbance:
        files["disturbance"] = Path(disturbance)
    return files


def stored_input_key(path: Path) -> str | None:
    """The input key a complete results file was made with, or None (absent, partial)."""
    if not is_complete(path, STAGES):
        return None
    with h5py.File(path, "r") as h5:
        key = h5["provenance"].attrs.get("input_key")
    return None if key is None else str(key)


def shipped_spec(name: str) -> TrialSpec:
    """The :class:`TrialSpec` of a shipped trial (``pipeline.datasets``), e.g. ``subject01_walk1``.

    Run from IK + GRF, as most labs have them: a shipped OpenSim static-optimisation
    JointReaction (subject01, Gait2392) is a reference the estimate is validated against
    (``tests/contact/test_evidence.py``), not an input — give it with ``--joint-reaction`` to
    run from it.
    """
    from pipeline.datasets import trial_files

    files = trial_files(name)
    subject = Path(files.model).stem  # a shipped model's name, or the trial's .osim file name
    return TrialSpec(
        subject=subject,
        trial=name,
        kinematics=files.kinematics,
        external_loads=files.external_loads,
        mass=files.subject_mass,
        height=files.subject_height,
        model=files.model,
        side=files.side,
        inverse_dynamics=files.inverse_dynamics,
        joint_reaction=None,
        muscle_forces=files.muscle_forces,
    )


@dataclasses.dataclass
class TrialOutputs:
    """Every stage's output for one trial, as written to its results file."""

    stages: dict[str, Any]  # stage name -> output dataclass
    provenance: dict[str, Any]  # extra provenance attributes (filter, sources, window, model)
    id_column_order: list[str]  # the model's coordinates in the order OpenSim's ID tool writes them
    control_inputs: dict[str, Any]  # one gait cycle: time, theta_des, inertia, omega_eta, omega_zeta[, disturbance]
    model: Any = None  # the loaded KneeBraceModel (reused by the report page's playback)


def _load_trial(spec: TrialSpec, config: RunConfig, kmodel):
    """Ingest: the spec's files, validated against the model's coordinates."""
    from pipeline.ingest import load_trial
    from pipeline.model.sides import body_sides

    return load_trial(
        spec.kinematics,
        spec.external_loads,
        mass=spec.mass,
        height=spec.height,
        name=spec.trial,
        inverse_dynamics=spec.inverse_dynamics,
        joint_reaction=spec.joint_reaction,
        muscle_forces=spec.muscle_forces,
        model_coordinates=dict(zip(kmodel.coordinate_names, kmodel.rotational.tolist())),
        gait=config.gait,  # config_for set its side to the spec's
        window=(config.dynamics.start_time, config.dynamics.end_time),  # the GRF must cover only this
        body_sides=body_sides(kmodel),
    )


def _contact(spec: TrialSpec, config: RunConfig, kmodel, trial, dynamics):
    """Contact: the knee's axial force and frontal moment, the arms, the compartment loads."""
    from pipeline.contact import contact_stage, knee_loads_from_trial
    from pipeline.contact_arms import arms_for_run
    from pipeline.joint_reaction_frames import knee_reaction_in_tibia
    from pipeline.knee_compression import (coupler_constraints, leg_coordinate_senses, leg_moment_columns,
                                           with_consistent_couplers)

    # the estimate's hip and ankle moments with coupled coordinates (the patella) as constrained
    loads_dynamics, _ = with_consistent_couplers(dynamics, kmodel, coupler_constraints(spec.model))
    senses = columns = None
    if config.contact.estimate == "muscle_groups":  # the hip and ankle coordinates of the model's tree, their sense
        columns = leg_moment_columns(loads_dynamics, spec.side, kmodel, spec.model)
        senses = leg_coordinate_senses(kmodel, spec.side, columns)
    if getattr(trial, "joint_reaction", None) is not None:  # OpenSim's other layouts (ground, the femur) → the tibia's
        trial = dataclasses.replace(trial, joint_reaction=knee_reaction_in_tibia(trial.joint_reaction, kmodel, dynamics, spec.side))
    loads = knee_loads_from_trial(
        trial,
        side=spec.side,
        cfg=_contact_config_for_jointreaction_coverage(spec, config, kmodel, trial, dynamics),
        dynamics=loads_dynamics,
        joint_name=getattr(kmodel.knee, "joint_name", f"knee_{spec.side}"),
        tibia_body=kmodel.knee.tibia_body,
        leg_senses=senses,
        leg_columns=columns,
        axial_axis=np.asarray(kmodel.knee.axial, dtype=float),
    )
    arms = arms_for_run(kmodel, dynamics, loads, config.contact)
    return contact_stage(loads.time, loads.F_axial, loads.M_add, config.contact, M_muscle=loads.M_muscle,
                         F_estimate=loads.F_estimate, **arms)


def _contact_config_for_jointreaction_coverage(spec: TrialSpec, config: RunConfig, kmodel, trial, dynamics):
    """The contact configuration, with ``axial_source = 'estimate'`` when the trial's JointReaction
    file (with the braced knee's columns) covers less of the braced gait cycle, inside the analysed
    window, than ``unloading.min_cycle_coverage_pct``: the contact stage runs on the file's frames
    only, so a file of one stance would leave the correction and the torque to part of the cycle.
    ``axial_source = 'joint_reaction'`` refuses such a file instead."""
    from pipeline.contact import knee_reaction_columns

    table, cfg = getattr(trial, "joint_reaction", None), config.contact
    if table is None or cfg.axial_source == "estimate" or len(table.time) < 2:
        return cfg
    _, _, prefix = knee_reaction_columns(spec.side, getattr(kmodel.knee, "joint_name", None), kmodel.knee.tibia_body)
    if prefix + "fy" not in table.columns:
        return cfg  # not this knee's file: the contact stage sets it aside with its own warning
    t = np.asarray(dynamics.time, dtype=float)
    spanned = t[(t >= table.time[0] - 1e-9) & (t <= table.time[-1] + 1e-9)]
    covered = _cycle_coverage_pct(trial, spanned)
    needed = config.unloading.min_cycle_coverage_pct
    if covered >= needed:
        return cfg
    where = (f"the JointReaction file covers {table.time[0]:.3f}-{table.time[-1]:.3f} s, {covered:.0f} % of the "
             f"{spec.side} gait cycle ({trial.events.cycle_start:.3f}-{trial.events.cycle_end:.3f} s); {needed:g} % is needed")
    path = getattr(table, "path", None) or spec.joint_reaction
    if cfg.axial_source == "joint_reaction":
        raise UnloaderError(f"{where} (unloading.min_cycle_coverage_pct)", file=path)
    log.warning("%s: %s: F_axial from the muscle-group estimate (IK + GRF) instead", path, where)
    return dataclasses.replace(cfg, axial_source="estimate")


def _control_inputs(spec: TrialSpec, config: RunConfig, kmodel, trial, dynamics, unloading, contact) -> dict[str, Any]:
    """One gait cycle for the controller: θ_des of the tracked correction and of each case, the
    inertia, ω_η and ω_ζ, the knee (contact state and law), the hinge stop, and d(t) if given."""
    from pipeline.control.disturbance import disturbance_from_sto
    from pipeline.control.knee import knee_cycle
    from pipeline.control.plant import femur_angular_velocity, gyroscopic_rates, inertia_from_knee_model
    from pipeline.unloading import desired_cycles, on_cycle

    neutral = neutral_adduction(kmodel, spec.side)
    cycle_time, theta_des, theta_s, cases = desired_cycles(unloading, trial, trial.events, ("case1", "case2", "case3"),
                                                           side=spec.side, neutral=neutral,
                                                           coordinate=adduction_coordinate(kmodel, spec.side))
    hard_stop = config.brace.hard_stop if "brace" in config.sections else None
    theta_des = _held_inside_hinge_stops(spec, config, cycle_time, theta_des, hard_stop)
    cases[(unloading.chosen or unloading.medial_minimum).name] = theta_des  # "chosen" or "medial_minimum"
    q, v, _ = kmodel.configuration(dynamics.q, dynamics.qd)
    omega_eta, omega_zeta = gyroscopic_rates(femur_angular_velocity(kmodel, q, v), kmodel.knee.side)
    taper = config.unloading.desired_taper_s
    control = config.control
    inputs = {
        "time": cycle_time,
        "theta_des": theta_des,
        "inertia": inertia_from_knee_model(kmodel) if control.inertia_source == "model" else None,
        "omega_eta": on_cycle(cycle_time, dynamics.time, omega_eta, taper),
        "omega_zeta": on_cycle(cycle_time, dynamics.time, omega_zeta, taper),
        "knee": knee_cycle(contact, cycle_time, theta_des + theta_s, taper_s=taper, total_load=config.unloading.total_load,
                           ligament_stiffness=np.degrees(control.ligament_stiffness_nm_per_deg)),
        "hard_stop": hard_stop,
        "cases": cases,
    }
    if control.disturbance_file:
        inputs["disturbance"] = disturbance_from_sto(control.disturbance_file, float(cycle_time[0]))
    return inputs


def _held_inside_hinge_stops(spec: TrialSpec, config: RunConfig, cycle_time, theta_des, hard_stop):
    """The tracked θ_des, held inside the brace's hinge stops where it reaches them (with a warning
    saying where and how far); the paper's cases are left as they are (the sweep reports a case
    past the stops as not reachable)."""
    from pipeline.control.config import hinge_stop
    from pipeline.control_cycle import within_hinge_stops

    stop = hinge_stop(config.control, hard_stop)
    held, changed = within_hinge_stops(theta_des, float(cycle_time[1] - cycle_time[0]), stop,
                                       config.unloading.desired_cutoff_hz)
    if changed.any():
        worst = int(np.argmax(np.abs(theta_des)))
        phase = 100.0 * (cycle_time[worst] - cycle_time[0]) / (cycle_time[-1] - cycle_time[0])
        log.warning(
            "%s: the tracked θ_des reaches %.2f° at %.3f s (%.0f %% of the gait cycle), past the brace's hinge stops ±%.2f°: "
            "the brace is asked to hold inside them there (%.0f %% of the cycle changed; [control] hinge_stops = false "
            "removes the stops)", spec.kinematics,
            np.degrees(theta_des[worst]), cycle_time[worst], phase, np.degrees(stop), 100.0 * np.mean(changed))
    return held


MIN_GRF_RATE_HZ = 100.0  # a walking GRF sampled at this or more loses nothing (force plates record 100-2000 Hz)


def _check_sample_rates(spec: TrialSpec, trial) -> None:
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


def _check_cycle_clear_of_filter_edges(spec: TrialSpec, config: RunConfig, trial) -> None:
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


def _check_subject_and_loads(spec: TrialSpec, trial, kmodel) -> None:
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


def _unloading_text(bw: float) -> str:
    """Medial unloading (BW) in words: a negative value is more medial load, not unloading."""
    if round(bw, 2) < 0:
        return f"no medial unloading ({-bw:.2f} BW more medial load than unbraced)"
    return f"{_no_negative_zero(bw, 2):.2f} BW of medial unloading"


def _paper_torque_line(curve) -> str:
    """What the paper's saturation and half the required torque deliver. Below ~25 N·m the closed
    loop can leave more medial load than the unbraced knee (a saturated brace rings on the contact
    stiffness), which is said as such rather than as a negative unloading."""
    paper, half = curve.paper_t_max_medial_unloading_bw, curve.half_required_medial_unloading_bw
    line = (f"the paper's {curve.paper_t_max_nm:g} N·m delivers {_unloading_text(paper)} here "
            f"(half the required torque: {_unloading_text(half)})")
    if min(round(paper, 2), round(half, 2)) < 0:
        line += "; below ~25 N·m a saturated brace rings on the knee's contact stiffness"
    return line


def adduction_coordinate(kmodel, side: str) -> str:
    """The braced knee's frontal-plane coordinate, found by the model's structure (``knee_add_r``,
    a JAM-style ``tf_adduction_l``; subject01's added ``knee_adduction_r``, which no IK holds),
    else ``knee_add_<side>``."""
    knee = getattr(kmodel, "knee", None)
    return (knee.frontal_dof if knee is not None and knee.side == side else None) or f"knee_add_{side}"


def neutral_adduction(kmodel, side: str) -> float:
    """The model's default of :func:`adduction_coordinate` (rad), its neutral knee alignment; 0 without one."""
    name = adduction_coordinate(kmodel, side)
    names = list(kmodel.coordinate_names)
    return float(kmodel.defaults[names.index(name)]) if name in names and hasattr(kmodel, "defaults") else 0.0


def _check_knee_coordinates(spec: TrialSpec, kmodel, trial) -> None:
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


def _check_loads_on_their_feet(spec: TrialSpec, kmodel, trial, dynamics) -> None:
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


def _check_against_your_inverse_dynamics(spec: TrialSpec, kmodel, trial, dynamics) -> dict:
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


def _check_wild_angles(spec: TrialSpec, config: RunConfig, kmodel, trial) -> None:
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


def _check_cycle_coverage(spec: TrialSpec, config: RunConfig, trial, time) -> float:
    """Percent of the braced foot's gait cycle the loads cover; too little is an error, little a warning."""
    covered = _cycle_coverage_pct(trial, time)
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


def _cycle_coverage_pct(trial, time) -> float:
    """Percent of the braced foot's gait cycle that ``time`` (s) covers (0 for fewer than two frames)."""
    from pipeline.ingest import cycle_coverage

    if len(time) < 2:
        return 0.0
    start, end = cycle_coverage(np.asarray(time), trial.events)
    return float(end - start)


def _analysed_time(trial, config: RunConfig) -> np.ndarray:
    """The kinematics' time stamps inside the configured analysis window (the dynamics stage's)."""
    t = np.asarray(trial.time)
    start, end = config.dynamics.start_time, config.dynamics.end_time
    if trial.window is not None:  # ingest's analysed window: within the kinematics and the GRF
        start, end = max(start, trial.window[0]), min(end, trial.window[1])
    inside = (t >= start - 1e-9) & (t <= end + 1e-9)
    return t[inside] if inside.any() else t


class _TrialWarnings(logging.Handler):
    """The warnings the pipeline logs while this thread computes one trial (a batch may run
    trials in threads: records of other threads are not this trial's)."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.thread = threading.get_ident()
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.thread == self.thread:
            message = record.getMessage()
            if message not in self.messages:
                self.messages.append(message)


def compute_stages(spec: TrialSpec, config: RunConfig, *, on_stages=None) -> TrialOutputs:
    """Run ingest → model → dynamics → contact → unloading → control on one trial; the warnings
    logged meanwhile are kept in the provenance (``warnings``, one per line) for the report page.

    ``on_stages(stages)``, when given, is called with each group of stages as soon as it is
    computed (``ingest`` and ``dynamics``; ``contact`` and ``unloading``; ``control``;
    ``control_sweep``; ``brace_unloading``): the run's plots are drawn meanwhile."""
    collector = _TrialWarnings()
    logger = logging.getLogger("pipeline")
    logger.addHandler(collector)
    try:
        outputs = _compute_stages(spec, config, on_stages or (lambda stages: None))
    finally:
        logger.removeHandler(collector)
    outputs.provenance["warnings"] = "\n".join(collector.messages)
    return outputs


def _compute_stages(spec: TrialSpec, config: RunConfig, on_stages) -> TrialOutputs:
    """:func:`compute_stages` without the warnings' collection."""
    from pipeline.control import control_stage, torque_sweep, unloading_curve
    from pipeline.dynamics import inverse_dynamics
    from pipeline.gait_cycle import gait_cycle_curves
    from pipeline.gait_events import stance_window
    from pipeline.model.kinematics import opensim_coordinate_order
    from pipeline.unloading import adduction_angle_for_trial, unloading_stage

    config = config_for(spec, config)  # idempotent: callers may have applied it already
    kmodel = load_checked_model(spec.model, geometry=config.contact.arms == "mesh", side=spec.side,
                                knee=config.sections.get("model"))
    log.info("%s/%s: model %s (%d coordinates), braced knee %s", spec.subject, spec.trial, kmodel.name,
             len(kmodel.coordinate_names), kmodel.knee.joint_name)
    trial = _load_trial(spec, config, kmodel)
    _check_sample_rates(spec, trial)
    _check_cycle_clear_of_filter_edges(spec, config, trial)
    _check_subject_and_loads(spec, trial, kmodel)
    _check_knee_coordinates(spec, kmodel, trial)
    _check_wild_angles(spec, config, kmodel, trial)
    coverage = _check_cycle_coverage(spec, config, trial, _analysed_time(trial, config))  # before the costly stages
    dynamics = inverse_dynamics(trial, kmodel, config.dynamics)
    id_check = _check_against_your_inverse_dynamics(spec, kmodel, trial, dynamics)
    _check_loads_on_their_feet(spec, kmodel, trial, dynamics)
    on_stages({"ingest": trial, "dynamics": dynamics})
    contact = _contact(spec, config, kmodel, trial, dynamics)
    coverage = min(coverage, _cycle_coverage_pct(trial, contact.time))  # a JointReaction file may cover less
    events = trial.events  # always a complete cycle (pipeline.gait_events), even with one heel strike
    angle, angle_source = adduction_angle_for_trial(
        trial, contact.time, side=spec.side, heel_strike=events.heel_strike, stride_time=events.stride_time,
        neutral=neutral_adduction(kmodel, spec.side), coordinate=adduction_coordinate(kmodel, spec.side),
    )
    unloading = unloading_stage(contact, angle, config.unloading, body_mass=spec.mass, adduction_source=angle_source,
                                stance=stance_window(events), cycle=(events.cycle_start, events.cycle_end))
    on_stages({"contact": contact, "unloading": unloading})
    inputs = _control_inputs(spec, config, kmodel, trial, dynamics, unloading, contact)
    cycle = {k: v for k, v in inputs.items() if k not in ("time", "theta_des")}
    control = control_stage(inputs["time"], inputs["theta_des"], config.control, **cycle)
    on_stages({"control": control})
    sweep = torque_sweep(inputs["time"], inputs["theta_des"], config.control, **cycle)
    on_stages({"control_sweep": sweep})
    curve = unloading_curve(sweep, contact, unloading)
    on_stages({"brace_unloading": curve})
    provenance = {
        "model": spec.model,
        "side": spec.side,
        "start_time_s": float(dynamics.time[0]),  # the analysed window (ingest may restrict it to the GRF)
        "end_time_s": float(dynamics.time[-1]),
        "filter": dict(dynamics.settings.get("filter", {})),  # type, order, cutoff, padding
        "dynamics_settings": {k: v for k, v in dynamics.settings.items() if k != "filter"},
        "axial_source": contact.sources.get("F_axial", ""),
        "moment_source": contact.sources.get("M_add", ""),
        "arms_source": contact.sources.get("arms", ""),
        "adduction_source": angle_source,
        "unloading_message": unloading.message,
        "cycle_coverage_pct": coverage,
        "gait_cycle_source": events.cycle_source,
        "gait_cycle_anchor": events.cycle_anchor,
        "gait_cycle_s": [float(events.cycle_start), float(events.cycle_end)],
        "inverse_dynamics_agreement": id_check,
    }
    stages = {
        "ingest": trial,
        "dynamics": dynamics,
        "contact": contact,
        "unloading": unloading,
        "control": control,
        "control_sweep": sweep,
        "brace_unloading": curve,
    }
    stages["gait_cycle"] = gait_cycle_curves(stages)
    return TrialOutputs(stages, provenance, id_column_order=opensim_coordinate_order(kmodel), control_inputs=inputs,
                        model=kmodel)


def summarise(spec: TrialSpec, outputs: TrialOutputs, path: Path, elapsed_s: float) -> TrialSummary:
    """The cohort-summary row of one computed trial. Peaks are over the braced gait cycle's frames
    (all frames when fewer than two fall in it): a stance of another stride in the trial is not
    this knee's cycle; lift-off and tissue moment over the cycle's stance frames."""
    from pipeline.gait_events import frames_in

    contact, unloading = outputs.stages["contact"], outputs.stages["unloading"]
    sweep = outputs.stages["control_sweep"]
    case = unloading.chosen or unloading.medial_minimum
    body_weight = spec.mass * STANDARD_GRAVITY
    events = outputs.stages["ingest"].events
    cycle = frames_in(contact.time, (events.cycle_start, events.cycle_end))
    stance = _stance_frames(contact, outputs.stages["ingest"], spec.side) & cycle

    def peak(values) -> float:
        return float(np.max(np.asarray(values)[cycle]))

    return TrialSummary(
        subject=spec.subject,
        trial=spec.trial,
        status="done",
        note=_summary_note(spec, outputs),
        result_file=str(path),
        mass_kg=spec.mass,
        peak_mcf_n=peak(contact.MCF),
        peak_lcf_n=peak(contact.LCF),
        peak_mcf_after_n=peak(case.MCF),
        peak_lcf_after_n=peak(case.LCF),
        peak_mcf_bw=peak(contact.MCF) / body_weight,
        peak_lcf_bw=peak(contact.LCF) / body_weight,
        peak_mcf_after_bw=peak(case.MCF) / body_weight,
        peak_lcf_after_bw=peak(case.LCF) / body_weight,
        correction_deg=case.peak_separation_deg,
        required_torque_nm=float(sweep.smallest_t_max_nm),
        elapsed_s=elapsed_s,
        gait_cycle_source=events.cycle_source,
        cycle_start_s=float(events.cycle_start),
        cycle_end_s=float(events.cycle_end),
        peak_tissue_moment_nm=_zero_below(float(np.max(np.abs(contact.tissue_moment[stance]), initial=0.0)), 1e-9),
        lift_off_fraction=float(np.mean((contact.lift_off_lateral | contact.lift_off_medial)[stance])) if stance.any() else 0.0,
        lateral_lift_off_fraction=float(np.mean(contact.lift_off_lateral[stance])) if stance.any() else 0.0,
        medial_lift_off_fraction=float(np.mean(contact.lift_off_medial[stance])) if stance.any() else 0.0,
        axial_source="joint_reaction" if contact.sources.get("F_axial", "").startswith("OpenSim JointReaction") else "estimate",
        peak_total_bw=peak(contact.F_axial) / body_weight,
        peak_estimate_bw=_peak_estimate_bw(contact, body_weight, cycle),
        **_cycle_peaks(contact, events, body_weight),
    )


def _zero_below(value: float, tolerance: float) -> float:
    """``value``, or 0 when its magnitude is rounding noise below ``tolerance`` (e.g. 2e-14 N·m)."""
    return 0.0 if abs(value) < tolerance else value


def _cycle_peaks(contact, events, body_weight: float) -> dict[str, float]:
    """The first and second peaks of stance of the unbraced MCF, LCF and total force, on the
    contact stage's frames in the gait cycle (BW, % of the cycle)."""
    from pipeline.cycle_peaks import COMPARTMENTS, cycle_peaks, frames_on_cycle, stance_percent
    from pipeline.gait_events import stance_window

    start, end = float(events.cycle_start), float(events.cycle_end)
    inside, percent = frames_on_cycle(contact.time, start, end)
    data = {"percent": percent, **{key: np.asarray(getattr(contact, key))[inside] for _, key in COMPARTMENTS}}
    return cycle_peaks(data, stance_percent(start, end, stance_window(events)[1]), body_weight)


def _summary_note(spec: TrialSpec, outputs: TrialOutputs) -> str:
    """What a reader of the cohort summary must know: why no correction meets both limits, a body
    weight taken from the model's mass, and a JointReaction file given but set aside (the warning
    that said why)."""
    notes = [] if outputs.stages["unloading"].chosen is not None else [outputs.stages["unloading"].message]
    lines = outputs.provenance.get("warnings", "").splitlines()
    notes += [line for line in lines if line.startswith("no subject mass given")]
    if spec.joint_reaction is not None and not outputs.stages["contact"].sources.get("F_axial", "").startswith("OpenSim"):
        said = [line for line in lines if "set aside" in line] or [line for line in lines if "JointReaction" in line]
        notes.append(said[0] if said else "the JointReaction file was not used (axial_source = 'estimate')")
    return "; ".join(notes)


def compute_and_write(
    spec: TrialSpec, config: RunConfig, out_dir: str | Path, *, write_dir: str | Path | None = None, on_stages=None
) -> tuple[TrialOutputs, Path, TrialSummary]:
    """Compute one trial and write ``OUT/<subject>/<trial>.h5`` atomically.

    With ``write_dir`` (a staging directory) the file is written there instead, under the
    same relative name; the summary still names its final place in ``out_dir``.
    ``on_stages``: as in :func:`compute_stages`.
    """
    from pipeline.results import write_results

    started = time.perf_counter()
    given, spec = spec, with_subject_mass(spec)  # the key of the inputs is the spec as given
    config = config_for(spec, config)
    check_inputs_readable(spec, config)
    outputs = compute_stages(spec, config, on_stages=on_stages)
    if given.mass is None:  # said on the page and in the summary too, not only in the log
        note = model_mass_note(spec.mass, spec.model)
        outputs.provenance["warnings"] = "\n".join(filter(None, [note, outputs.provenance.get("warnings", "")]))
    path = result_path(Path(out_dir), spec)
    row = summarise(spec, outputs, path, time.perf_counter() - started)
    written = result_path(Path(write_dir), spec) if write_dir is not None else path
    write_results(
        written,
        {**outputs.stages, "summary": row},
        trial=f"{spec.subject}/{spec.trial}",
        config_toml=config_to_toml(config),
        inputs=run_input_files(spec, config),
        extra={**outputs.provenance, "input_key": input_key(given, config)},
    )
    log.info("%s/%s computed in %.1f s (results file %s)", spec.subject, spec.trial, row.elapsed_s,
             path if write_dir is None else f"{path}, staged until the whole set is written")
    return outputs, written, row


def run_spec(spec: TrialSpec, config: RunConfig, out_dir: str | Path) -> TrialSummary:
    """One trial of a batch: compute, write its results file, return its summary row."""
    return compute_and_write(spec, config, out_dir)[2]


@dataclasses.dataclass
class RunOutcome:
    """What ``unloader run`` produced: the files and a printable summary."""

    results_file: Path
    config_file: Path
    sto_files: list[Path]
    plots: list[Path]
    html: Path | None
    html_bytes: int
    summary: str


def _stance_peaks_line(row: TrialSummary) -> str:
    """The unbraced 1st and 2nd peaks of stance with their place in the gait cycle."""
    def one(name, k):
        value, pct = getattr(row, f"{name}_{k}_bw"), getattr(row, f"{name}_{k}_pct")
        return f"{value:.2f} BW at {pct:.0f} %" if np.isfinite(value) else "– (not in the data)"

    def pair(name):
        return " · ".join(one(name, k) for k in ("peak1", "peak2"))
    return f"1st · 2nd peak of stance, before (% of the gait cycle)   MCF {pair('mcf')};  LCF {pair('lcf')};  total {pair('total')}"


def _summary_table(spec: TrialSpec, row: TrialSummary, table1: list[dict], sweep=None, curve=None) -> str:
    lines = [
        f"trial {spec.subject}/{spec.trial}  ({row.mass_kg:g} kg, BW = {row.mass_kg * STANDARD_GRAVITY:.1f} N)",
        "",
        "                      before        after",
        f"peak MCF        {row.peak_mcf_n:8.0f} N ({row.peak_mcf_bw:4.2f} BW)  {row.peak_mcf_after_n:8.0f} N ({row.peak_mcf_after_bw:4.2f} BW)",
        f"peak LCF        {row.peak_lcf_n:8.0f} N ({row.peak_lcf_bw:4.2f} BW)  {row.peak_lcf_after_n:8.0f} N ({row.peak_lcf_after_bw:4.2f} BW)",
        _stance_peaks_line(row),
        f"gait cycle   {row.cycle_start_s:.3f}-{row.cycle_end_s:.3f} s (stride {row.cycle_end_s - row.cycle_start_s:.3f} s, "
        f"from {row.gait_cycle_source})",
        f"correction (peak separation angle)   {row.correction_deg:.2f} deg",
        f"required brace torque (smallest T_max tracking the correction against the knee's contact moment)   "
        f"{row.required_torque_nm:.1f} N·m",
        f"condylar lift-off   lateral {100 * row.lateral_lift_off_fraction:.0f} %, medial {100 * row.medial_lift_off_fraction:.0f} % "
        f"of the loaded stance frames (braced foot's GRF > 20 N); soft tissue carries up to "
        f"{row.peak_tissue_moment_nm:.1f} N·m of the frontal moment at lift-off",
        _axial_source_line(row),
    ]
    if sweep is not None and curve is not None:
        lines += [
            "  (closed loop, knee-coupled plant; per correction: "
            + ", ".join(f"{n} {t:.1f} N·m" if np.isfinite(t) else f"{n} not reached (past the hinge stops or beyond the sweep)"
                       for n, t in zip(sweep.case_names, sweep.case_required_t_max_nm)) + ")",
            _paper_torque_line(curve),
        ]
    if row.note or row.error:
        lines += ["", f"note: {row.note or row.error}"]
    lines += ["", "case        sep [deg]  medial unloading [BW]  lateral overloading [BW]  contact-moment change [N·m/kg]  meets limits"]
    for r in table1:
        cells = [_no_negative_zero(r[k], 2) for k in ("peak_separation_deg", "medial_unloading_bw", "lateral_overloading_bw",
                                                        "abduction_torque_nm_per_kg")]
        lines.append(f"{r['case']:<10}  {cells[0]:9.2f}  {cells[1]:21.2f}  {cells[2]:24.2f}  {cells[3]:30.2f}  {r['meets_limits']}")
    return "\n".join(lines)


def _stance_frames(contact, trial, side: str, threshold_n: float = 20.0) -> np.ndarray:
    """The loaded stance frames: the braced foot's vertical GRF above ``threshold_n`` (N) and the
    knee compressed; the loaded frames when the trial has no GRF on that foot. Swing is left out:
    a few hundred newtons of hamstring pull against an inertial moment lift a condyle there
    without meaning anything for the brace."""
    from pipeline.gait_events import vertical_grf

    mask = contact.F_axial > 0
    grf = vertical_grf(getattr(trial, "external_loads", None) or [], side)
    if grf is not None:
        mask &= np.interp(contact.time, grf[0], grf[1]) > threshold_n
    return mask


def _peak_estimate_bw(contact, body_weight: float, frames=slice(None)) -> float:
    """The IK + GRF muscle-group estimate's peak over ``frames``, BW: F_axial itself when it is the
    estimate, the stored F_estimate beside a JointReaction force, NaN without one (the single-muscle estimate)."""
    if contact.sources.get("F_axial", "").startswith("muscle-group estimate"):
        return float(np.max(contact.F_axial[frames]) / body_weight)
    return float(np.max(contact.F_estimate[frames]) / body_weight) if contact.F_estimate is not None else float("nan")


def _axial_source_line(row: TrialSummary) -> str:
    """Where the compressive force came from, and the other source's peak when there is one."""
    if row.axial_source == "joint_reaction":
        beside = (f" (the IK + GRF muscle-group estimate: {row.peak_estimate_bw:.2f} BW; [contact] axial_source = "
                  f"\"estimate\" uses it)" if np.isfinite(row.peak_estimate_bw) else "")
        return f"compressive force   from the JointReaction file: peak {row.peak_total_bw:.2f} BW{beside}"
    return f"compressive force   muscle-group estimate from IK + GRF: peak {row.peak_total_bw:.2f} BW"


def _no_negative_zero(value: float, decimals: int) -> float:
    """``value`` rounded, with −0.0 (a tiny negative number printed as "-0.00") as 0.0."""
    return round(float(value), decimals) + 0.0


def _write_inverse_dynamics(spec: TrialSpec, outputs: TrialOutputs, path: Path) -> Path:
    """The dynamics stage's generalized forces as OpenSim's ID tool writes them."""
    from pipeline.dynamics import write_id_sto
    from pipeline.inverse_dynamics_tool import in_opensim_order

    return write_id_sto(path, in_opensim_order(outputs.stages["dynamics"], outputs.id_column_order))


class _SideProcess:
    """A process forked now that gets ready (imports, warm-up) while this one computes the trial,
    then makes its part of the run's outputs from what it is sent.

    :meth:`send` passes it a part (pickled; a thread of the child takes it off the pipe at once,
    so this process never waits on a busy child), ``send(..., last=True)`` the last one; :meth:`result`
    waits for its answer, a failure in the child as ``("error", message)``. :meth:`stop` ends
    it if the run stops first (idempotent). Without ``fork`` (not Linux/macOS), or with a part
    that cannot be pickled, ``process`` is None and the caller does the work itself.
    Subclasses define :meth:`prepare` (in the child, before the first part), :meth:`session`
    (a context around the parts), :meth:`handle` (one part) and :meth:`answer` (after the last).
    """

    def __init__(self) -> None:
        import multiprocessing

        self.process = None
        self._sent: dict[str, Any] = {}
        if "fork" not in multiprocessing.get_all_start_methods():
            return
        context = multiprocessing.get_context("fork")
        self._parts_in, self._parts_out = context.Pipe(duplex=False)
        self._result_in, self._result_out = context.Pipe(duplex=False)
        self.process = context.Process(target=self._child, daemon=True)
        self.process.start()
        self._parts_in.close()
        self._result_out.close()

    def prepare(self) -> None:
        """In the child, while the trial is computed: the one-time costs of its work."""

    def session(self):
        return contextlib.nullcontext()

    def handle(self, part) -> None:
        raise NotImplementedError

    def ahead(self) -> list:
        """Work the child does (in :meth:`session`, in order) while no part is waiting."""
        return []

    def answer(self):
        return None

    def _child(self) -> None:
        import gc
        import pickle
        import queue

        # The objects inherited from this process left out of the child's collections: a collection
        # would walk (and write to) every one of them, copying the parent's memory page by page.
        gc.freeze()
        self._parts_out.close()
        self._result_in.close()
        inbox: queue.SimpleQueue = queue.SimpleQueue()

        def receive() -> None:  # empties the pipe while the child works: the parent never blocks on it
            try:
                while True:
                    inbox.put(self._parts_in.recv_bytes())
            except (EOFError, OSError):
                inbox.put(None)

        threading.Thread(target=receive, daemon=True).start()
        try:
            self.prepare()
            with self.session():
                ahead = list(self.ahead())
                while True:
                    try:
                        message = inbox.get(block=not ahead)
                    except queue.Empty:  # nothing to do yet: the next piece of work ahead
                        ahead.pop(0)()
                        continue
                    if message is None:  # the run ended before its last part: nothing to answer
                        return
                    last, part = pickle.loads(message)
                    self.handle(part)
                    if last:
                        break
                result = ("ok", self.answer())
        except BaseException as exc:  # reported by the parent
            result = ("error", f"{type(exc).__name__}: {exc}")
        try:
            self._result_out.send(result)
        except OSError:  # the parent stopped waiting
            pass

    def send(self, part, *, last: bool = False) -> bool:
        """Pass ``part`` to the child; False (and the child stopped) when there is none or it does not pickle."""
        import pickle

        if self.process is None:
            return False
        try:
            payload = pickle.dumps((last, part), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as error:  # noqa: BLE001 - any object pickle refuses; the caller does the work
            log.debug("%s: part not picklable (%s): done in this process", type(self).__name__, error)
            self.stop()
            return False
        try:
            self._parts_out.send_bytes(payload)
        except OSError:  # the child failed before: result() reads its message
            pass
        if last:
            self._parts_out.close()
        return True

    def result(self) -> tuple[str, Any]:
        """("ok", the child's answer) or ("error", what went wrong); the child is joined."""
        try:
            status, value = self._result_in.recv()
        except EOFError:
            status, value = "error", f"the process exited with code {self.process.exitcode}"
        self.process.join()
        self.process = None
        return status, value

    def stop(self) -> None:
        """End the child now unless it has finished (idempotent)."""
        if self.process is None:
            return
        for end in (self._parts_out, self._result_in):
            end.close()
        if self.process.is_alive():
            self.process.kill()  # it holds nothing but files in the staging folder, removed next
        self.process.join()
        self.process = None


class _PlotProcess(_SideProcess):
    """The PNG plots, drawn in a process of their own as the stages are computed.

    The child imports matplotlib while this process computes the trial, on the other core;
    :meth:`send_stages` passes it stages as they are computed and it draws each figure as soon
    as its stages are there (:func:`pipeline.plots.draw_missing`: the same files as one
    ``plot_all``), making what it can ahead while it waits (:func:`pipeline.plots.ahead_of_time`);
    :meth:`draw` passes the rest; :meth:`wait` returns the paths, a failure in the child raised
    as an UnloaderError with its message. Without ``fork``, or with stages that cannot be
    pickled, the plots are drawn here (:meth:`draw`).

    One process, not two each drawing half: on the 2-core machine the second one's imports
    slow the trial's computation as much as it saves on the plots, and under load it loses.
    """

    figures = None
    out_dir = None

    def prepare(self) -> None:
        import pipeline.plots  # noqa: F401 - matplotlib, while the first stages are computed

        self._stages: dict = {}
        self._drawn: dict = {}

    def session(self):
        from pipeline.plots import _drawing

        return _drawing()

    def ahead(self) -> list:
        from pipeline.plots import ahead_of_time

        return ahead_of_time()

    def handle(self, part) -> None:
        from pipeline.plots import draw_missing

        stages, out_dir = part
        self._stages.update(stages)
        self._out = out_dir
        draw_missing(self._stages, out_dir, self._drawn)

    def answer(self):
        from pipeline.plots import draw_missing

        return [str(p) for p in draw_missing(self._stages, self._out, self._drawn)]

    def send_stages(self, stages: dict, out_dir: Path, *, last: bool = False) -> bool:
        """Pass the stages of ``stages`` the child does not have yet (by identity)."""
        new = {name: stage for name, stage in stages.items() if self._sent.get(name) is not stage}
        if not self.send((new, out_dir), last=last):
            return False
        self._sent.update(new)
        return True

    def draw(self, stages: dict, out_dir: Path) -> None:
        """Draw every plot of ``stages`` into ``out_dir`` (in the child when there is one)."""
        self.out_dir = out_dir
        if not self.send_stages(stages, out_dir, last=True):
            from pipeline.plots import plot_all

            self.stop()
            self.figures = plot_all(stages, out_dir)

    def wait(self) -> list[Path]:
        if self.figures is not None:
            return self.figures
        status, value = self.result()
        if status != "ok":
            raise UnloaderError(f"plots in {self.out_dir}: {value}")
        self.figures = [Path(p) for p in value]
        return self.figures


class _PageProcess(_SideProcess):
    """The report page, written by a process of its own that gets ready while the last stages
    are computed (:func:`pipeline.report.trial.warm_up_trial_report`: the playback's modules, the
    display model and its meshes of ``spec.model``), then writes the page of the results file
    it is sent, as :func:`pipeline.report.write_trial_report` does here. The run forks it once
    the contact stage is done: it then has that stage's modules (trimesh, scipy) already. It runs
    at a lower priority (:data:`NICENESS`): on a busy machine the computation and the plots,
    which finish later, get the processor first. :meth:`wait` returns
    (path, size), or None when the child did not write it (it failed, it is not there): the
    caller then writes the page itself, so an error is raised as it would be without the child."""

    NICENESS = 5  # below the run's and the plots' processes, whose work ends the run later

    def __init__(self, model: str, side: str) -> None:
        self._model, self._side = model, side
        super().__init__()

    def prepare(self) -> None:
        import os

        from pipeline.report.trial import warm_up_trial_report

        if hasattr(os, "nice"):
            os.nice(self.NICENESS)
        try:
            warm_up_trial_report(self._model, self._side)
        except Exception as error:  # noqa: BLE001 - the page itself will say what is wrong
            log.debug("report page warm-up: %s", error)

    def handle(self, part) -> None:
        from pipeline.report import write_trial_report

        path, size = write_trial_report(part)
        self._written = (str(path), size)

    def answer(self):
        return self._written

    def write(self, h5_path: Path) -> bool:
        """Ask the child to write the page of ``h5_path`` (beside it); False without a child."""
        return self.send(Path(h5_path), last=True)

    def wait(self) -> tuple[Path, int] | None:
        if self.process is None:
            return None
        status, value = self.result()
        if status != "ok":
            log.debug("report page process: %s; the page is written here", value)
            return None
        return Path(value[0]), int(value[1])


def run_trial(
    trial: str | TrialSpec,
    config: RunConfig,
    out_dir: str | Path,
    *,
    plots: bool = True,
    html: bool = True,
) -> RunOutcome:
    """The main job: one trial through every stage, then its results file, plots and page.

    ``trial`` is a shipped trial name (``pipeline.datasets.shipped_trials()``) or a spec.
    Writes ``OUT/<subject>/<trial>.h5``, ``<trial>.config.toml`` (the resolved config),
    ``<trial>_*.sto``, ``<trial>_plots/*.png`` and ``<trial>.html`` (the report page,
    :mod:`pipeline.report`, playback embedded). The set is published whole or not at all: the
    output directory is checked writable before computing, every file is written to a staging
    directory inside it, then all are moved into place together, replacing the previous set of
    the trial whole; a failure (a full disk, a read-only folder, an interruption) leaves the
    previous set intact. Runs into one directory proceed side by side (a batch there waits, or they wait for it).
    """
    from pipeline.files import check_writable_dir, inside_output, new_staging_dir
    from pipeline.output_lock import output_lock, publish_lock, remove_stale_partials

    spec = shipped_spec(trial) if isinstance(trial, str) else trial  # no mass: compute_and_write takes the model's
    out_dir = check_writable_dir(out_dir)
    final = result_path(out_dir, spec)
    inside_output(out_dir, final.parent)  # a planted link OUT/<subject> -> elsewhere is refused
    # shared: runs of other trials may write here meanwhile; what an interrupted run left
    # (staging folders, .partial files) is removed only when no one else is writing
    with output_lock(out_dir, shared=True, when_alone=remove_stale_partials):
        staging = new_staging_dir(out_dir)
        try:
            outcome = _compute_and_stage(spec, config, out_dir, staging, plots=plots, html=html)
            with publish_lock(out_dir):  # two runs of one trial: one set, then the other, never a mix
                _publish_trial(staging, out_dir, final)
            return outcome
        finally:
            import shutil

            shutil.rmtree(staging, ignore_errors=True)


def _trial_outputs(folder: Path, trial_stem: str) -> list[Path]:
    """Every output of one trial's set in ``folder``: ``<trial>.h5``, ``.config.toml``, ``.html``,
    ``<trial>_*.sto`` and the ``<trial>_plots`` folder."""
    names = [f"{trial_stem}.h5", f"{trial_stem}.config.toml", f"{trial_stem}.html", f"{trial_stem}_plots"]
    found = [folder / name for name in names if (folder / name).exists()]
    return found + sorted(folder.glob(f"{trial_stem}_*.sto"))


def _publish_trial(staging: Path, out_dir: Path, final: Path) -> None:
    """Move the staged set of one trial onto ``final``'s folder, replacing its previous set whole."""
    from pipeline.files import publish_set

    staged_folder = staging / final.parent.relative_to(out_dir)
    stem = final.stem
    staged = {path: final.parent / path.name for path in _trial_outputs(staged_folder, stem)}
    previous = _trial_outputs(final.parent, stem) if final.parent.is_dir() else []
    publish_set(staged, previous, staging / ".previous")


def _compute_and_stage(spec: TrialSpec, config: RunConfig, out_dir: Path, staging: Path, *, plots: bool, html: bool) -> RunOutcome:
    """Compute the trial and write its whole set under ``staging``; the outcome names the final paths."""
    # The side processes, each on the other core while the trial is computed: the plots' forked
    # now (matplotlib loads, then each figure is drawn as its stages come), the page's once the
    # contact stage is done (_StagedRun.computed).
    run = _StagedRun(spec, _PlotProcess() if plots else None, html)
    try:
        return _stage_outputs(spec, config, out_dir, staging, run)
    finally:
        run.stop()


class _StagedRun:
    """The side processes of one run: the plots' (``plotter``) and the page's (``pager``, forked
    by :meth:`computed` once the contact stage is done, when ``html``)."""

    def __init__(self, spec: TrialSpec, plotter, html: bool) -> None:
        self.spec, self.plotter, self.html, self.pager = spec, plotter, html, None
        self.plots_dir = None

    def computed(self, stages: dict) -> None:
        """``compute_stages``' ``on_stages``: the plots of these stages drawn, the page's process started."""
        if self.plotter is not None:
            self.plotter.send_stages(stages, self.plots_dir)
        if self.html and self.pager is None and "contact" in stages:
            self.pager = _PageProcess(self.spec.model, self.spec.side)

    def stop(self) -> None:
        for side in (self.plotter, self.pager):
            if side is not None:
                side.stop()


def _stage_outputs(spec: TrialSpec, config: RunConfig, out_dir: Path, staging: Path, run: _StagedRun) -> RunOutcome:
    from pipeline.config import save_config
    from pipeline.results import export_sto
    from pipeline.unloading import table1_rows

    plotter, html = run.plotter, run.html
    staged = result_path(staging, spec)
    run.plots_dir = plots_dir = staged.parent / f"{staged.stem}_plots"
    outputs, staged, row = compute_and_write(spec, config, out_dir, write_dir=staging, on_stages=run.computed)
    if plotter is not None:  # the rest drawn from here on, while the rest is written
        plotter.draw(outputs.stages, plots_dir)
    brace_model = outputs.model if getattr(outputs.model, "visual_model", None) is not None else None
    pager = run.pager
    if pager is not None and (brace_model is not None or not pager.write(staged)):
        pager.stop()  # the computation's model has its visual geometry: the page reuses it here
        pager = None
    final = result_path(out_dir, spec)

    def moved(path: Path) -> Path:
        return final.parent / Path(path).relative_to(staged.parent)

    config_file = save_config(config_for(spec, config), staged.with_suffix(".config.toml"))
    sto_files = export_sto(outputs.stages, staged.with_suffix(""))
    sto_files.append(_write_inverse_dynamics(spec, outputs, staged.with_name(f"{staged.stem}_inverse_dynamics.sto")))
    page, size = None, 0
    written = pager.wait() if pager is not None else None
    if written is not None:
        page, size = written
    elif html:
        from pipeline.report import write_trial_report

        page, size = write_trial_report(staged, brace_model=brace_model)  # <trial>.html: the page, playback embedded
    figures = plotter.wait() if plotter is not None else []
    text = _summary_table(spec, row, table1_rows(outputs.stages["unloading"]), outputs.stages["control_sweep"],
                          outputs.stages["brace_unloading"])
    text += f"\n\nresults  {final}\nconfig   {moved(config_file)}"
    text += "".join(f"\nsto      {moved(p)}" for p in sto_files)
    if figures:
        text += f"\nplots    {moved(figures[0].parent)}/ ({len(figures)} PNG)"
    if page:
        text += f"\nreport   {moved(page)} ({size / 1e6:.1f} MB)"
    return RunOutcome(
        final, moved(config_file), [moved(p) for p in sto_files], [moved(p) for p in figures],
        moved(page) if page else None, size, text,
    )
