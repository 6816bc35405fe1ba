"""Command-line interface: ``unloader SUBCOMMAND ...`` (or ``python -m pipeline``).

The CLI parses arguments, calls stages and prints; it computes no physics. A user's mistake
(bad file, bad option) is reported as one line on stderr with exit status 2; ``-v`` shows
debug logging, ``-q`` only warnings and errors.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
from pathlib import Path

from pipeline import __version__
from pipeline.errors import UnloaderError

log = logging.getLogger("unloader")

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so it unwinds like Ctrl-C: the batch writes its
    summary, staging and temporary files are removed, the viewer's server is stopped."""


_terminated = False  # set by the SIGTERM handler: a command that caught the interruption still exits 143


# Code that swallows an exception raised in it: llvmlite's callbacks into Python (numba writing its
# kernel cache: "Exception ignored ..." with a traceback) and trimesh's package import, which
# wraps its optional subpackages in ``except BaseException`` (an interruption there is lost and
# the run goes on to publish its results).
_SWALLOWING_CODE = ("llvmlite", f"trimesh{os.sep}__init__.py")


def _in_native_callback(frame) -> bool:
    """Whether the signal arrived inside code that would swallow the exception (:data:`_SWALLOWING_CODE`)."""
    while frame is not None:
        if any(marker in frame.f_code.co_filename for marker in _SWALLOWING_CODE):
            return True
        frame = frame.f_back
    return False


def _redeliver_later(signum: int, delay_s: float = 0.05) -> None:
    """Send ``signum`` to this process again in ``delay_s`` s, once the callback has returned."""
    import os
    import threading

    timer = threading.Timer(delay_s, os.kill, (os.getpid(), signum))
    timer.daemon = True
    timer.start()


def _raise_terminated(signum, frame) -> None:
    global _terminated
    _terminated = True
    if _in_native_callback(frame):
        _redeliver_later(signum)
        return
    raise Terminated()


def _raise_interrupted(signum, frame) -> None:
    """Ctrl-C as Python's default handler has it (KeyboardInterrupt), deferred out of a native callback."""
    if _in_native_callback(frame):
        _redeliver_later(signum)
        return
    raise KeyboardInterrupt()


def _handle_sigterm():
    """Turn SIGTERM into :class:`Terminated` and SIGINT into KeyboardInterrupt in the main thread
    (where signals are delivered), never inside a native callback; returns the previous handlers
    (None off the main thread, where none is installed)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # leave a caller's own handler alone
        signal.signal(signal.SIGINT, _raise_interrupted)
        return previous, signal.default_int_handler
    return previous, None


def _add_common(parser: argparse.ArgumentParser, *, top: bool = False) -> None:
    # Subcommands repeat -v/-q so they work after the subcommand too; SUPPRESS keeps a
    # subcommand's default from overwriting what was given before it.
    default = (lambda value: value) if top else (lambda value: argparse.SUPPRESS)
    parser.add_argument("-v", "--verbose", action="count", default=default(0), help="debug logging")
    parser.add_argument("-q", "--quiet", action="store_true", default=default(False), help="only warnings and errors")


def _add_config(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "-c",
        "--config",
        type=Path,
        default=None,
        help="TOML file overriding the documented defaults (see `unloader config`)",
    )


def _output_dir(path: Path) -> Path:
    """An output directory the command may create; an existing file there is a user error."""
    if path.exists() and not path.is_dir():
        raise UnloaderError("exists and is not a directory (give an output directory)", file=path)
    return path


def _output_file(path: Path) -> Path:
    """An output file the command may write: not a directory, never a device or FIFO, in a
    folder that can be written (checked before any computing)."""
    from pipeline.files import check_replaceable, check_writable_dir

    if path.is_dir():
        raise UnloaderError("is a directory (give an output file name)", file=path)
    check_replaceable(path)
    check_writable_dir(path.parent if str(path.parent) else Path("."))
    return path


def _input_file(path, kind: str):
    """A user's input file, refused before any parser opens it if it is not a regular file
    within the size limit (a FIFO would block the parser, /dev/zero never end)."""
    from pipeline.errors import check_input_file

    check_input_file(path, kind)
    return path


def _results_file(path: Path) -> Path:
    """A complete results file with sane time columns, checked before a reader opens it."""
    from pipeline.job import STAGES
    from pipeline.results import check_results_file

    return check_results_file(path, STAGES)


def _model_argument(model: str) -> str:
    """A model given as a file (.osim/.urdf) is checked as an input file; an .osim's numbers too."""
    from pipeline.model.loader import SHIPPED

    if str(model).endswith((".osim", ".urdf")) or (str(model) not in SHIPPED and Path(model).exists()):  # a path
        _input_file(model, "a model file")
    if str(model).endswith(".osim"):
        check_osim_numbers(model)
    return model


