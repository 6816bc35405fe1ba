"""Benchmark of ``unloader run`` on the default trial: wall time as a user runs it (issue 14 goal 2).

    python benchmarks/bench_run.py [--rounds 5] [--trial subject01_walk1] [--baseline TREE]

Each round is a fresh ``python -m pipeline run TRIAL -o DIR -q`` (imports, every stage, the
HDF5 file, the .sto exports, the PNG plots and the HTML report page) in a new output
directory. Printed: median, min and max wall time over ``--rounds`` rounds, and the same for
``--no-plots --no-html`` run alternately in the same rounds (what plots and page add). The goal
is a median ≤ 2.5 s with plots and page; the script exits 1 above it. The machine's load
average is printed before and after: on a shared machine the figure is an upper bound.
With ``--baseline TREE`` (another checkout of the repository, e.g. ``git archive main | tar -x
-C /tmp/main``) the same two commands of that tree run in the same rounds, alternating, and
the ratios baseline / this tree are printed.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 2.5


def one_run(trial: str, out: Path, extra: list[str], tree: Path = ROOT, cpu: list | None = None) -> float:
    """Wall time (s) of one run; its CPU time (user + system, its own processes included) appended to ``cpu``."""
    env = dict(os.environ, PYTHONPATH=str(tree) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pipeline", "run", trial, "-o", str(out), "-q", *extra], check=True, env=env,
                   cwd=tree, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if cpu is not None:
        cpu.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return wall


def summary(values: list[float]) -> str:
    return f"median {np.median(values):.2f} s  (min {min(values):.2f}, max {max(values):.2f}, n={len(values)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--trial", default="subject01_walk1")
    parser.add_argument("--baseline", type=Path, help="another tree of the repository, run alternately for the ratio")
    args = parser.parse_args()
    trees = {"this tree": ROOT, **({"baseline": args.baseline.resolve()} if args.baseline else {})}
    work = Path(tempfile.mkdtemp(prefix="bench_run_"))
    print(f"{os.cpu_count()} CPU(s); load average before: %.2f %.2f %.2f" % os.getloadavg())
    for label, tree in trees.items():  # compiled-code and import caches, as after installation
        one_run(args.trial, work / f"warm_{label}", [], tree)
    times = {(label, kind): [] for label in trees for kind in ("full", "bare")}
    cpu = {key: [] for key in times}
    for k in range(args.rounds):  # alternate, so that a change of load hits all alike
        for label, tree in trees.items():
            for kind, extra in (("full", []), ("bare", ["--no-plots", "--no-html"])):
                times[label, kind].append(one_run(args.trial, work / f"{kind}{k}_{label}", extra, tree, cpu[label, kind]))
    shutil.rmtree(work, ignore_errors=True)
    for label in trees:
        print(f"{label}:")
        print(f"  {'unloader run (plots + page)':36s} {summary(times[label, 'full'])}")
        print(f"  {'unloader run --no-plots --no-html':36s} {summary(times[label, 'bare'])}")
        print(f"  plots + page add {np.median(times[label, 'full']) - np.median(times[label, 'bare']):.2f} s (median difference)")
        print(f"  CPU time (user + system, all its processes): {summary(cpu[label, 'full'])} with plots and page, "
              f"{np.median(cpu[label, 'bare']):.2f} s without")
    if args.baseline:
        for kind in ("full", "bare"):
            ratio = np.median(times["baseline", kind]) / np.median(times["this tree", kind])
            print(f"ratio baseline / this tree ({kind}): {ratio:.2f}x")
    median = float(np.median(times["this tree", "full"]))
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())
    print(f"checked: median {median:.2f} s ≤ goal {GOAL_S:.1f} s: {median <= GOAL_S} (ratio to goal {median / GOAL_S:.2f})")
    if median > GOAL_S:
        print(f"BELOW GOAL: unloader run takes {median:.2f} s > {GOAL_S} s")
        sys.exit(1)


if __name__ == "__main__":
    main()
