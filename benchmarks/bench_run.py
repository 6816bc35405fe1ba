"""Benchmark of ``unloader run`` on the default trial: wall time as a user runs it (issue 14 goal 2).

    python benchmarks/bench_run.py [--rounds 5] [--trial subject01_walk1]

Each round is a fresh ``python -m pipeline run TRIAL -o DIR -q`` (imports, every stage, the
HDF5 file, the .sto exports, the PNG plots and the HTML report page) in a new output
directory. Printed: median, min and max wall time over ``--rounds`` rounds, and the same for
``--no-plots --no-html`` run alternately in the same rounds (what plots and page add). The goal
is a median ≤ 2.5 s with plots and page; the script exits 1 above it. The machine's load
average is printed before and after: on a shared machine the figure is an upper bound.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 2.5


def one_run(trial: str, out: Path, extra: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pipeline", "run", trial, "-o", str(out), "-q", *extra], check=True, env=env,
                   cwd=ROOT, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--trial", default="subject01_walk1")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_run_"))
    print(f"{os.cpu_count()} CPU(s); load average before: %.2f %.2f %.2f" % os.getloadavg())
    one_run(args.trial, work / "warm", [])  # compiled-code and import caches, as after installation
    full, bare = [], []
    for k in range(args.rounds):  # alternate, so that a change of load hits both alike
        full.append(one_run(args.trial, work / f"full{k}", []))
        bare.append(one_run(args.trial, work / f"bare{k}", ["--no-plots", "--no-html"]))
    shutil.rmtree(work, ignore_errors=True)
    for label, values in (("unloader run (plots + page)", full), ("unloader run --no-plots --no-html", bare)):
        print(f"{label:36s} median {np.median(values):.2f} s  (min {min(values):.2f}, max {max(values):.2f}, n={len(values)})")
    median = float(np.median(full))
    print(f"plots + page add {median - float(np.median(bare)):.2f} s (median difference)")
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())
    print(f"checked: median {median:.2f} s ≤ goal {GOAL_S:.1f} s: {median <= GOAL_S} (ratio to goal {median / GOAL_S:.2f})")
    if median > GOAL_S:
        print(f"BELOW GOAL: unloader run takes {median:.2f} s > {GOAL_S} s")
        sys.exit(1)


if __name__ == "__main__":
    main()