# Elements of an .osim whose text is numbers (OpenSim reads them with std::stod): a NaN or
# a word there is refused here, before a parser turns it into a NaN tibia mass.
_OSIM_NUMERIC = ("mass", "mass_center", "inertia", "location", "orientation", "translation",
                 "location_in_parent", "orientation_in_parent", "default_value", "range")


def check_osim_numbers(path) -> None:
    """UnloaderError naming the line of the first non-numeric or non-finite value in an
    .osim's mass, inertia, frame or coordinate elements."""
    import math
    import re

    from pipeline.errors import read_input_bytes

    text = read_input_bytes(path, "an .osim model").decode("utf-8", errors="replace")
    pattern = re.compile(r"<(%s)>([^<]*)</\1>" % "|".join(_OSIM_NUMERIC))
    for match in pattern.finditer(text):
        for token in match.group(2).split():
            try:
                ok = math.isfinite(float(token))
            except ValueError:
                ok = False
            if not ok:
                line = text.count("\n", 0, match.start()) + 1
                raise UnloaderError(f"<{match.group(1)}> holds {token!r}, not a finite number", file=path, line=line)


# --------------------------------------------------------------------------- subcommands


def _side(text: str) -> str:
    """A braced knee as labs write it: r, l, R, L, right, left (argparse then checks r or l)."""
    from pipeline.gait_events import side_from_text

    return side_from_text(text)


def _own_trial(args: argparse.Namespace):
    """A TrialSpec from `unloader run --kinematics ... --loads ...`, or None for a shipped trial.
    Without --mass the subject's mass is the model's (a scaled model carries it); --height is optional."""
    from pipeline.job import TrialSpec

    given = [args.kinematics, args.loads]
    if not any(given):
        own_only = {"--mass": args.mass, "--height": args.height, "--joint-reaction": args.joint_reaction,
                    "--muscle-forces": args.muscle_forces, "--inverse-dynamics": args.inverse_dynamics,
                    "--subject": args.subject, "--name": args.name}
        stray = [flag for flag, value in own_only.items() if value is not None]
        stray += ["--model"] * (args.model != "subject01")
        if stray:
            raise UnloaderError(f"{', '.join(stray)} {'describes' if len(stray) == 1 else 'describe'} your own trial: give --kinematics and --loads too")
        return None
    if not all(given):
        missing = "--loads EXTERNAL_LOADS.xml" if args.kinematics else "--kinematics IK.mot"
        raise UnloaderError(f"your own trial needs {missing} too (--kinematics IK.mot and --loads EXTERNAL_LOADS.xml)")
    for path in (args.kinematics, args.loads, args.joint_reaction, args.muscle_forces, args.inverse_dynamics):
        if path is not None:
            _input_file(path, "an input file")
    model = _model_argument(args.model)
    if model.endswith((".osim", ".urdf")):
        model = str(Path(model).resolve())
    from pipeline.manifest import subject_from_path

    side = args.side or "r"
    return TrialSpec(
        subject=args.subject or subject_from_path(args.kinematics),
        trial=args.name or args.kinematics.stem.removesuffix("_ik"),
        kinematics=args.kinematics.resolve(),
        external_loads=args.loads.resolve(),
        mass=args.mass,  # None: the model's total mass (pipeline.job.with_subject_mass)
        height=args.height,
        model=model,
        side=side,
        joint_reaction=args.joint_reaction.resolve() if args.joint_reaction else None,
        muscle_forces=args.muscle_forces.resolve() if args.muscle_forces else None,
        inverse_dynamics=args.inverse_dynamics.resolve() if args.inverse_dynamics else None,
    )


