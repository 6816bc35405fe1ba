"""Special files, oversized files, absurd configuration values and malformed manifests.

Each case builds its input under ``tmp_path`` and runs a command that must refuse it before
any heavy work: exit 2, one error line naming the file (or option) and the problem, no
traceback, nothing written. FIFO cases run as subprocesses with a timeout: a reader that
opened the FIFO would block forever, the timeout turns that into a failure.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from hostile_helpers import (
    REFUSAL_TIMEOUT_S,
    assert_refused,
    copy_trial,
    is_root,
    own_trial_args,
    run_inprocess,
    run_subprocess,
    snapshot,
)
from pipeline.errors import MAX_INPUT_BYTES, MAX_TEXT_CONFIG_BYTES


def sparse(path: Path, size: int) -> Path:
    """A file of ``size`` bytes that takes no disk space (a hole)."""
    with open(path, "wb") as handle:
        handle.truncate(size)
    return path


def toml(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------ configuration files

CONFIG_CASES = {
    "character device": (lambda d: Path("/dev/zero"), ["/dev/zero", "character device"]),
    "directory": (lambda d: d, ["is a directory"]),
    "missing": (lambda d: d / "none.toml", ["none.toml", "file not found"]),
    "symlink loop": (lambda d: (os.symlink("loop.toml", d / "loop.toml"), d / "loop.toml")[1], ["loop.toml", "cannot read"]),
    "oversized": (lambda d: sparse(d / "big.toml", MAX_TEXT_CONFIG_BYTES + 1), ["big.toml", "larger than"]),
    "nested arrays 100k deep": (lambda d: toml(d, "a = " + "[" * 100_000 + "]" * 100_000), ["c.toml", "nested too deep"]),
    "nested inline tables": (lambda d: toml(d, "a = " + "{b = " * 5000 + "1" + "}" * 5000), ["c.toml", "nested too deep"]),
    "filter order 1e6": (lambda d: toml(d, '[dynamics.filter]\nmethod = "filtfilt"\norder = 1000000\n'), ["c.toml", "filter order"]),
    "n_cycles 1e5": (lambda d: toml(d, "[control]\nn_cycles = 100000\n"), ["c.toml", "n_cycles"]),
    "n_cycles int64 max": (lambda d: toml(d, "[control]\nn_cycles = 9223372036854775807\n"), ["c.toml", "too large"]),
    "sample rate 1e12": (lambda d: toml(d, "[control]\nsample_rate_hz = 1e12\n"), ["c.toml", "sample_rate_hz"]),
    "search tolerance 1e-300": (lambda d: toml(d, "[unloading]\nsearch_tol_deg = 1e-300\n"), ["c.toml", "search_tol_deg"]),
    "mass 1e308": (lambda d: toml(d, "[contact]\nfemur_mass_kg = 1e308\n"), ["c.toml", "femur_mass_kg"]),
    "infinite cutoff": (lambda d: toml(d, "[dynamics.filter]\ncutoff_hz = inf\n"), ["c.toml", "finite"]),
    "negative infinite stiffness": (lambda d: toml(d, "[contact]\nK1 = -inf\n"), ["c.toml", "K1"]),
    "nan bandwidth": (lambda d: toml(d, "[control]\nbandwidth_hz = nan\n"), ["c.toml", "nan"]),
    "table for a number": (lambda d: toml(d, "[control]\nn_cycles = {a = 1}\n"), ["c.toml", "n_cycles"]),
    "NUL byte": (lambda d: (d / "c.toml").write_bytes(b"[control]\x00\n") and d / "c.toml", ["c.toml", "TOML"]),
    "latin-1": (lambda d: (d / "c.toml").write_bytes("# caf\xe9\n".encode("latin-1")) and d / "c.toml", ["c.toml", "UTF-8"]),
}


@pytest.mark.parametrize("case", CONFIG_CASES)
def test_config_file_refused(case, tmp_path, capsys):
    make, fragments = CONFIG_CASES[case]
    path = make(tmp_path)
    before = snapshot(tmp_path)
    assert_refused(run_inprocess(capsys, "config", "-c", path), *fragments)
    assert snapshot(tmp_path) == before


def test_config_with_an_excel_byte_order_mark_is_read(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_bytes(b"\xef\xbb\xbf[control]\nn_cycles = 2\n")
    outcome = run_inprocess(capsys, "config", "-c", path, "--bare")
    assert outcome.status == 0 and "n_cycles = 2" in outcome.stdout


@pytest.mark.parametrize("command", ["config", "inspect", "batch", "kinematics", "run"])
def test_fifo_is_refused_without_blocking(command, tmp_path):
    fifo = tmp_path / "pipe.mot"
    os.mkfifo(fifo)
    args = {
        "config": ["config", "-c", fifo],
        "inspect": ["inspect", fifo],
        "batch": ["batch", fifo, "-o", tmp_path / "out"],
        "kinematics": ["kinematics", "subject01", fifo, "-o", tmp_path / "o.csv"],
        "run": own_trial_args(copy_trial(tmp_path / "t"), tmp_path / "out", "--joint-reaction", fifo),
    }[command]
    started = time.monotonic()
    assert_refused(run_subprocess(*args, timeout=REFUSAL_TIMEOUT_S), "pipe.mot", "FIFO")
    assert time.monotonic() - started < REFUSAL_TIMEOUT_S


# ------------------------------------------------------------------ run: inputs and outputs

def forbid_computing(monkeypatch) -> None:
    """Make any computing fail the test: a refusal must come before it."""
    import pipeline.job

    def computing(*args, **kwargs):
        raise AssertionError("the trial was computed before the refusal")

    monkeypatch.setattr(pipeline.job, "compute_stages", computing)


def _run_case(name: str, d: Path) -> tuple[list, list[str]]:
    trial = copy_trial(d / "trial")
    out = d / "out"
    cases = {
        "mass 1e308": lambda: (own_trial_args(trial, out, mass="1e308"), ["mass", "outside"]),
        "mass nan": lambda: (own_trial_args(trial, out, mass="nan"), ["mass"]),
        "mass negative": lambda: (own_trial_args(trial, out, mass="-5"), ["mass"]),
        "height inf": lambda: (own_trial_args(trial, out, height="inf"), ["height"]),
        "kinematics is /dev/zero": lambda: (own_trial_args(trial, out, kinematics="/dev/zero"), ["/dev/zero", "character device"]),
        "loads is a directory": lambda: (own_trial_args(trial, out, loads=trial), ["is a directory"]),
        "kinematics over the size limit": lambda: (
            own_trial_args(trial, out, kinematics=sparse(d / "huge_ik.mot", MAX_INPUT_BYTES + 1)), ["huge_ik.mot", "larger than"],
        ),
        "output is a file": lambda: (own_trial_args(trial, (d / "file").write_text("x") and d / "file"), ["file", "not a directory"]),
        "model file missing": lambda: (own_trial_args(trial, out, "--model", d / "none.osim"), ["none.osim", "file not found"]),
        "model is /dev/null": lambda: (own_trial_args(trial, out, "--model", "/dev/null"), ["/dev/null", "character device, not a model file"]),
        "model is a directory": lambda: (own_trial_args(trial, out, "--model", trial), ["is a directory, not a model file"]),
        "subject name is only dots": lambda: (own_trial_args(trial, out, "--subject", "../.."), ["subject", "no usable file name"]),
        "trial name is only slashes": lambda: (own_trial_args(trial, out, "--name", "///"), ["trial", "no usable file name"]),
    }
    return cases[name]()


RUN_CASES = ["mass 1e308", "mass nan", "mass negative", "height inf", "kinematics is /dev/zero", "loads is a directory",
             "kinematics over the size limit", "output is a file", "model file missing", "model is /dev/null",
             "model is a directory", "subject name is only dots",
             "trial name is only slashes"]


@pytest.mark.parametrize("case", RUN_CASES)
def test_run_refuses_before_computing(case, tmp_path, capsys, monkeypatch):
    args, fragments = _run_case(case, tmp_path)
    before = snapshot(tmp_path)
    forbid_computing(monkeypatch)
    assert_refused(run_inprocess(capsys, *args), *fragments)
    after = snapshot(tmp_path)
    assert {k: v for k, v in after.items() if not k.startswith("out")} == {k: v for k, v in before.items() if not k.startswith("out")}
    assert not list((tmp_path / "out").rglob("*.h5")) if (tmp_path / "out").exists() else True


@pytest.mark.skipif(is_root(), reason="root writes into read-only folders: needs a non-root user")
def test_read_only_output_is_refused_before_computing(tmp_path, capsys, monkeypatch):
    trial, out = copy_trial(tmp_path / "trial"), tmp_path / "out"
    out.mkdir()
    out.chmod(0o555)
    forbid_computing(monkeypatch)
    try:
        assert_refused(run_inprocess(capsys, *own_trial_args(trial, out)), "out", "cannot write")
    finally:
        out.chmod(0o755)


@pytest.mark.parametrize("code", ["EROFS", "ENOSPC", "EACCES"])
def test_unwritable_output_is_refused_before_computing_simulated(code, tmp_path, capsys, monkeypatch):
    """The same refusal as a user without root sees (simulated, so it runs as root too)."""
    import errno

    import pipeline.files

    def refused(*args, **kwargs):
        raise OSError(getattr(errno, code), os.strerror(getattr(errno, code)))

    monkeypatch.setattr(pipeline.files.tempfile, "mkstemp", refused)
    forbid_computing(monkeypatch)
    trial, out = copy_trial(tmp_path / "trial"), tmp_path / "out"
    assert_refused(run_inprocess(capsys, *own_trial_args(trial, out)), "out", "cannot write", os.strerror(getattr(errno, code)))


# ------------------------------------------------------------------ batch manifests

def _csv(d: Path, rows: str, header: str = "subject,trial,kinematics,external_loads,mass,height", bom: bool = False) -> Path:
    copy_trial(d)
    path = d / "m.csv"
    text = header + "\n" + rows + "\n"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return path


ROW = "s01,walk1,subject01_walk1_ik.mot,subject01_walk1_grf.xml"
TOML_ROW = 'subject = "s01"\ntrial = "walk1"\nkinematics = "subject01_walk1_ik.mot"\nexternal_loads = "subject01_walk1_grf.xml"\n'

MANIFEST_CASES = {
    "csv mass is a word": (lambda d: _csv(d, ROW + ",heavy,1.8"), ["m.csv:2", "'mass' must be a number"]),
    "csv mass 1e308": (lambda d: _csv(d, ROW + ",1e308,1.8"), ["m.csv:2", "mass", "outside"]),
    "csv mass nan": (lambda d: _csv(d, ROW + ",nan,1.8"), ["m.csv:2", "finite"]),
    "csv side x": (lambda d: _csv(d, ROW + ",70,1.8,x", header="subject,trial,kinematics,external_loads,mass,height,side"), ["m.csv:2", "side"]),
    "csv more cells than columns": (lambda d: _csv(d, ROW + ",70,1.8,extra"), ["m.csv:2", "more cells"]),
    "csv subject is dots": (lambda d: _csv(d, "..,walk1,subject01_walk1_ik.mot,subject01_walk1_grf.xml,70,1.8"), ["subject name '..'"]),
    "csv hidden trial name": (lambda d: _csv(d, "s01,.hidden,subject01_walk1_ik.mot,subject01_walk1_grf.xml,70,1.8"), [".hidden"]),
    "csv listed twice by case": (lambda d: _csv(d, ROW + ",70,1.8\nS01,walk1,subject01_walk1_ik.mot,subject01_walk1_grf.xml,70,1.8"), ["listed twice"]),
    "toml trial not a table": (lambda d: toml(d, "trial = 5\n", "m.toml"), ["m.toml", "array of tables"]),
    "toml mass a word": (lambda d: toml(d, '[[trial]]\n' + TOML_ROW + 'mass = "heavy"\nheight = 1.8\n', "m.toml"), ["m.toml", "'mass' must be a number"]),
    "toml mass a list": (lambda d: toml(d, '[[trial]]\n' + TOML_ROW + "mass = [1]\nheight = 1.8\n", "m.toml"), ["m.toml", "'mass' must be a number"]),
    "toml subject a table": (lambda d: toml(d, '[[trial]]\n' + TOML_ROW.replace('"s01"', "{a = 1}") + "mass = 70\nheight = 1.8\n", "m.toml"), ["m.toml", "'subject' must be text"]),
    "toml side middle": (lambda d: toml(d, '[[trial]]\n' + TOML_ROW + 'mass = 70\nheight = 1.8\nside = "middle"\n', "m.toml"), ["m.toml", "side"]),
    "toml kinematics a bool": (lambda d: toml(d, '[[trial]]\n' + TOML_ROW.replace('"subject01_walk1_ik.mot"', "true") + "mass = 70\nheight = 1.8\n", "m.toml"), ["m.toml", "'kinematics' must be text"]),
    "toml oa_fraction 7": (lambda d: toml(d, '[[trial]]\n' + TOML_ROW + "mass = 70\nheight = 1.8\noa_fraction = 7\n", "m.toml"), ["m.toml", "oa_fraction"]),
    "manifest is /dev/zero": (lambda d: Path("/dev/zero"), ["/dev/zero", "character device"]),
    "manifest over the size limit": (lambda d: sparse(d / "big.csv", MAX_TEXT_CONFIG_BYTES + 1), ["big.csv", "larger than"]),
    "subject.toml side q": (lambda d: (toml(d / "s01", 'mass = 70\nheight = 1.8\nside = "q"\n', "subject.toml") if copy_trial(d / "s01") else None) and d, ["subject.toml", "side"]),
    "subject.toml nested deep": (lambda d: (toml(d / "s01", "a = " + "[" * 50_000 + "]" * 50_000, "subject.toml") if copy_trial(d / "s01") else None) and d, ["subject.toml", "nested too deep"]),
}


@pytest.mark.parametrize("case", MANIFEST_CASES)
def test_manifest_refused(case, tmp_path, capsys):
    make, fragments = MANIFEST_CASES[case]
    source = make(tmp_path)
    out = tmp_path / "out"
    assert_refused(run_inprocess(capsys, "-q", "batch", source, "-o", out, "-j", "1", "--no-plots"), *fragments)
    assert not list(out.rglob("*.h5")) if out.exists() else True


def test_csv_manifest_with_an_excel_byte_order_mark_is_read(tmp_path):
    from pipeline.batch import read_manifest

    specs = read_manifest(_csv(tmp_path, ROW + ",70,1.8,l", header="subject,trial,kinematics,external_loads,mass,height,side", bom=True))
    assert [(s.subject, s.trial, s.mass, s.side) for s in specs] == [("s01", "walk1", 70.0, "l")]


@pytest.mark.parametrize("jobs", ["0", "-3", "100000"])
def test_absurd_job_counts_refused(jobs, tmp_path, capsys):
    source = _csv(tmp_path, ROW + ",70,1.8")
    assert_refused(run_inprocess(capsys, "-q", "batch", source, "-o", tmp_path / "out", "-j", jobs), "--jobs")


def test_batch_output_that_is_a_file_refused(tmp_path, capsys):
    source = _csv(tmp_path, ROW + ",70,1.8")
    (tmp_path / "out").write_text("a file")
    assert_refused(run_inprocess(capsys, "-q", "batch", source, "-o", tmp_path / "out"), "out", "not a directory")
    assert (tmp_path / "out").read_text() == "a file"


# ------------------------------------------------------------------ inspect

INSPECT_CASES = {
    "/dev/zero": (lambda d: Path("/dev/zero"), ["/dev/zero", "character device"]),
    "oversized .mot": (lambda d: sparse(d / "big.mot", MAX_INPUT_BYTES + 1), ["big.mot", "larger than"]),
    "directory": (lambda d: d, ["is a directory"]),
    "binary": (lambda d: (d / "b.mot").write_bytes(os.urandom(4096)) and d / "b.mot", ["b.mot"]),
    "empty": (lambda d: (d / "e.mot").write_bytes(b"") or d / "e.mot", ["e.mot"]),
}


@pytest.mark.parametrize("case", INSPECT_CASES)
def test_inspect_refused(case, tmp_path, capsys):
    make, fragments = INSPECT_CASES[case]
    assert_refused(run_inprocess(capsys, "inspect", make(tmp_path)), *fragments)


def test_fifo_in_a_cohort_fails_that_trial_without_blocking(tmp_path):
    """A FIFO named like a trial's kinematics: the batch's input hashing and the worker refuse it unopened."""
    good, bad = copy_trial(tmp_path / "s01"), copy_trial(tmp_path / "s02")
    for folder in (good, bad):
        (folder / "subject.toml").write_text("mass = 70\nheight = 1.8\n")
    (bad / "subject01_walk1_ik.mot").unlink()
    os.mkfifo(bad / "subject01_walk1_ik.mot")
    outcome = run_subprocess("-q", "batch", tmp_path, "-o", tmp_path / "out", "-j", "1", "--no-plots", timeout=120)
    assert outcome.status == 1 and "Traceback" not in outcome.stderr + outcome.stdout, outcome.stderr
    failed = [line for line in outcome.stdout.splitlines() if line.startswith("FAILED")]
    assert len(failed) == 1 and "s02/subject01_walk1" in failed[0] and "FIFO" in failed[0], outcome.stdout
    assert (tmp_path / "out" / "s01" / "subject01_walk1.h5").is_file()


def test_disk_full_in_a_batch_is_that_trials_failure(tmp_path, capsys, monkeypatch):
    """ENOSPC while a worker writes its results file (simulated: workers are forked from this
    process and inherit the patch): one FAILED line, no results or temporary file left."""
    import errno

    folder = copy_trial(tmp_path / "s01")
    (folder / "subject.toml").write_text("mass = 70\nheight = 1.8\n")

    import pipeline.files

    def full_disk(handle, pieces):  # every atomic write's bytes go through write_pieces
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(pipeline.files, "write_pieces", full_disk)
    outcome = run_inprocess(capsys, "-q", "batch", tmp_path, "-o", tmp_path / "out", "-j", "1", "--no-plots")
    assert outcome.status == 1
    failed = [line for line in outcome.stdout.splitlines() if line.startswith("FAILED")]
    assert len(failed) == 1 and "No space left on device" in failed[0], outcome.stdout
    assert not list((tmp_path / "out").rglob("*.h5")) and not list((tmp_path / "out").rglob("*.partial"))


def test_a_grf_coarser_than_the_kinematics_warns(tmp_path, capsys, caplog):
    """A 7.5 Hz GRF (every 80th row of the 600 Hz record) under 60 Hz kinematics: accepted, with a warning."""
    import logging

    trial = copy_trial(tmp_path / "trial")
    grf = trial / "subject01_walk1_grf.mot"
    lines = grf.read_text().splitlines()
    start = lines.index(next(line for line in lines if line.strip() == "endheader")) + 2
    rows = lines[start::80]
    grf.write_text("\n".join(lines[:start]).replace("nRows=1501", f"nRows={len(rows)}") + "\n" + "\n".join(rows) + "\n")
    with caplog.at_level(logging.WARNING, logger="pipeline"):
        outcome = run_inprocess(capsys, *own_trial_args(trial, tmp_path / "out"))
    warnings = [r.getMessage() for r in caplog.records if "below the kinematics" in r.getMessage()]
    assert warnings and "7.5 Hz" in warnings[0] and "60 Hz" in warnings[0], [r.getMessage() for r in caplog.records]
    assert "Traceback" not in outcome.stderr


def test_a_grf_datafile_that_is_a_fifo_is_said_to_be_one(tmp_path):
    """The ExternalLoads file names its GRF ``.mot``; a FIFO there is refused as a FIFO, without blocking,
    not as "not found" (it exists)."""
    trial = copy_trial(tmp_path / "t")
    (trial / "subject01_walk1_grf.mot").unlink()
    os.mkfifo(trial / "subject01_walk1_grf.mot")
    started = time.monotonic()
    assert_refused(run_subprocess(*own_trial_args(trial, tmp_path / "out"), timeout=REFUSAL_TIMEOUT_S),
                   "subject01_walk1_grf.mot", "FIFO")
    assert time.monotonic() - started < REFUSAL_TIMEOUT_S
