"""Reading and writing a storage file's numbers (pipeline/opensim/fast_text.py) against Python's own.

The inputs are those of ``bench_dynamics``' long trial: the shipped trial repeated to 10,000
kinematic frames, written as OpenSim reads them (``ik.mot``: 10,000 rows of 24 numbers;
``grf.mot``: its 600 Hz ground reactions, 100,000 rows of 19), and a 10,000 x 31 table of
generalized forces (``unloader id``'s output for that trial). Timed in one process, rounds
alternating (medians [min-max] of ``--rounds``):

- **read**: the compiled kernel (``parse_block``, one thread) against the baseline the kernel
  replaced, pandas' C parser (``read_csv(engine="c", float_precision="round_trip")``: the
  same doubles); every value compared bit for bit;
- **write**: the compiled writer (``format_block``, one thread) against ``repr``'s text of every
  number (one %-format over the block, as the writer without numba does); the texts compared
  byte for byte;
- the two-thread figures (a large block on an idle machine) for information.

Goals (ratios, the baseline over ours, one thread): read ≥ 2x pandas, write ≥ 10x repr (this round:
2.0-3.6x and 14.6x; the kernels before it, same machine: 1.4x pandas on the GRF file, 4-5x repr). Two
threads pay only when the other CPU is idle (:func:`pipeline.opensim.fast_text.threads_for`: 62 -> 28 ms on
the GRF file at load 1.4; slower than one at load 1.8). Exits non-zero below
a goal. The machine is shared: the load average is printed at the start and at the end.

    python benchmarks/bench_storage_text.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from pipeline.opensim import fast_text  # noqa: E402
from pipeline.opensim.storage import _head_of_bytes, read_storage  # noqa: E402

GOALS = {"read": 2.0, "write": 10.0}  # what this round's kernels reach on a quiet machine: regressions show


def pandas_block(body: bytes) -> np.ndarray:
    import pandas as pd

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frame = pd.read_csv(io.BytesIO(body), sep="\t", header=None, engine="c", float_precision="round_trip",
                            dtype=float)
    return frame.to_numpy(dtype=float)


def repr_block(values: np.ndarray) -> bytes:
    row = "\t".join(["%r"] * values.shape[1])
    return ("\n".join([row] * len(values)) % tuple(values.ravel().tolist()) + "\n").encode("ascii")


def timed(fns: dict, rounds: int) -> dict[str, tuple[float, float, float]]:
    for fn in fns.values():
        fn()
    times = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: (float(np.median(t)), min(t), max(t)) for name, t in times.items()}


def with_threads(threads: int, fn):
    def run():
        saved, fast_text.THREADS = fast_text.THREADS, threads
        try:
            return fn()
        finally:
            fast_text.THREADS = saved

    return run


def print_rates(title: str, stats: dict, numbers: int) -> None:
    """Medians [min-max] of each timed way, and its cost per number."""
    print(f"\n{title}")
    for name, (median, low, high) in stats.items():
        print(f"  {name:16s} {1e3 * median:8.2f} ms [{1e3 * low:.2f}-{1e3 * high:.2f}]  {1e9 * median / numbers:6.1f} ns/number")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    if not fast_text.available():
        print("numba not available (or UNLOADER_NUMBA=0): nothing to measure")
        return
    import bench_dynamics as bd

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    missed = []
    with tempfile.TemporaryDirectory() as tmp:
        ik, _ = bd.write_opensim_inputs(bd.long_trial(bd.shipped_trial(), 10_000), Path(tmp))
        for path in (ik, Path(tmp) / "grf.mot"):
            raw = path.read_bytes()
            lines, offset = _head_of_bytes(raw)
            n_columns = len(lines[-1].split("\t"))
            kernel = lambda raw=raw, o=offset, n=n_columns: fast_text.parse_block(raw, n, "\t", o)  # noqa: E731
            ours = with_threads(1, kernel)
            time_, data, _ = ours()
            expected = pandas_block(raw[offset:])
            assert np.array_equal(np.column_stack([time_, data]).view(np.int64), expected.view(np.int64))
            assert np.array_equal(np.column_stack(with_threads(2, kernel)()[:2]).view(np.int64), expected.view(np.int64))
            stats = timed({"ours": ours, "ours, 2 threads": with_threads(2, kernel),
                           "pandas": lambda raw=raw, o=offset: pandas_block(raw[o:])}, args.rounds)
            print_rates(f"read {path.name}: {expected.shape[0]} rows x {n_columns}, {len(raw) / 1e6:.1f} MB", stats,
                        expected.size)
            ratio = stats["pandas"][0] / stats["ours"][0]
            print(f"  pandas / ours = {ratio:.1f}x (goal >= {GOALS['read']:g}x)")
            if ratio < GOALS["read"]:
                missed.append(f"read {path.name} {ratio:.1f}x")
        forces = read_storage(ik).data  # a 10,000-row table of gait-sized numbers
        values = np.column_stack([np.arange(10_000) / 100.0, forces, forces[:, :6] * 123.456])
        ours = with_threads(1, lambda: fast_text.format_block(values))
        both = with_threads(2, lambda: fast_text.format_block(values))
        assert ours() == both() == repr_block(values)
        stats = timed({"ours": ours, "ours, 2 threads": both, "repr": lambda: repr_block(values)},
                      args.rounds)
        print_rates(f"write {values.shape[0]} rows x {values.shape[1]}", stats, values.size)
        ratio = stats["repr"][0] / stats["ours"][0]
        print(f"  repr / ours = {ratio:.1f}x (goal >= {GOALS['write']:g}x)")
        if ratio < GOALS["write"]:
            missed.append(f"write {ratio:.1f}x")
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")
    if missed:
        print("BELOW GOAL: " + "; ".join(missed))
        sys.exit(1)


if __name__ == "__main__":
    main()
