"""Benchmark of batch processing: per-stage cost in a warm worker, throughput and 1 → N scaling.

    python benchmarks/bench_batch.py [--subjects 4] [--jobs 1 2] [--rounds 5] [--keep DIR] [--baseline TREE]

The cohort is made of DISTINCT trials, shipped and third-party, each run as it is:

- ``subject01_walk1`` (Gait2354, shipped), ``lenhart2015_overground17`` (shipped);
- ``gait2392``: subject01 walk1 on the Gait2392 model (datasets/gait2392; its IK is cut to
  the GRF's 0.5–2.5 s, which the reader needs today);
- ``rajagopal_walk`` (OpenSim's example3DWalking, walker knees; column labels cut to the
  coordinate names) and ``walk_armless`` (the armless 18-muscle subject).

Each is first run once in this process; one that fails is left out with its one-line error
(walker-knee models need the knee-by-structure work of issue 11). The batch cohort holds the
runnable distinct trials under ``--subjects`` subjects each (masses differ by ±10 %).

Measured:

1. per-stage cost in a warm process (model, ingest, dynamics, contact, unloading, control,
   torque sweep, gait cycle, HDF5 file; "(mesh arms)" is the part of contact spent on the
   mesh contact arms; "CPU" the process's CPU time of the whole trial, less swayed by other load
   than the wall times), median of ``--rounds`` rounds per trial; the goal (issue 14) is
   ≤ 0.2 s per trial for every stage including the torque sweep and the HDF5 file — checked
   on the median trial total (printed also without the sweep);
2. throughput with 1, 2, ... workers (:func:`pipeline.batch.run_batch` in a fresh process,
   pool start and summary included; the configuration, whose sections import the stages'
   modules, is made before the clock starts, as the CLI makes it before the batch), ``--batch-rounds`` batches per worker count alternating,
   median (min-max), and the speed-up of the medians against 1 worker; goals ≥ 1.85× and
   ≥ 8 trials/s for 2. Where the serial time goes is printed too: from the batch's start to
   the first trial's start (pool start, with the compiled kernels loaded once before the
   workers are forked), after the last trial's end (the cohort summary), the speed-up of
   the busy span alone, what 2 workers would reach with those serial parts and the busy span
   halved exactly, and the workers' CPU time in all (median; the same work in 1 and 2 workers
   but for each worker's first trial and its first trial of each model: what the scaling can
   lose besides waiting and other load), and with the batch's own process (pool start, kernels
   loaded, summary). With ``--baseline TREE`` another tree's batches run
   alternately with this one's (the ratio of the wall times printed, not checked). The batch makes no plots or pages (``unloader batch`` draws the
   cohort plots and page after it, optionally): neither is measured here.

Prints the ratios checked and exits 1 when a goal is missed. Other processes on a shared
machine skew timings: the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

STAGE_GOAL_S = 0.2  # per trial, every stage including the torque sweep and the HDF5 file
SCALING_GOAL = 1.85  # 2 workers against 1
THROUGHPUT_GOAL = 8.0  # trials/s with 2 workers (2 cores)


def plain_coordinates(src: Path, dst: Path, *, start: float = -np.inf, end: float = np.inf) -> Path:
    """A copy of a coordinates table with ``/jointset/<joint>/<coordinate>/value`` labels cut
    to ``<coordinate>``, header counts that match, and rows limited to [start, end] s."""
    lines = src.read_text().splitlines()
    stop = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    names = [n.split("/")[-2] if n.startswith("/") else n for n in lines[stop + 1].split("\t")]
    rows = [line for line in lines[stop + 2:] if line.strip() and start - 1e-9 <= float(line.split()[0]) <= end + 1e-9]
    header = [line for line in lines[:stop] if not line.lower().startswith(("ncolumns", "nrows"))]
    dst.write_text("\n".join(header + [f"nRows={len(rows)}", f"nColumns={len(names)}", "endheader",
                                       "\t".join(names), *rows]) + "\n")
    return dst


def distinct_trials(work: Path) -> dict:
    """name → TrialSpec (subject left to fill) of every distinct trial."""
    from pipeline.job import TrialSpec, shipped_spec

    data = ROOT / "datasets"
    work.mkdir(parents=True, exist_ok=True)
    specs = {name: shipped_spec(name) for name in ("subject01_walk1", "lenhart2015_overground17")}
    g = data / "gait2392"
    specs["gait2392"] = TrialSpec(
        subject="gait2392", trial="walk1",
        kinematics=plain_coordinates(g / "subject01_walk1_ik.mot", work / "gait2392_walk1_ik.mot", start=0.5, end=2.5),
        external_loads=g / "subject01_walk1_grf.xml", mass=72.6, height=1.8, model=str(g / "subject01_gait2392.osim"))
    r = data / "rajagopal_walk"
    specs["rajagopal_walk"] = TrialSpec(
        subject="rajagopal", trial="walk", kinematics=plain_coordinates(r / "coordinates.sto", work / "rajagopal_ik.mot"),
        external_loads=r / "grf_walk.xml", mass=75.3, height=1.8, model=str(r / "subject_walk_scaled.osim"))
    a = data / "walk_armless"
    specs["walk_armless"] = TrialSpec(
        subject="armless", trial="walk", kinematics=a / "subject_walk_armless_coordinates.mot",
        external_loads=a / "subject_walk_armless_external_loads.xml", mass=72.0, height=1.8,
        model=str(a / "subject_walk_armless_18musc.osim"))
    return specs


STAGES = [  # (module, attribute, label): the functions compute_and_write calls, timed by wrapping
    ("pipeline.model", "load_model", "model"),
    ("pipeline.job", "_load_trial", "ingest"),
    ("pipeline.dynamics", "inverse_dynamics", "dynamics"),
    ("pipeline.job", "_contact", "contact"),
    ("pipeline.contact_arms", "mesh_arms_for_dynamics", "(mesh arms)"),
    ("pipeline.unloading", "adduction_angle_for_trial", "unloading"),
    ("pipeline.unloading", "unloading_stage", "unloading"),
    ("pipeline.job", "_control_inputs", "control"),
    ("pipeline.control", "control_stage", "control"),
    ("pipeline.control", "torque_sweep", "torque sweep"),
    ("pipeline.gait_cycle", "gait_cycle_curves", "gait cycle"),
    ("pipeline.results", "write_results", "HDF5 file"),
]


@contextlib.contextmanager
def stage_timers(spent: dict):
    """Wrap the stage functions so that each call adds its wall time to ``spent[label]``."""
    import importlib

    saved = []
    for module_name, attribute, label in STAGES:
        module = importlib.import_module(module_name)
        original = getattr(module, attribute)

        def timed(*args, _original=original, _label=label, **kwargs):
            started = time.perf_counter()
            try:
                return _original(*args, **kwargs)
            finally:
                spent[_label] += time.perf_counter() - started

        setattr(module, attribute, timed)
        saved.append((module, attribute, original))
    try:
        yield spent
    finally:
        for module, attribute, original in saved:
            setattr(module, attribute, original)


def per_stage(specs: dict, out: Path, rounds: int) -> tuple[dict, dict]:
    """Run every trial once (warm-up, and who runs at all), then ``rounds`` rounds in turn.
    Returns ({trial: {stage: median s}}, {trial: error line of those that failed})."""
    from pipeline.config import default_config
    from pipeline.errors import UnloaderError
    from pipeline.job import compute_and_write

    config, runnable, failed = default_config(), {}, {}
    for name, spec in specs.items():
        try:
            compute_and_write(spec, config, out / "warm")
            runnable[name] = spec
        except (UnloaderError, AttributeError, KeyError, ValueError) as err:
            failed[name] = f"{type(err).__name__}: {str(err).splitlines()[0][:160]}"
    samples = {name: defaultdict(list) for name in runnable}
    for _ in range(rounds):
        for name, spec in runnable.items():  # trials alternate within a round
            spent = defaultdict(float)
            started, cpu = time.perf_counter(), time.process_time()
            with stage_timers(spent):
                compute_and_write(spec, config, out / "rounds")
            spent["total"] = time.perf_counter() - started
            spent["cpu"] = time.process_time() - cpu  # this process's CPU time: less swayed by other load
            for label, seconds in spent.items():
                samples[name][label].append(seconds)
    medians = {name: {label: float(np.median(v)) for label, v in stages.items()} for name, stages in samples.items()}
    return medians, failed


def cohort(specs: dict, subjects: int) -> list:
    """The runnable distinct trials under ``subjects`` subjects each (masses ±10 %; the default
    OA fraction: other fractions can move a trial's target beyond the hinge stops, a failure
    that would end that trial early and flatter the throughput)."""
    import dataclasses

    out = []
    for name, spec in specs.items():
        for k in range(subjects):
            fraction = k / max(1, subjects - 1)
            out.append(dataclasses.replace(spec, subject=f"{name}_s{k + 1}", trial=name,
                                           mass=spec.mass * (0.9 + 0.2 * fraction)))
    return out


def run_once(specs_file: Path, out: Path, jobs: int) -> dict:
    """One batch in this process (the specs as JSON); returns wall time, statuses, children's peak RSS,
    and from the trials' logs when the first trial started and the last ended (s after the batch began)."""
    import resource

    from pipeline.batch import run_batch
    from pipeline.config import default_config
    from pipeline.job import TrialSpec

    rows = json.loads(specs_file.read_text())
    specs = [TrialSpec(**{k: (Path(v) if k in ("kinematics", "external_loads", "inverse_dynamics", "joint_reaction",
                                                "muscle_forces") and v else v) for k, v in row.items()}) for row in rows]
    config = default_config()  # imports the stages' modules, as the CLI does before the batch: not timed
    began = time.time()
    started, parent_cpu = time.perf_counter(), time.process_time()
    report = run_batch(specs, config, out, jobs=jobs, progress=False)
    elapsed, parent_cpu = time.perf_counter() - started, time.process_time() - parent_cpu
    statuses = sorted({s.status for s in report.summaries})
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    first, last = _trial_span(out)
    return {"jobs": jobs, "trials": len(specs), "elapsed_s": elapsed, "statuses": statuses,
            "worker_peak_mb": children.ru_maxrss / 1024, "worker_cpu_s": children.ru_utime + children.ru_stime,
            "parent_cpu_s": parent_cpu,
            "first_start_s": first - began, "last_end_s": last - began}