def cmd_run(args: argparse.Namespace) -> int:
    from pipeline import job
    from pipeline.config import load_config

    config = load_config(args.config)
    if args.stride_time is not None:  # a stated stride time for trials with one heel strike
        config = config.replace("gait", stride_time_s=args.stride_time)
    window = {k: v for k, v in (("start_time", args.start), ("end_time", args.end)) if v is not None}
    if window:  # the analysed time window, as the ID setup's time_range
        config = config.replace("dynamics", **window)
    trial = _own_trial(args) or args.trial
    if isinstance(trial, str) and args.side:  # a shipped trial braced on the other knee
        import dataclasses

        trial = dataclasses.replace(job.shipped_spec(trial), side=args.side)
    _output_dir(args.output)  # run_trial checks it writable before computing
    outcome = job.run_trial(trial, config, args.output, plots=not args.no_plots, html=not args.no_html)
    print(outcome.summary)
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    from pipeline import batch
    from pipeline.config import load_config

    config = load_config(args.config)
    _output_dir(args.output)
    source = Path(args.cohort)
    refused: list = []  # rows that cannot be trials: each fails alone, the others run
    specs = batch.discover_cohort(source, refused) if source.is_dir() else batch.read_manifest(source, refused)
    if not specs:  # nothing to run: the first row's problem is the answer
        raise UnloaderError(refused[0].error) if refused else UnloaderError("no trials", file=source)
    for row in refused:
        log.error("%s/%s cannot be run: %s", row.subject, row.trial, row.error)
    report = batch.run_batch(
        specs, config, args.output, jobs=args.jobs, scheduler=args.scheduler, progress=not args.quiet, refused=refused
    )
    plots = batch.cohort_plots(report, args.output) if not args.no_plots else []
    text = batch.report_text(report, plots)
    if not args.no_plots:
        from pipeline.report import write_cohort_page

        page, _ = write_cohort_page(args.output, report.summaries)
        text += f"\npage     {page}"
    print(text)
    return 1 if report.failed else 0


MAX_FPS = 1000.0  # a frame per millisecond; more only multiplies the page's size


def cmd_view(args: argparse.Namespace) -> int:
    from pipeline.viewer import playback_from_results

    if not 0 < args.fps <= MAX_FPS:
        raise UnloaderError(f"--fps must be in (0, {MAX_FPS:g}] frames per second, not {args.fps:g}")
    _results_file(args.results)
    if args.model is not None:
        _model_argument(args.model)
    if args.html is not None:
        _output_file(args.html)
        path, size = playback_from_results(args.results, html=args.html, fps=args.fps, model=args.model)
        print(f"wrote {path} ({size / 1e6:.2f} MB)")
        return 0
    with _stop_children_on_exit():
        playback_from_results(args.results, fps=args.fps, model=args.model)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from pipeline.report import write_trial_report

    if args.output is not None:
        _output_file(args.output)
    path, size = write_trial_report(args.results, args.output, playback=not args.no_playback)
    print(f"wrote {path} ({size / 1e6:.2f} MB)")
    return 0


