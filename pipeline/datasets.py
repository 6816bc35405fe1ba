"""The shipped gait trials: which files make each trial, and who the subject is.

Like example-robot-data's loaders: :func:`shipped_trials` lists the names,
:func:`trial_files` gives the files (resolved inside the installed package or the source
tree, via :mod:`pipeline.paths`) with the subject's mass and height, and
:func:`load_shipped_trial` returns the validated :class:`~pipeline.trial.Trial`.

Trials
    ``subject01_walk1`` (default): OpenSim's gait2392 example subject, 72.6 kg (the total
    body mass of ``subject01_simbody.osim``), 1.80 m (issue #2); IK 0.4-1.6 s at
    60 Hz, GRF 0-2.5 s at 600 Hz; OpenSim 4.6 inverse dynamics, joint reaction (knee in the
    tibia frame) and static optimization outputs. Braced side: right.

    ``lenhart2015_overground17``: the OpenSim-JAM walking example on the Lenhart et al. (2015)
    model, 62.0 kg (total body mass of ``lenhart2015.osim``, matching the JAM documentation).
    No height is published with the data: 1.60 m is estimated from the model's segment
    lengths (femur 0.374 m, tibia 0.403 m; Winter's ratios femur 0.245 H and shank 0.246 H give
    1.53-1.64 m). Kinematics: ``walking_values.sto`` (the COMAK coordinates, 1.21-2.32 s at
    100 Hz, with the 6-DOF knee), because the shipped JAM inverse dynamics
    (``walking_inverse_dynamics.sto``, 1.26-2.32 s) was computed from it per
    ``inverse_dynamics_settings.xml``; ``overground_17_ik.mot`` (0-2.36 s) is the plain IK
    before COMAK and is shipped for inspection only. Muscle forces: ``walking_force.sto``
    (COMAK). Braced side: right (force plate 2).

    ``gait2392_walk1``: the same subject01 walk1 on the scaled Gait2392 model (92 muscles),
    72.6 kg (its total body mass), 1.80 m; OpenSim 4.6 ID, JR and SO outputs. Braced side: right.

    ``rajagopal_walk``: OpenSim's example3DWalking (opensim-core Moco example) on
    ``subject_walk_scaled.osim``, a Rajagopal-family model with walker knees and 80 muscles.
    85.27 kg = the model's total body mass (none is stated with the data); 1.75 m estimated from
    the model's segment lengths (femur 0.399 m, shank 0.461 m, hip to knee to ankle centre with
    every coordinate at 0; Winter's ratios 0.245 H and 0.246 H give 1.63 and 1.87 m, mean 1.75 m;
    the same estimate gives 1.79 m for subject01, stated 1.80 m). Coordinates in radians
    (``inDegrees=no``), one force plate per foot. Braced side: right.

    ``walk_armless``: the armless 18-muscle Rajagopal-family subject of opensim-core's Moco
    tests, walker knees; its coordinates name arm columns the model lacks (OpenSim ignores
    them). 92.38 kg = the model's total body mass; 1.72 m estimated as above (femur 0.391 m,
    shank 0.456 m). Braced side: right.

    ``grand_challenge_dm``: the Knee Grand Challenge subject DM (instrumented TKA) on its own
    OpenSim-JAM model ``DM.osim`` (JAM ligament and contact components, 6-DOF right knee holding
    the implant), overground trial ngait_og1; IK by OpenSim 4.6 (``make_ik.py`` beside it), GRF
    of three plates (one under the right foot, two under the left). 69.98 kg = the model's total
    body mass; 1.69 m estimated as above (femur 0.427 m, shank 0.404 m). Braced side: right
    (the implanted knee).

    The third-party trials name their ``.osim`` as the model (imported on the fly), and every
    trial can be braced on the other knee (``unloader run NAME --side l``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import UnloaderError
from pipeline.paths import shipped_file
from pipeline.trial import Trial

DEFAULT_TRIAL = "subject01_walk1"


@dataclass(frozen=True)
class TrialFiles:
    """The files and subject data of one shipped trial (paths absolute, SI units)."""

    name: str
    model: str  # a shipped model name ("subject01", "lenhart2015") or the path of the trial's .osim
    side: str  # braced side, "r" or "l"
    subject_mass: float  # kg
    subject_height: float  # m
    kinematics: Path
    external_loads: Path  # ExternalLoads xml (its <datafile> is the GRF .mot)
    osim: Path  # the OpenSim model shipped with the data
    inverse_dynamics: Path | None = None
    joint_reaction: Path | None = None
    muscle_forces: Path | None = None
    id_setup: Path | None = None
    notes: str = ""


# name -> (dataset folder, fields with file names relative to it)
_REGISTRY: dict[str, dict] = {
    "subject01_walk1": dict(
        folder="subject01",
        model="subject01",
        side="r",
        subject_mass=72.6,
        subject_height=1.80,
        kinematics="subject01_walk1_ik.mot",
        external_loads="subject01_walk1_grf.xml",
        osim="subject01_simbody.osim",
        inverse_dynamics="subject01_walk1_id_opensim46.sto",
        joint_reaction="subject01_walk1_jr_knee_in_tibia.sto",
        muscle_forces="subject01_walk1_so_force.sto",
        id_setup="subject01_Setup_InverseDynamics.xml",
        notes="OpenSim gait2392 example; mass = scaled model total mass; ID/JR/SO by OpenSim 4.6",
    ),
    "lenhart2015_overground17": dict(
        folder="lenhart2015",
        model="lenhart2015",
        side="r",
        subject_mass=62.0,
        subject_height=1.60,
        kinematics="walking_values.sto",
        external_loads="overground_17_ext_loads.xml",
        osim="lenhart2015.osim",
        inverse_dynamics="walking_inverse_dynamics.sto",
        muscle_forces="walking_force.sto",
        id_setup="inverse_dynamics_settings.xml",
        notes="OpenSim-JAM walking example; mass = lenhart2015.osim total mass; height estimated "
        "from segment lengths; kinematics = COMAK values used by the JAM inverse dynamics",
    ),
    "gait2392_walk1": dict(
        folder="gait2392",
        model="",  # the .osim itself
        side="r",
        subject_mass=72.6,
        subject_height=1.80,
        kinematics="subject01_walk1_ik.mot",
        external_loads="subject01_walk1_grf.xml",
        osim="subject01_gait2392.osim",
        inverse_dynamics="subject01_walk1_id_opensim46.sto",
        joint_reaction="subject01_walk1_jr_knee_in_tibia.sto",
        muscle_forces="subject01_walk1_so_force.sto",
        id_setup="subject01_Setup_InverseDynamics.xml",
        notes="OpenSim gait2392 example on Gait2392; mass = model total mass; ID/JR/SO by OpenSim 4.6",
    ),
    "rajagopal_walk": dict(
        folder="rajagopal_walk",
        model="",
        side="r",
        subject_mass=85.27,
        subject_height=1.75,
        kinematics="coordinates.sto",
        external_loads="grf_walk.xml",
        osim="subject_walk_scaled.osim",
        notes="opensim-core example3DWalking (walker knees); mass = model total mass; height estimated from "
        "femur and shank lengths (Winter)",
    ),
    "grand_challenge_dm": dict(
        folder="grand_challenge_dm",
        model="",
        side="r",
        subject_mass=69.98,
        subject_height=1.69,
        kinematics="DM_ngait_og1_ik.mot",
        external_loads="DM_ngait_og1_external_loads.xml",
        osim="DM.osim",
        notes="Knee Grand Challenge subject DM (instrumented TKA, OpenSim-JAM model, right knee implanted); "
        "IK by OpenSim 4.6 (make_ik.py); mass = model total mass; height estimated from femur and shank lengths",
    ),
    "walk_armless": dict(
        folder="walk_armless",
        model="",
        side="r",
        subject_mass=92.38,
        subject_height=1.72,
        kinematics="subject_walk_armless_coordinates.mot",
        external_loads="subject_walk_armless_external_loads.xml",
        osim="subject_walk_armless_18musc.osim",
        notes="opensim-core Moco test subject (armless, 18 muscles, walker knees); mass = model total mass; "
        "height estimated from femur and shank lengths (Winter)",
    ),
}

_FILE_FIELDS = ("kinematics", "external_loads", "osim", "inverse_dynamics", "joint_reaction", "muscle_forces", "id_setup")


def shipped_trials() -> list[str]:
    """Names of the shipped trials, the default first.

    Example
    -------
    >>> shipped_trials()
    ['subject01_walk1', 'gait2392_walk1', 'grand_challenge_dm', 'lenhart2015_overground17', 'rajagopal_walk', 'walk_armless']
    """
    return [DEFAULT_TRIAL] + sorted(n for n in _REGISTRY if n != DEFAULT_TRIAL)


def trial_files(name: str = DEFAULT_TRIAL) -> TrialFiles:
    """The files and subject data of the shipped trial ``name`` (UnloaderError if unknown or missing).

    Example
    -------
    >>> files = trial_files("subject01_walk1")
    >>> files.kinematics.name, files.subject_mass, files.subject_height, files.side
    ('subject01_walk1_ik.mot', 72.6, 1.8, 'r')
    """
    if name not in _REGISTRY:
        raise UnloaderError(f"no shipped trial {name!r} (shipped: {', '.join(shipped_trials())})")
    entry = dict(_REGISTRY[name])
    folder = entry.pop("folder")
    for field in _FILE_FIELDS:
        if entry.get(field):
            entry[field] = shipped_file("datasets", f"{folder}/{entry[field]}")
    if not entry["model"]:
        entry["model"] = str(entry["osim"])
    return TrialFiles(name=name, **entry)


def load_shipped_trial(name: str = DEFAULT_TRIAL, *, gait=None, model_coordinates=None) -> Trial:
    """The validated :class:`~pipeline.trial.Trial` of a shipped trial.

    ``gait``: a :class:`~pipeline.ingest.GaitEventConfig`; None uses the defaults with the
    trial's braced side. ``model_coordinates``: as for :func:`~pipeline.ingest.load_trial`;
    None takes them from the trial's shipped model, so that only the coordinates OpenSim
    calls Rotational are converted from degrees (lenhart2015's spline-driven "Coupled" left
    leg coordinates are written in radians).

    Example
    -------
    >>> trial = load_shipped_trial()
    >>> trial.name, trial.subject_mass, trial.events.cycle_rule
    ('subject01_walk1', 72.6, 'stride')
    """
    from pipeline.ingest import GaitEventConfig, load_trial  # ingest imports nothing from here

    files = trial_files(name)
    if gait is None:
        gait = GaitEventConfig(side=files.side)
    if model_coordinates is None:
        from pipeline.model import load_model

        kmodel = load_model(files.model, brace=False, geometry=False)
        model_coordinates = dict(zip(kmodel.coordinate_names, kmodel.rotational.tolist()))
    return load_trial(
        files.kinematics,
        files.external_loads,
        mass=files.subject_mass,
        height=files.subject_height,
        name=files.name,
        inverse_dynamics=files.inverse_dynamics,
        joint_reaction=files.joint_reaction,
        muscle_forces=files.muscle_forces,
        model_coordinates=model_coordinates,
        gait=gait,
    )