def _trial_span(out: Path) -> tuple[float, float]:
    """(first, last) time stamp (s since the epoch) of the trials' log files: the batch's busy span."""
    import datetime

    stamps = []
    for log in out.glob("*/*.log"):
        for line in log.read_text().splitlines():
            try:
                stamps.append(datetime.datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp())
            except ValueError:
                continue
    return (min(stamps), max(stamps)) if stamps else (float("nan"), float("nan"))


def measure(specs_file: Path, out: Path, jobs: int, tree: Path = ROOT) -> dict:
    """:func:`run_once` in a fresh interpreter (its own RUSAGE_CHILDREN, no warm caches), on the
    ``pipeline`` of ``tree`` (this one, or a baseline tree: the same measurement on its code)."""
    shutil.rmtree(out, ignore_errors=True)
    command = [sys.executable, __file__, "--_run", str(specs_file), str(out), str(jobs), str(tree)]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    result = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
    return json.loads(result.stdout.strip().splitlines()[-1])


def report_batches(runs: dict, title: str = "this tree") -> tuple[float, list[str]]:
    """Print throughput per worker count (median, min, max over rounds) and where the serial time
    goes; return the median 2-worker speed-up against 1 worker (nan without both) and the problems."""
    problems = []
    print(f"-- {title}")
    print(f"{'workers':>7} {'wall [s]':>9} {'trials/s (min-max)':>22} {'speed-up':>9} {'to 1st trial':>13} "
          f"{'after last':>11} {'peak MB/worker':>15} {'workers CPU [s]':>16} {'+ batch process':>16}")
    rates = {}
    for jobs, rows in runs.items():
        per = [row["trials"] / row["elapsed_s"] for row in rows]
        rates[jobs] = float(np.median(per))
        base = rates[min(runs)]
        first = np.median([row["first_start_s"] for row in rows])
        after = np.median([row["elapsed_s"] - row["last_end_s"] for row in rows])
        print(f"{jobs:>7} {np.median([r['elapsed_s'] for r in rows]):9.2f} {rates[jobs]:8.2f} ({min(per):.2f}-{max(per):.2f})"
              f"{rates[jobs] / base:>10.2f} {first:12.2f}s {after:10.2f}s {max(r['worker_peak_mb'] for r in rows):15.0f}"
              f"{np.median([r.get('worker_cpu_s', np.nan) for r in rows]):17.2f}"
              f"{np.median([r.get('worker_cpu_s', np.nan) + r.get('parent_cpu_s', np.nan) for r in rows]):17.2f}"
              f"   {sorted({s for r in rows for s in r['statuses']})}")
        if any(row["statuses"] != ["done"] for row in rows):
            problems.append(f"{jobs} worker(s): statuses {sorted({s for r in rows for s in r['statuses']})}")
    speedup = rates[2] / rates[1] if 1 in rates and 2 in rates else float("nan")
    if 2 in rates:
        print(f"2 workers: {rates[2]:.2f} trials/s (goal ≥ {THROUGHPUT_GOAL:g}), {speedup:.2f}x 1 worker (goal ≥ {SCALING_GOAL}x)")
        if rates[2] < THROUGHPUT_GOAL:
            problems.append(f"2 workers {rates[2]:.2f} trials/s < {THROUGHPUT_GOAL:g}")
    if 1 in runs and 2 in runs:
        busy = {j: np.median([r["last_end_s"] - r["first_start_s"] for r in runs[j]]) for j in (1, 2)}
        print(f"speed-up of the busy span alone (first trial's start to last trial's end, without the pool start "
              f"and the summary): {busy[1] / busy[2]:.2f}x")
        serial = np.median([r["first_start_s"] + r["elapsed_s"] - r["last_end_s"] for r in runs[1]])
        print(f"with 1 worker's serial parts ({serial:.2f} s: pool start incl. the kernels loaded once, summary) and "
              f"nothing else lost (its busy span halved exactly), 2 workers would reach "
              f"{(serial + busy[1]) / (serial + busy[1] / 2):.2f}x at most")
    return speedup, problems