class _stop_children_on_exit:
    """However the live viewer ends (Ctrl-C, SIGTERM, an error), terminate the child processes
    it started (the meshcat server): the viewer's own try/finally does it too; this is the
    CLI's guarantee. Uses psutil (a dask dependency) when installed."""

    def __enter__(self):
        try:
            import psutil
        except ImportError:  # pragma: no cover
            self.before = None
            return self
        self.psutil = psutil
        self.before = {child.pid for child in psutil.Process().children()}
        return self

    def __exit__(self, *exc_info) -> bool:
        if self.before is None:
            return False
        started = [c for c in self.psutil.Process().children() if c.pid not in self.before]
        for child in started:
            with contextlib.suppress(self.psutil.Error):
                child.terminate()
        _, alive = self.psutil.wait_procs(started, timeout=3)
        for child in alive:
            with contextlib.suppress(self.psutil.Error):
                child.kill()
        return False


def cmd_plot(args: argparse.Namespace) -> int:
    from pipeline.plots import plot_results

    _results_file(args.results)
    out = _output_dir(args.output or Path(args.results).with_suffix("").parent / (Path(args.results).stem + "_plots"))
    for path in plot_results(args.results, out):
        print(path)
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from pipeline import compare

    run = compare.read_run(args.results)
    measured = compare.read_measured(args.measured, compare.parse_columns(args.columns), args.unit, args.x,
                                     body_weight_n=run.mass_kg * compare.STANDARD_GRAVITY, side=run.side)
    result = compare.compare_run(run, measured, time_offset=args.time_offset, over=args.over)
    print(compare.format_comparison(result))
    if not args.no_plot:
        figure = args.figure or Path(args.results).with_name(Path(args.results).stem + "_compare.png")
        print(f"figure   {compare.plot_comparison(result, figure)}")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from pipeline import reproduce
    from pipeline.config import load_config

    print(reproduce.reproduce_paper(load_config(args.config), _output_dir(args.output)))
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    from pipeline.ingest import describe

    if args.trials:
        from pipeline.datasets import shipped_trials, trial_files

        for name in shipped_trials():
            files = trial_files(name)
            print(f"{name}: model {files.model}, {files.subject_mass:g} kg, {files.subject_height:g} m, {files.side} side")
        if not args.files:
            return 0
    if not args.files:
        raise UnloaderError("give files to inspect, or --trials")
    for index, path in enumerate(args.files):
        if index:
            print()
        print(describe(_input_file(path, "an OpenSim file")))
    return 0


def cmd_config(args: argparse.Namespace) -> int:
    from pipeline.config import config_to_toml, load_config

    print(config_to_toml(load_config(args.config), documented=not args.bare))
    return 0


def cmd_import_osim(args: argparse.Namespace) -> int:
    from pipeline.model import import_osim

    from pipeline.files import check_writable_dir, safe_component

    _model_argument(str(args.model))
    check_writable_dir(_output_dir(args.output))
    in_file = _osim_model_name(args.model)  # also refuses a model without joints
    name = safe_component(args.name if args.name is not None else in_file, "--name" if args.name is not None else "the model's name")
    geometry = args.geometry or [Path(args.model).parent / "Geometry"]
    urdf = import_osim(args.model, args.output, name=name, geometry_dirs=[g for g in geometry if Path(g).is_dir()])
    from pipeline.model.loader import sidecar_path

    print(f"wrote {urdf} and {sidecar_path(urdf).name}")
    return 0


def _osim_model_name(path: Path) -> str:
    """The name an .osim gives its model (``<Model name=...>``), else the file's stem; read
    through the checked reader with entities refused, only to choose a safe output name."""
    from xml.etree import ElementTree as ET

    from pipeline.errors import read_input_bytes

    data = read_input_bytes(path, "an .osim model")
    if b"<!ENTITY" in data or b"<!DOCTYPE" in data:
        raise UnloaderError("declares a DOCTYPE or entities, which OpenSim models do not use", file=path)
    try:
        model = ET.fromstring(data).find("Model")
    except ET.ParseError as exc:
        raise UnloaderError(f"not an XML file: {exc}", file=path) from None
    if model is None or not any(element.tag.endswith("Joint") and element.tag != "Joint" for element in model.iter()):
        raise UnloaderError("the model has no joints: nothing moves", file=path)
    name = model.get("name")
    return name or Path(path).stem


