"""``unloader batch`` killed at any moment: SIGKILL loses no finished result and leaves no
corrupt file; the rerun skips the finished trials by input key and completes the others;
Ctrl-C (SIGINT to the process group) stops promptly, without a traceback, exit status 130."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from batch_cohort import BROKEN_TRIALS, GOOD_TRIALS, cli_command, make_cohort
from batch_helpers import is_complete_result, temporary_files
from pipeline import batch
from pipeline.job import input_key, result_path, stored_input_key

psutil = pytest.importorskip("psutil")  # a dependency of dask.distributed

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")


def _wait_for_first_result(out: Path, process: subprocess.Popen, timeout_s: float = 60.0) -> list[Path]:
    """Poll until a results file exists (the batch is then part-way), return the files."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = sorted(out.glob("*/*.h5"))
        if found:
            return found
        assert process.poll() is None, f"the batch ended early, status {process.returncode}"
        time.sleep(0.02)
    raise AssertionError("no results file appeared")


def _stamps(paths) -> dict:
    return {path: (path.stat().st_ino, path.stat().st_mtime_ns) for path in paths}


def _alive(pids) -> list[int]:
    alive = []
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                alive.append(pid)
        except psutil.NoSuchProcess:
            pass
    return alive


def _wait_gone(pids, timeout_s: float = 5.0) -> list[int]:
    """The pids still alive after ``timeout_s`` (SIGKILLed then, so a failing test leaves
    no orphans behind)."""
    deadline = time.monotonic() + timeout_s
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = _alive(pids)
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    return alive


def test_sigkilled_batch_resumes_without_losing_results(tmp_path, config):
    import shutil

    cohort, out = make_cohort(tmp_path / "cohort"), tmp_path / "out"
    good = list(GOOD_TRIALS)
    for n in range(5, 11):  # six more good trials: killed after the first result, some are still to run
        shutil.copytree(cohort / good[0][0], cohort / f"s{n:02d}")
        good.append((f"s{n:02d}", "walk1"))
    command = cli_command("-q", "batch", cohort, "-o", out, "-j", "2", "--no-plots")
    with open(tmp_path / "killed.log", "w") as output:  # a file, not a pipe: orphans could hold a pipe open
        process = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT)
        _wait_for_first_result(out, process)
        workers = [child.pid for child in psutil.Process(process.pid).children()]
        process.kill()  # SIGKILL: no handler runs in the batch
        process.wait(timeout=10)
    assert _wait_gone(workers) == [], "the workers of a killed batch must exit, not keep computing"

    finished = sorted(out.glob("*/*.h5"))
    assert finished and all(is_complete_result(path) for path in finished)
    assert len(finished) < len(good), "killed too late to test resuming"
    before = _stamps(finished)

    rerun = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 1, rerun.stderr  # the broken trials fail: exit status 1
    rows = {(r["subject"], r["trial"]): r for r in batch.read_summary_csv(out / batch.SUMMARY_NAME)}
    finished_keys = {(p.parent.name, p.stem) for p in finished}
    assert {key: rows[key]["status"] for key in good + BROKEN_TRIALS} == {
        **{key: ("skipped" if key in finished_keys else "done") for key in good},
        **dict.fromkeys(BROKEN_TRIALS, "failed"),
    }
    assert _stamps(finished) == before  # skipped: not rewritten
    for spec in batch.discover_cohort(cohort):
        if (spec.subject, spec.trial) in good:
            assert stored_input_key(result_path(out, spec)) == input_key(spec, config)
    assert temporary_files(out) == []
    assert "FAILED   s04/walk1" in rerun.stdout and "FAILED   s04/walk2" in rerun.stdout


def test_ctrl_c_stops_promptly_with_exit_status_130(tmp_path):
    import shutil

    cohort, out = make_cohort(tmp_path / "cohort", broken=False), tmp_path / "out"
    first = sorted(p for p in cohort.iterdir() if p.is_dir())[0]
    for n in range(5, 17):  # a trial takes ~0.2 s now: enough still to run when the first result is there
        shutil.copytree(first, cohort / f"s{n:02d}")
    command = cli_command("batch", cohort, "-o", out, "-j", "2", "--no-plots")
    with open(tmp_path / "stderr.log", "w") as errors:
        # SIGINT at its default, as a terminal's foreground job has it, whatever this test process inherited
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=errors, start_new_session=True,
                                   preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        _wait_for_first_result(out, process)
        workers = [child.pid for child in psutil.Process(process.pid).children()]
        sent = time.monotonic()
        os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole group
        process.wait(timeout=30)
        stopped_after_s = time.monotonic() - sent
    stderr = (tmp_path / "stderr.log").read_text()

    assert process.returncode == 130, stderr
    assert stopped_after_s < 5.0  # the batch must not wait for the queue (12 trials still to run)
    assert "Traceback" not in stderr
    assert "interrupted:" in stderr and "rerun the same command" in stderr
    assert _wait_gone(workers) == []
    assert temporary_files(out) == []
    finished = sorted(out.glob("*/*.h5"))
    assert all(is_complete_result(path) for path in finished)
    statuses = {r["status"] for r in batch.read_summary_csv(out / batch.SUMMARY_NAME)}
    assert "done" in statuses and statuses <= {"done", "interrupted"}
