"""One trial through every stage: the composition that ``unloader run`` and the batch share.

This module only composes stages (ingest → model → dynamics → contact → unloading →
control → results); it computes no physics itself.
"""

from __future__ import annotations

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

from pipeline import __version__
from pipeline.config import RunConfig, config_to_toml
from pipeline import input_checks as checks
from pipeline.errors import UnloaderError
from pipeline.model.checked import load_checked_model
from pipeline.results import is_complete, sha256
from pipeline.run_text import summary_text
from pipeline.side_processes import PageProcess, PlotProcess
from pipeline.trial_summary import TrialSummary, summarise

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
    covered = checks.cycle_coverage_pct(trial, spanned)
    needed = config.unloading.min_cycle_coverage_pct
    from pipeline.gait_events import vertical_grf

    missed = checks.stance_peaks_not_covered(trial.events, (float(t[0]), float(t[-1])), table.time,
                                             vertical_grf(trial.external_loads, spec.side))
    if covered >= needed and not missed:
        return cfg
    where = (f"the JointReaction file covers {table.time[0]:.3f}-{table.time[-1]:.3f} s, {covered:.0f} % of the "
             f"{spec.side} gait cycle ({trial.events.cycle_start:.3f}-{trial.events.cycle_end:.3f} s); {needed:g} % is needed"
             if covered < needed else
             f"the JointReaction file ({table.time[0]:.3f}-{table.time[-1]:.3f} s) does not reach {missed}, the braced "
             "foot's vertical GRF peak: that peak's load would be the estimate's, the other's the file's; export the "
             "JointReaction over the whole stance")
    path = getattr(table, "path", None) or spec.joint_reaction
    if cfg.axial_source == "joint_reaction":
        raise UnloaderError(where + (" (unloading.min_cycle_coverage_pct)" if covered < needed else ""), file=path)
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
    checks.check_sample_rates(spec, trial)
    checks.check_cycle_clear_of_filter_edges(spec, config, trial)
    checks.check_subject_and_loads(spec, trial, kmodel)
    checks.check_knee_coordinates(spec, kmodel, trial)
    checks.check_wild_angles(spec, config, kmodel, trial)
    checks.check_joint_reaction_clock(spec, trial)
    coverage = checks.check_cycle_coverage(spec, config, trial, checks.analysed_time(trial, config))  # before the costly stages
    dynamics = inverse_dynamics(trial, kmodel, config.dynamics)
    id_check = checks.check_against_your_inverse_dynamics(spec, kmodel, trial, dynamics)
    checks.check_loads_on_their_feet(spec, kmodel, trial, dynamics)
    on_stages({"ingest": trial, "dynamics": dynamics})
    contact = _contact(spec, config, kmodel, trial, dynamics)
    coverage = min(coverage, checks.cycle_coverage_pct(trial, contact.time))  # a JointReaction file may cover less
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


def _write_inverse_dynamics(spec: TrialSpec, outputs: TrialOutputs, path: Path) -> Path:
    """The dynamics stage's generalized forces as OpenSim's ID tool writes them."""
    from pipeline.dynamics import write_id_sto
    from pipeline.inverse_dynamics_tool import in_opensim_order

    return write_id_sto(path, in_opensim_order(outputs.stages["dynamics"], outputs.id_column_order))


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
    run = _StagedRun(spec, PlotProcess() if plots else None, html)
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
            self.pager = PageProcess(self.spec.model, self.spec.side)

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
    text = summary_text(spec, row, table1_rows(outputs.stages["unloading"]), outputs.stages["control_sweep"],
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