def cmd_kinematics(args: argparse.Namespace) -> int:
    from pipeline.model import body_origins_from_mot, write_body_origins_csv

    _model_argument(args.model)
    _input_file(args.motion, "an IK motion file")
    _output_file(args.output)
    from pipeline.model.checked import load_checked_model

    kmodel = load_checked_model(str(args.model), brace=False, geometry=False)
    time, origins, names = body_origins_from_mot(kmodel, args.motion)
    path = write_body_origins_csv(args.output, time, names, origins)
    print(f"wrote {path} ({len(time)} frames x {len(names)} bodies)")
    return 0


def cmd_id(args: argparse.Namespace) -> int:
    from pipeline import inverse_dynamics_tool

    if args.output is not None:
        _output_file(args.output)
    path = inverse_dynamics_tool.run_from_cli(args)
    print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="unloader",
        description=(
            "Design the torque of an active unloader knee brace from OpenSim gait files: "
            "knee loads, medial/lateral split, the adduction-angle correction that unloads "
            "the medial compartment, and the brace torque a robust controller needs."
        ),
    )
    parser.add_argument("--version", action="version", version=f"unloader {__version__}")
    _add_common(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="run the whole pipeline on one trial (default: the shipped subject01 walk1)",
        description="Run every stage on one trial and write the results under -o DIR.",
    )
    run.add_argument(
        "trial",
        nargs="?",
        default="subject01_walk1",
        help="a shipped trial name (see `unloader inspect --trials`) [default: subject01_walk1]",
    )
    run.add_argument("-o", "--output", type=Path, default=Path("results"), help="results directory [default: results/]")
    _add_config(run)
    _add_common(run)
    run.set_defaults(func=cmd_run)

    own = run.add_argument_group("your own trial (instead of a shipped one)")
    own.add_argument("--kinematics", type=Path, default=None, help="OpenSim IK .mot (or states .sto)")
    own.add_argument("--loads", type=Path, default=None, help="OpenSim ExternalLoads .xml (its datafile: the GRF .mot)")
    own.add_argument("--model", default="subject01", help="shipped model name, URDF or .osim [default: subject01]")
    own.add_argument("--mass", type=float, default=None, help="subject mass, kg [default: the model's total mass]")
    own.add_argument("--height", type=float, default=None, help="subject height, m (optional: stored, used by nothing)")
    own.add_argument("--side", type=_side, choices=("r", "l"), default=None, help="braced knee: r or l [default: r, or the shipped trial's]; the knee is found in the model's structure (override: [model] knee_joint_<side>)")
    own.add_argument("--joint-reaction", type=Path, default=None, help="OpenSim JointReaction .sto (any of its layouts: in ground, tibia or femur; on the tibia or the femur)")
    own.add_argument("--muscle-forces", type=Path, default=None, help="muscle forces .sto (e.g. static optimization)")
    own.add_argument("--inverse-dynamics", type=Path, default=None, help="OpenSim ID .sto, kept for comparison")
    own.add_argument("--subject", default=None, help="subject name [default: the kinematics' folder, or the one above a generic IK/, Kinematics/, OpenSimData/]")
    own.add_argument("--name", default=None, help="trial name [default: the kinematics' file name]")
    run.add_argument(
        "--stride-time", type=float, default=None, metavar="S",
        help="stride time of the braced foot, s, for a trial with one heel strike of it ([gait] stride_time_s)",
    )
    run.add_argument("--start", type=float, default=None, metavar="S",
                     help="first time analysed, s ([dynamics] start_time; default: where the data start)")
    run.add_argument("--end", type=float, default=None, metavar="S",
                     help="last time analysed, s ([dynamics] end_time; default: where the kinematics or GRF end)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument("--no-html", action="store_true", help="skip the report page (<trial>.html, playback embedded)")

    batch = sub.add_parser(
        "batch",
        help="run a cohort (manifest or directory tree) in parallel, resumably",
        description=(
            "Run every trial of a cohort. COHORT is a manifest (.toml, .csv or .tsv/.txt: subject, trial, model, "
            "kinematics, external_loads, mass, height, optional side, joint_reaction, inverse_dynamics, "
            "muscle_forces, oa_fraction) or a directory of subject folders (a subject.toml with the trials' "
            "IK and ExternalLoads files beside it, or AddBiomechanics' IK/, ID/ and Models/; the README's "
            "'Cohorts' section lists the file names found). Finished trials whose inputs and config are unchanged are skipped; "
            "a failing trial is reported and does not stop the others (exit status 1 if any failed)."
        ),
    )
    batch.add_argument("cohort", type=Path, help="manifest file or cohort directory")
    batch.add_argument("-o", "--output", type=Path, default=Path("results"), help="results directory [default: results/]")
    batch.add_argument("-j", "--jobs", type=int, default=None, help="local worker processes [default: all cores]")
    batch.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (instead of local processes)")
    batch.add_argument("--no-plots", action="store_true", help="skip the cohort figures and the cohort page (cohort.html)")
    _add_config(batch)
    _add_common(batch)
    batch.set_defaults(func=cmd_batch)

    view = sub.add_parser(
        "view",
        help="play a results file in meshcat (live on 127.0.0.1, or --html for a standalone page)",
    )
    view.add_argument("results", type=Path, help="a results .h5 file written by `unloader run`")
    view.add_argument("--html", type=Path, default=None, help="write a standalone page instead of serving")
    view.add_argument("--fps", type=float, default=30.0, help="animation frame rate [default: 30]")
    view.add_argument("--model", default=None, help="model name or URDF [default: the one in the results file]")
    _add_common(view)
    view.set_defaults(func=cmd_view)

    report = sub.add_parser("report", help="write the self-contained HTML report page of a results file")
    report.add_argument("results", type=Path, help="a results .h5 file written by `unloader run`")
    report.add_argument("-o", "--output", type=Path, default=None, help="the page [default: RESULTS with .html]")
    report.add_argument("--no-playback", action="store_true", help="leave the 3-D playback out (a smaller page)")
    _add_common(report)
    report.set_defaults(func=cmd_report)

    plot = sub.add_parser("plot", help="write the gait-cycle PNG figures of a results file")
    plot.add_argument("results", type=Path, help="a results .h5 file")
    plot.add_argument("-o", "--output", type=Path, default=None, help="figure directory [default: beside the file]")
    _add_common(plot)
    plot.set_defaults(func=cmd_plot)

    cmp = sub.add_parser(
        "compare", help="compare a run's medial/lateral/total forces with measured ones: RMSE, r, peak errors, a figure"
    )
    cmp.add_argument("results", type=Path, help="a results .h5 file written by `unloader run`")
    cmp.add_argument("measured", type=Path, help=".sto/.mot/.csv with medial/lateral/total columns over time (s) or %% cycle")
    cmp.add_argument("--columns", default=None, help="medial=NAME,lateral=NAME,total=NAME,x=NAME [default: detected by name]")
    cmp.add_argument("--unit", choices=("N", "kN", "lbf", "kgf", "BW", "%BW"), default=None,
                     help="unit of the measured forces [default: from labels (medial_N, (kN), [%%BW], a units row), "
                          "else the one plausible for the run's body weight]")
    cmp.add_argument("--x", choices=("time", "percent", "fraction", "stance"), default=None,
                     help="abscissa: time in s, %% gait cycle, a 0-1 fraction of it or %% stance [default: detected]")
    cmp.add_argument("--time-offset", type=float, default=None, metavar="S",
                     help="seconds added to the measured time (a file on its own clock: its 0 at the trial's S)")
    cmp.add_argument("--over", choices=("cycle", "stance", "window"), default="cycle",
                     help="what is scored: the run's gait cycle (heel strike to heel strike), its stance, or every "
                          "measured sample in the run's window [default: cycle]")
    cmp.add_argument("--figure", type=Path, default=None, help="PNG path [default: beside the results file]")
    cmp.add_argument("--no-plot", action="store_true", help="skip the figure")
    _add_common(cmp)
    cmp.set_defaults(func=cmd_compare)

    reproduce = sub.add_parser(
        "reproduce",
        help="the paper's scenario on subject01: Table 1 beside the paper's numbers, Figure 8 panels",
    )
    reproduce.add_argument("-o", "--output", type=Path, default=Path("results/reproduce"), help="output directory")
    _add_config(reproduce)
    _add_common(reproduce)
    reproduce.set_defaults(func=cmd_reproduce)

    inspect = sub.add_parser(
        "inspect",
        help="print what OpenSim files hold (kind, rate, time range, columns, units, gait events)",
    )
    inspect.add_argument("files", nargs="*", type=Path, help=".mot, .sto or .xml files")
    inspect.add_argument("--trials", action="store_true", help="list the shipped trials")
    _add_common(inspect)
    inspect.set_defaults(func=cmd_inspect)

    config = sub.add_parser(
        "config",
        help="print the resolved configuration as TOML, each parameter with its unit and source",
    )
    _add_config(config)
    config.add_argument("--bare", action="store_true", help="values only, no comments")
    _add_common(config)
    config.set_defaults(func=cmd_config)

    imp = sub.add_parser(
        "import-osim",
        help="convert an OpenSim .osim model into a URDF + sidecar (and meshes) for the pipeline",
    )
    imp.add_argument("model", type=Path, help="the .osim file")
    imp.add_argument("-o", "--output", type=Path, required=True, help="output folder, e.g. models/NAME/")
    imp.add_argument("--name", default=None, help="model name [default: the name in the .osim]")
    imp.add_argument(
        "--geometry", type=Path, action="append", default=None,
        help="folder of the model's meshes (repeatable) [default: Geometry/ beside the .osim]",
    )
    _add_common(imp)
    imp.set_defaults(func=cmd_import_osim)

    kin = sub.add_parser(
        "kinematics",
        help="every body's origin in OpenSim's ground frame for every frame of a motion (CSV)",
    )
    kin.add_argument("model", help="shipped model name, URDF or .osim")
    kin.add_argument("motion", type=Path, help="IK .mot file")
    kin.add_argument("-o", "--output", type=Path, required=True, help="CSV to write (time,body,x,y,z in s and m)")
    _add_common(kin)
    kin.set_defaults(func=cmd_kinematics)

    idc = sub.add_parser(
        "id",
        help="inverse dynamics, a drop-in for OpenSim's InverseDynamicsTool (same .sto columns)",
        description=(
            "Either `unloader id --setup SETUP.xml` (an OpenSim InverseDynamicsTool setup file) or "
            "`unloader id MODEL IK.mot EXTERNAL_LOADS.xml -o OUT.sto`. MODEL: shipped name, URDF or .osim."
        ),
    )
    idc.add_argument("inputs", nargs="*", help="MODEL IK.mot EXTERNAL_LOADS.xml (without --setup)")
    idc.add_argument("--setup", type=Path, default=None, help="OpenSim InverseDynamicsTool setup .xml")
    idc.add_argument("-o", "--output", type=Path, default=None, help="generalized-force .sto to write")
    idc.add_argument("--cutoff", type=float, default=None, help="low-pass cutoff of the coordinates, Hz (negative: none) [default: 6]")
    idc.add_argument("--start", type=float, default=None, help="first time, s")
    idc.add_argument("--end", type=float, default=None, help="last time, s")
    _add_config(idc)
    _add_common(idc)
    idc.set_defaults(func=cmd_id)
    return parser


def _setup_logging(args: argparse.Namespace) -> None:
    level = logging.INFO
    if getattr(args, "quiet", False):
        level = logging.WARNING
    elif getattr(args, "verbose", 0) >= 1:
        level = logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)


