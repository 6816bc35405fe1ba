"""Local workers start warm: the compiled kernels are loaded once, in the batch's process, before
the workers are forked (pipeline.scheduling), and that changes no result."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# In a fresh interpreter: one trial (fills numba's cache if it is empty), then in a second fresh
# interpreter the preload, then the same trial; the second prints what the preload loaded and what
# the trial had to load or compile on top.
_TRIAL = """
import json, sys
from pathlib import Path
from pipeline.config import default_config
from pipeline.job import compute_and_write, shipped_spec
from pipeline import scheduling
preload = sys.argv[2] == "preload"
loaded = scheduling.load_compiled_kernels() if preload else 0
kernels = scheduling._trial_kernels()
before = [len(k.signatures) for k in kernels]
compute_and_write(shipped_spec("subject01_walk1"), default_config(), Path(sys.argv[1]))
after = [len(k.signatures) for k in kernels]
misses = sum(sum(k.stats.cache_misses.values()) for k in kernels)
print(json.dumps({"loaded": loaded, "before": before, "after": after, "cache_misses": misses}))
"""


def _run(out: Path, mode: str, **env) -> dict:
    result = subprocess.run([sys.executable, "-c", _TRIAL, str(out), mode], capture_output=True, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT), **env}, cwd=out, check=True, timeout=600)
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_preloaded_kernels_are_all_a_trial_calls_and_none_is_compiled(tmp_path):
    from pipeline.control.compiled import available

    if not available():
        pytest.skip("needs numba")
    _run(tmp_path, "plain")  # numba's cache holds this tree's kernels from here on
    warm = _run(tmp_path, "preload")
    assert warm["loaded"] >= 5  # the contact arms' descent, the closed loop, the settling loops, the number parser
    assert warm["after"] == warm["before"]  # the trial called nothing the preload had not loaded
    assert warm["cache_misses"] == 0  # loaded from the cache, never compiled


def test_without_numba_nothing_is_preloaded(tmp_path):
    assert _run(tmp_path, "preload", UNLOADER_NUMBA="0")["loaded"] == 0


def test_forked_workers_give_the_results_of_one_process(tmp_path):
    """A batch of two warm forked workers and the same trials computed in this process: the same summary."""
    from batch_helpers import comparable

    from pipeline import batch
    from pipeline.config import default_config
    from pipeline.job import run_spec, shipped_spec

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the kernels are preloaded only for forked workers")
    specs = [shipped_spec(name) for name in ("subject01_walk1", "lenhart2015_overground17")]
    config = default_config()
    report = batch.run_batch(specs, config, tmp_path / "batch", jobs=2, progress=False)
    alone = [run_spec(spec, config, tmp_path / "alone") for spec in specs]
    assert [s.status for s in report.summaries] == ["done", "done"]
    assert [comparable(s) for s in report.summaries] == [comparable(s) for s in alone]


_FAULTS = """
import resource, sys
import numpy as np
from pipeline.scheduling import _keep_freed_memory
if sys.argv[1] == "keep":
    _keep_freed_memory()
start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(100):  # a trial's temporaries: arrays of a few MB made and freed again and again
    a = np.ones(1_000_000)
    b = a * 2.0
    del a, b
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start)
"""


def test_a_worker_keeps_the_memory_it_freed_for_the_next_arrays():
    import platform

    if platform.libc_ver()[0] != "glibc":
        pytest.skip("mallopt is glibc's")

    def faults(mode: str) -> int:
        result = subprocess.run([sys.executable, "-c", _FAULTS, mode], capture_output=True, text=True, check=True,
                                env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
        return int(result.stdout.strip().splitlines()[-1])

    default, kept = faults("default"), faults("keep")
    assert default > 50_000  # each 8-MB array mapped and faulted in anew (2,000 pages each)
    assert kept < default / 10
