"""SIGTERM is handled like Ctrl-C (message, summary, cleanup, exit 143) in ``run``, ``batch``
and ``view``; every network wait on a ``--scheduler`` endpoint is bounded; results files that
are not what they claim are refused.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hostile_helpers import (
    REFUSAL_TIMEOUT_S,
    REPO,
    assert_refused,
    copy_trial,
    own_trial_args,
    run_inprocess,
    snapshot,
)
from pipeline.files import STAGING_PREFIX

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals and FIFOs")
SIGTERM_EXIT_BOUND_S = 20.0  # from SIGTERM to exit, including the workers' stop and the summary


def _start(*args, log: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    handle = open(log, "w")  # a file, not a pipe: nothing can block on a full pipe
    return subprocess.Popen([sys.executable, "-m", "pipeline", *map(str, args)], stdout=handle, stderr=subprocess.STDOUT,
                            env=env, stdin=subprocess.DEVNULL)


def _wait_for(condition, process: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert process.poll() is None, f"ended early with status {process.returncode}"
        assert time.monotonic() < deadline, "the condition never came true"
        time.sleep(0.02)


def _terminate(process: subprocess.Popen) -> int:
    process.send_signal(signal.SIGTERM)
    try:
        return process.wait(timeout=SIGTERM_EXIT_BOUND_S)
    except subprocess.TimeoutExpired:
        process.kill()
        raise AssertionError(f"no exit within {SIGTERM_EXIT_BOUND_S} s of SIGTERM") from None


@pytest.mark.parametrize("delay_s", [0.1, 0.5])  # 0.1 s: during the imports of the contact stage (trimesh)
def test_sigterm_of_run_cleans_up_and_keeps_the_previous_set(tmp_path, delay_s):
    from pipeline.cli import main

    trial, out = copy_trial(tmp_path / "trial"), tmp_path / "out"
    assert main([str(a) for a in own_trial_args(trial, out)]) == 0
    before = snapshot(out)
    config = tmp_path / "other.toml"
    # another result set, and a longer one (12 simulated cycles), so that 0.5 s after its staging
    # folder appears it is still computing however fast the machine (3 cycles end first sometimes)
    config.write_text("[contact]\noa_fraction = 0.6\n\n[control]\nn_cycles = 12\n")
    process = _start(*own_trial_args(trial, out, "-c", config), log=tmp_path / "run.log")
    _wait_for(lambda: any(out.glob(f"{STAGING_PREFIX}*")), process)  # computing, its staging folder made
    time.sleep(delay_s)
    assert _terminate(process) == 143
    text = (tmp_path / "run.log").read_text()
    assert "Traceback" not in text and "terminated" in text, text
    assert snapshot(out) == before
    assert not list(out.glob(f"{STAGING_PREFIX}*")) and not list(out.rglob("*.partial"))


def test_sigterm_of_batch_writes_the_summary_and_exits_143(tmp_path):
    from pipeline import batch

    folder = copy_trial(tmp_path / "trial")
    rows = [f"s{i:02d},walk1,trial/subject01_walk1_ik.mot,trial/subject01_walk1_grf.xml,{60 + i},1.8" for i in range(6)]
    manifest = tmp_path / "m.csv"
    manifest.write_text("subject,trial,kinematics,external_loads,mass,height\n" + "\n".join(rows) + "\n")
    assert folder.parent == tmp_path
    out = tmp_path / "out"
    process = _start("-q", "batch", manifest, "-o", out, "-j", "1", "--no-plots", log=tmp_path / "batch.log")
    _wait_for(lambda: any(out.glob("*/*.h5")), process, timeout_s=90)
    assert _terminate(process) == 143
    text = (tmp_path / "batch.log").read_text()
    assert "Traceback" not in text and "terminated" in text, text
    summary = {(r["subject"], r["status"]) for r in batch.read_summary_csv(out / batch.SUMMARY_NAME)}
    statuses = {status for _, status in summary}
    assert "done" in statuses and "interrupted" in statuses, summary
    assert not list(out.rglob("*.partial"))


def test_sigterm_of_view_stops_the_meshcat_server(tmp_path, good_results):
    psutil = pytest.importorskip("psutil")
    pytest.importorskip("meshcat")
    process = _start("view", good_results, log=tmp_path / "view.log")
    log = tmp_path / "view.log"
    _wait_for(lambda: "viewer at http" in log.read_text(), process, timeout_s=60)
    children = [c.pid for c in psutil.Process(process.pid).children(recursive=True)]
    assert children, "the live viewer started no server process"
    assert _terminate(process) == 143
    deadline = time.monotonic() + 5
    alive = lambda: [p for p in children if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]  # noqa: E731
    while alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    left = alive()
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == [], "the meshcat server outlived the viewer"
    assert "Traceback" not in log.read_text()


# ------------------------------------------------------------------ the Dask scheduler endpoint

def _endpoint(reply: bytes | None) -> tuple[int, socket.socket]:
    """A TCP endpoint that accepts and then sends ``reply`` (None: never answers)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()

    def serve():
        while True:
            try:
                connection, _ = server.accept()
            except OSError:
                return
            if reply is not None:
                connection.sendall(reply)
            threading.Timer(30, connection.close).start()

    threading.Thread(target=serve, daemon=True).start()
    return server.getsockname()[1], server