def _system_error(error: OSError) -> str:
    """One line for an operating-system refusal while writing or reading (a full disk, a
    read-only folder, a permission): the file, the reason, and that earlier results stand."""
    import errno

    where = f"{error.filename}: " if error.filename else ""
    reason = error.strerror or str(error)
    if error.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG):
        reason += " (nothing was published; earlier results are intact)"
    return f"{where}{reason}"


def main(argv: list[str] | None = None) -> int:
    """Run the command of ``argv`` (None: this process's command line, ``sys.argv``); its exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USER_ERROR
    _setup_logging(args)
    if argv is None:  # this process is the command: see _short_lived_collector
        _short_lived_collector()
    previous = _handle_sigterm()
    try:
        return _run_command(args)
    except Terminated:  # a second SIGTERM while unwinding from the first
        print("unloader: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    finally:
        if argv is None:  # the process exits next: see _skip_exit_collection
            _skip_exit_collection()
        if previous is not None:
            import signal

            if previous[0] is not None:  # None: the earlier handler was not installed from Python
                signal.signal(signal.SIGTERM, previous[0])
            if previous[1] is not None:
                signal.signal(signal.SIGINT, previous[1])


YOUNG_COLLECTION_THRESHOLD = 50_000  # allocations between the collector's young passes (Python's default: 700)


def _short_lived_collector() -> None:
    """The garbage collector set for a process that runs one command and exits.

    A command imports numba, Pinocchio and scipy (some 150,000 objects the collector tracks) and
    then computes; with Python's default thresholds the collector passes over those new objects
    again and again on their way to the oldest generation (0.1-0.2 s of ``unloader run``). Young passes every
    50,000 allocations instead of 700 (and the middle generation every 20 of them instead of 10)
    leave at most a few MB of reference cycles waiting a little longer, and still collect them.
    """
    import gc

    _, middle, oldest = gc.get_threshold()
    gc.set_threshold(YOUNG_COLLECTION_THRESHOLD, max(middle, 20), oldest)


def _skip_exit_collection() -> None:
    """Leave every object to the end of the process instead of to the garbage collector's last passes.

    The interpreter's shutdown runs collections over every object the run made or imported
    (numba's, Pinocchio's, scipy's: a fifth of a second of ``unloader run``'s wall time) only to
    free memory the operating system takes back anyway; frozen (``gc.freeze``) objects are left
    out of them. Only for the process's own command line: a caller of :func:`main` keeps its
    collector as it was. Files are closed and outputs published before this point.
    """
    import gc

    gc.freeze()


def _run_command(args: argparse.Namespace) -> int:
    global _terminated
    _terminated = False
    try:
        status = int(args.func(args) or 0)
        if _terminated:  # the command caught it (the live viewer stops on Ctrl-C or SIGTERM)
            raise Terminated()
        return status
    except UnloaderError as error:
        print(f"unloader: error: {error.one_line()}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Terminated:
        print("unloader: terminated (SIGTERM); finished results are kept, unfinished ones removed", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("unloader: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except RecursionError:
        print("unloader: error: an input is nested too deep to read", file=sys.stderr)
        return EXIT_USER_ERROR
    except MemoryError:
        print("unloader: error: out of memory (an input or a setting asks for more than this machine has)", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:  # e.g. `unloader config | head`: the reader left, nothing to report
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as error:
        print(f"unloader: error: {_system_error(error)}", file=sys.stderr)
        return EXIT_USER_ERROR
