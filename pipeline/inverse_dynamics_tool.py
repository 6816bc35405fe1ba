"""``unloader id``: a drop-in for OpenSim's InverseDynamicsTool.

Two ways in, one way out (the generalized-force ``.sto`` OpenSim writes, same column names,
``inDegrees=no``):

- ``unloader id --setup SETUP.xml``: an OpenSim InverseDynamicsTool setup file (model,
  coordinates file, external loads, time range, cutoff, output file name), paths resolved as
  OpenSim does (relative to the setup file or its ``input_directory``; when they do not
  exist there, the file of the same name beside the setup file is used, as shipped examples
  often need);
- ``unloader id MODEL IK.mot EXTERNAL_LOADS.xml -o OUT.sto [--cutoff HZ] [--start S --end S]``.

MODEL is a shipped model name, a URDF or an ``.osim`` (imported on the fly). The subject's
mass, which plain ID does not need, is the model's total mass.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

from pipeline.config import RunConfig, load_config
from pipeline.errors import UnloaderError


def model_mass(kmodel) -> float:
    """Total mass of the model's bodies, kg (Pinocchio's sum over the bodies, in their order: the value
    of summing ``model.inertias`` in Python, without a Python object per body)."""
    import pinocchio as pin

    return float(pin.computeTotalMass(kmodel.model))


_RUNS = 0  # run_id calls in this process


@functools.cache
def _default_config() -> RunConfig:
    """The defaults (a frozen RunConfig, built once per process: run_id only reads it)."""
    return load_config(None)


def run_id(
    model: str | Path,
    coordinates_file: str | Path,
    external_loads_file: str | Path,
    output: str | Path,
    *,
    config: RunConfig | None = None,
    cutoff_hz: float | None = None,
    start: float | None = None,
    end: float | None = None,
) -> Path:
    """Inverse dynamics of a motion, written as OpenSim's ID ``.sto``; returns its path.

    From its second call in a process, the storage files' numbers are read and written by the
    compiled kernels whatever their size (:func:`pipeline.opensim.fast_text.warm`): a loop over
    trials pays numba's set-up (~0.3 s) once, a one-off ``unloader id`` on a normal trial not at all.

    Example
    -------
    >>> # run_id("subject01", "walk_ik.mot", "walk_grf.xml", "inverse_dynamics.sto", cutoff_hz=6.0)
    """
    from pipeline.dynamics import generalized_forces
    from pipeline.ingest import load_trial
    from pipeline.model.checked import load_checked_model

    global _RUNS
    _RUNS += 1
    if _RUNS == 2:  # a process running ID again is a warm one (a loop over trials): compiled text from now on
        from pipeline.opensim import fast_text

        fast_text.warm()
    config = config or _default_config()
    from pipeline.model.kinematics import opensim_coordinate_order

    kmodel = load_checked_model(str(model), brace=False, geometry=False)  # kept per process, per file state
    trial = load_trial(
        coordinates_file,
        external_loads_file,
        mass=model_mass(kmodel),
        height=None,
        model_coordinates=dict(zip(kmodel.coordinate_names, kmodel.rotational.tolist())),
        gait=config.gait,
        window=(start, end),  # the GRF must cover the analysed window only
        gait_events=False,  # plain ID needs no heel strikes (nor a force on the braced side)
    )
    settings = config.dynamics
    if cutoff_hz is not None:
        settings = dataclasses.replace(settings, filter=dataclasses.replace(settings.filter, cutoff_hz=float(cutoff_hz)))
    if start is not None:
        settings = dataclasses.replace(settings, start_time=float(start))
    if end is not None:
        settings = dataclasses.replace(settings, end_time=float(end))
    time, names, forces, _ = generalized_forces(trial, kmodel, settings)
    from pipeline.opensim.storage import write_columns

    order = [kmodel.coordinate_names.index(name) for name in opensim_coordinate_order(kmodel)]
    return write_columns(output, time, [names[i] for i in order], forces[:, order],
                         name="Inverse Dynamics Generalized Forces")


def in_opensim_order(result, order: list[str]):
    """The result with its generalized forces in ``order`` (coordinate names), e.g. OpenSim's ID order
    from :func:`pipeline.model.kinematics.opensim_coordinate_order`."""
    index = [result.coordinate_names.index(name) for name in order]
    return dataclasses.replace(
        result,
        generalized_forces=result.generalized_forces[:, index],
        force_names=[result.force_names[i] for i in index],
    )


def run_from_setup(setup: str | Path, *, config: RunConfig | None = None, output: str | Path | None = None) -> Path:
    """Run an OpenSim InverseDynamicsTool setup file; the output goes where OpenSim would put it."""
    from pipeline.opensim.setup_files import read_id_setup

    tool = read_id_setup(setup)
    if tool.missing_inputs():
        tool = tool.with_inputs_beside_setup()
    missing = tool.missing_inputs()
    if missing:
        raise UnloaderError(f"setup names files that do not exist: {', '.join(missing)}", file=setup)
    start, end = tool.time_range if tool.time_range else (None, None)
    cutoff = tool.lowpass_cutoff_hz if tool.lowpass_cutoff_hz is not None else -1.0
    target = Path(output) if output else tool.output_gen_force_file
    if target is None:
        target = tool.results_directory / "inverse_dynamics.sto"
    if not output:  # a name from the setup file: one plain file name inside its results_directory
        from pipeline.files import check_writable_dir, safe_component

        check_writable_dir(tool.results_directory)
        target = tool.results_directory / safe_component(target.name, "output_gen_force_file")
    return run_id(
        tool.model_file, tool.coordinates_file, tool.external_loads_file, target,
        config=config, cutoff_hz=cutoff, start=start, end=end,
    )


def run_from_cli(args) -> Path:
    """``unloader id`` from parsed arguments (see ``pipeline.cli``)."""
    config = load_config(getattr(args, "config", None))
    if args.setup is not None:
        if args.inputs:
            raise UnloaderError("give either --setup SETUP.xml or MODEL IK.mot EXTERNAL_LOADS.xml, not both")
        return run_from_setup(args.setup, config=config, output=args.output)
    if len(args.inputs) != 3:
        raise UnloaderError("usage: unloader id MODEL IK.mot EXTERNAL_LOADS.xml -o OUT.sto (or --setup SETUP.xml)")
    if args.output is None:
        raise UnloaderError("give the output file with -o OUT.sto")
    model, motion, loads = args.inputs
    return run_id(model, motion, loads, args.output, config=config, cutoff_hz=args.cutoff, start=args.start, end=args.end)