@pytest.mark.parametrize("reply, fragment", [
    (None, "did not answer within"),
    (b"HTTP/1.1 200 OK\r\n\r\nhello", "does not speak the Dask protocol"),
    (b"\xff" * 8, "does not speak the Dask protocol"),  # claims 16 EiB: must not be allocated
    (b"", "closed the connection"),
], ids=["silent", "http", "huge length", "closes"])
def test_scheduler_endpoint_waits_are_bounded(reply, fragment, tmp_path, capsys, monkeypatch):
    from pipeline import scheduling

    monkeypatch.setattr(scheduling, "SCHEDULER_TIMEOUT", "2s")
    port, server = _endpoint(reply)
    if reply == b"":
        port, server = _closing_endpoint()
    copy_trial(tmp_path / "trial")
    manifest = tmp_path / "m.csv"
    manifest.write_text("subject,trial,kinematics,external_loads,mass,height\n"
                        "s01,walk1,trial/subject01_walk1_ik.mot,trial/subject01_walk1_grf.xml,70,1.8\n")
    started = time.monotonic()
    try:
        outcome = run_inprocess(capsys, "-q", "batch", manifest, "-o", tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{port}")
    finally:
        server.close()
    assert time.monotonic() - started < 2 * 2 + 5, "the wait was not bounded by the scheduler timeout"
    assert_refused(outcome, fragment)


def _closing_endpoint() -> tuple[int, socket.socket]:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()

    def serve():
        while True:
            try:
                server.accept()[0].close()
            except OSError:
                return

    threading.Thread(target=serve, daemon=True).start()
    return server.getsockname()[1], server


@pytest.mark.parametrize("address", ["http://127.0.0.1:8786", "tcp://:8786", "tcp://h:99999", "h;rm -rf /:1", "tcp://h:1/x", ""])
def test_scheduler_address_is_checked(address, tmp_path, capsys):
    copy_trial(tmp_path / "trial")
    manifest = tmp_path / "m.csv"
    manifest.write_text("subject,trial,kinematics,external_loads,mass,height\n"
                        "s01,walk1,trial/subject01_walk1_ik.mot,trial/subject01_walk1_grf.xml,70,1.8\n")
    outcome = run_inprocess(capsys, "-q", "batch", manifest, "-o", tmp_path / "out", "--scheduler", address or " ")
    assert_refused(outcome, "--scheduler")


# ------------------------------------------------------------------ results files

def _results_copy(good_results: Path, tmp_path: Path, edit) -> Path:
    import h5py

    path = tmp_path / "r.h5"
    shutil.copy(good_results, path)
    with h5py.File(path, "r+") as h5:
        edit(h5)
    return path


def _nan_times(h5):
    for group in ("ingest", "contact", "control"):
        data = h5[group]["time"][()]
        data[len(data) // 2] = float("nan")
        h5[group]["time"][...] = data


def _string_times(h5):
    for group in ("ingest", "contact", "control"):
        n = h5[group]["time"].shape[0]
        del h5[group]["time"]
        h5[group].create_dataset("time", data=["t"] * n)


def _no_stage(h5):
    del h5["contact"]


RESULTS_CASES = {
    "NaN times": (_nan_times, ["r.h5"]),
    "string times": (_string_times, ["r.h5"]),
    "stage missing": (_no_stage, ["r.h5"]),
}


@pytest.mark.parametrize("case", RESULTS_CASES)
@pytest.mark.parametrize("command", ["plot", "view-html"])
def test_damaged_results_file_refused(case, command, tmp_path, capsys, good_results):
    edit, fragments = RESULTS_CASES[case]
    path = _results_copy(good_results, tmp_path, edit)
    args = ["plot", path, "-o", tmp_path / "plots"] if command == "plot" else ["view", path, "--html", tmp_path / "p.html"]
    assert_refused(run_inprocess(capsys, *args), *fragments)
    assert not (tmp_path / "p.html").exists()


@pytest.mark.parametrize("make", [
    lambda d: (d / "r.h5").write_text("not hdf5") and d / "r.h5",
    lambda d: Path("/dev/zero"),
    lambda d: d,
], ids=["text file", "device", "directory"])
@pytest.mark.parametrize("command", ["plot", "view-html"])
def test_not_a_results_file_refused(make, command, tmp_path, capsys):
    path = make(tmp_path)
    args = ["plot", path, "-o", tmp_path / "plots"] if command == "plot" else ["view", path, "--html", tmp_path / "p.html"]
    assert_refused(run_inprocess(capsys, *args), str(path))
    assert REFUSAL_TIMEOUT_S  # decided at once: no computing happens


@pytest.mark.parametrize("swallower", ["/site-packages/llvmlite/binding/executionengine.py", "/site-packages/trimesh/__init__.py"])
def test_a_signal_inside_code_that_swallows_it_is_delivered_again_after_it(monkeypatch, swallower):
    """SIGTERM or Ctrl-C while llvmlite calls back into Python (numba writing its kernel cache: an
    exception there is printed as "Exception ignored ... Traceback" and lost) or while trimesh's
    package imports its subpackages under ``except BaseException`` (the run went on and published
    its results): the handler sends the signal again once that code has returned; elsewhere it raises."""
    import signal
    import sys as _sys

    from pipeline import cli

    namespace = {"sys": _sys}
    exec(compile("def callback():\n    return sys._getframe()\n", swallower, "exec"), namespace)
    inside, outside = namespace["callback"](), _sys._getframe()
    sent = []
    monkeypatch.setattr(cli, "_redeliver_later", lambda signum, delay_s=0.05: sent.append(signum))
    monkeypatch.setattr(cli, "_terminated", False)
    cli._raise_terminated(signal.SIGTERM, inside)
    cli._raise_interrupted(signal.SIGINT, inside)
    assert sent == [signal.SIGTERM, signal.SIGINT] and cli._terminated
    with pytest.raises(cli.Terminated):
        cli._raise_terminated(signal.SIGTERM, outside)
    with pytest.raises(KeyboardInterrupt):
        cli._raise_interrupted(signal.SIGINT, outside)