def report_stages(medians: dict) -> tuple[float, float]:
    """Print the per-stage table; return the median over trials of the total, and without the sweep."""
    labels = [label for label in dict.fromkeys(label for _, _, label in STAGES)]
    print(f"\nper-stage cost in a warm process, median of rounds [ms]")
    print(f"{'trial':26s}" + "".join(f"{label[:11]:>12s}" for label in labels) + f"{'total':>10s}{'w/o sweep':>11s}"
          f"{'CPU':>8s}")
    without, totals, cpu = [], [], []
    for name, stages in medians.items():
        rest = stages["total"] - stages.get("torque sweep", 0.0)
        without.append(rest)
        totals.append(stages["total"])
        cpu.append(stages["cpu"])
        print(f"{name:26s}" + "".join(f"{1e3 * stages.get(label, 0.0):12.1f}" for label in labels)
              + f"{1e3 * stages['total']:10.1f}{1e3 * rest:11.1f}{1e3 * stages['cpu']:8.1f}")
    print(f"(CPU: the process's CPU time per trial, median of rounds; median trial {1e3 * np.median(cpu):.0f} ms)")
    return float(np.median(totals)), float(np.median(without))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--subjects", type=int, default=4, help="subjects per distinct trial in the batch cohort")
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--rounds", type=int, default=5, help="rounds of the per-stage measurement (median)")
    parser.add_argument("--batch-rounds", type=int, default=3, help="batches per worker count, alternating (median)")
    parser.add_argument("--keep", type=Path, default=None, help="work here and keep the files")
    parser.add_argument("--baseline", type=Path, help="another tree of the repository whose batches run alternately")
    parser.add_argument("--_run", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args._run:
        specs_file, out, jobs, tree = args._run
        sys.path.insert(0, tree)  # whose pipeline is measured
        print(json.dumps(run_once(Path(specs_file), Path(out), int(jobs))))
        return

    work = args.keep or Path(tempfile.mkdtemp(prefix="bench_batch_"))
    print(f"{os.cpu_count()} CPU(s); load average before: %.2f %.2f %.2f" % os.getloadavg())
    specs = distinct_trials(work / "inputs")
    medians, failed = per_stage(specs, work / "stages", args.rounds)
    for name, error in failed.items():
        print(f"left out {name}: {error}")
    missed = []
    typical, without_sweep = report_stages(medians)
    print(f"\nmedian trial, every stage incl. the torque sweep and the HDF5 file: {1e3 * typical:.0f} ms "
          f"(goal ≤ {1e3 * STAGE_GOAL_S:.0f} ms; without the sweep {1e3 * without_sweep:.0f} ms)")
    if typical > STAGE_GOAL_S:
        missed.append(f"per-trial cost {1e3 * typical:.0f} ms > {1e3 * STAGE_GOAL_S:.0f} ms")

    runnable = {name: spec for name, spec in specs.items() if name in medians}
    batch = cohort(runnable, args.subjects)
    specs_file = work / "cohort.json"
    specs_file.write_text(json.dumps([{k: (str(v) if isinstance(v, Path) else v) for k, v in vars(s).items()} for s in batch]))
    print(f"\nbatch cohort: {len(runnable)} distinct trials × {args.subjects} subjects = {len(batch)} trials")
    trees = {"this tree": ROOT, **({"baseline": args.baseline.resolve()} if args.baseline else {})}
    if args.baseline:  # its compiled kernels into its own numba cache first (not measured)
        measure(specs_file, work / "out_baseline_warm", max(args.jobs), trees["baseline"])
    runs = {name: {jobs: [] for jobs in args.jobs} for name in trees}
    for _ in range(args.batch_rounds):  # trees and worker counts alternate within a round
        for jobs in args.jobs:
            for name, tree in trees.items():
                runs[name][jobs].append(measure(specs_file, work / f"out_j{jobs}", jobs, tree))
    speedup, problems = report_batches(runs["this tree"])
    missed += problems
    if args.baseline:
        report_batches(runs["baseline"], "baseline " + str(trees["baseline"]))  # (its goals not checked)
        for jobs in args.jobs:
            ratio = (np.median([r["elapsed_s"] for r in runs["baseline"][jobs]])
                     / np.median([r["elapsed_s"] for r in runs["this tree"][jobs]]))
            print(f"ratio baseline / this tree, batch wall time with {jobs} worker(s): {ratio:.2f}x")
    if speedup == speedup and speedup < SCALING_GOAL:
        missed.append(f"2-worker speed-up {speedup:.2f}x < {SCALING_GOAL}x")
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    if missed:
        print("BELOW GOAL: " + "; ".join(missed))
        sys.exit(1)


if __name__ == "__main__":
    main()
