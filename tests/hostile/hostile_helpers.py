"""Helpers of the hostile-input suite: broken, hostile and faulty inputs through the real CLI.

Every case is generated here (nothing is shipped) and asserts the outcome a user must see:
exit status ≠ 0 (2 for a user's mistake, 143 for SIGTERM), one ``unloader: error:`` line
naming the file and the problem, no ``Traceback``, no hang past a stated bound (each
subprocess has a timeout), nothing written outside the output directory, no half-written
or mixed result set, and the previous results intact.

Most cases call :func:`pipeline.cli.main` in-process (fast); those that could block (FIFOs),
need signals, or must prove there is no traceback at interpreter level run ``python -m
pipeline`` as a subprocess. Nothing needs root; a test that would is skipped and says so.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.datasets import trial_files

REPO = Path(__file__).resolve().parents[2]
SUBPROCESS_TIMEOUT_S = 60.0  # no case may take longer (the slowest computes one trial, ~10 s)
REFUSAL_TIMEOUT_S = 20.0  # a refusal is decided before any computing: start-up plus a check
FILES = trial_files("subject01_walk1")


@dataclasses.dataclass
class Outcome:
    status: int
    stdout: str
    stderr: str

    @property
    def error_lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.startswith("unloader: error:")]


def run_inprocess(capsys, *args) -> Outcome:
    """``unloader ARGS`` through :func:`pipeline.cli.main` in this process."""
    capsys.readouterr()
    status = main([str(a) for a in args])
    captured = capsys.readouterr()
    return Outcome(status, captured.out, captured.err)


def run_subprocess(*args, timeout: float = SUBPROCESS_TIMEOUT_S, cwd: Path | None = None) -> Outcome:
    """``python -m pipeline ARGS``; a hang past ``timeout`` fails the test (subprocess kills it)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(
        [sys.executable, "-m", "pipeline", *map(str, args)],
        capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
    )
    return Outcome(done.returncode, done.stdout, done.stderr)


def assert_refused(outcome: Outcome, *fragments: str, status: int = 2) -> str:
    """Exit ``status``, exactly one error line holding every fragment, no traceback anywhere."""
    assert "Traceback" not in outcome.stderr + outcome.stdout, outcome.stderr
    assert outcome.status == status, (outcome.status, outcome.stderr)
    assert len(outcome.error_lines) == 1, outcome.stderr
    line = outcome.error_lines[0]
    for fragment in fragments:
        assert fragment in line, f"{fragment!r} not in {line!r}"
    return line


def snapshot(root: Path, *, skip: Path | None = None) -> dict[str, tuple]:
    """Every entry under ``root`` (except ``skip``): type, size and content hash."""
    found = {}
    for path in sorted(root.rglob("*")):
        if skip is not None and (path == skip or skip in path.parents):
            continue
        info = path.lstat()
        regular = path.is_file() and not path.is_symlink()
        digest = ""
        if regular:  # big (sparse) generated files: their size stands for their content
            digest = hashlib.sha256(path.read_bytes()).hexdigest() if info.st_size < 1 << 24 else f"size {info.st_size}"
        found[str(path.relative_to(root))] = (info.st_mode >> 12, info.st_size if digest else 0, digest)
    return found


def copy_trial(folder: Path) -> Path:
    """The shipped subject01 walk1 files (IK, ExternalLoads, GRF .mot) copied into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for source in (FILES.kinematics, FILES.external_loads, FILES.external_loads.parent / "subject01_walk1_grf.mot"):
        shutil.copy(source, folder / source.name)
    return folder


def own_trial_args(folder: Path, out: Path, *extra, mass: str = "72.6", height: str = "1.8", kinematics=None, loads=None) -> list:
    """``run`` on the copied trial, fast (no plots, no page)."""
    kinematics = kinematics or folder / "subject01_walk1_ik.mot"
    loads = loads or folder / "subject01_walk1_grf.xml"
    return ["-q", "run", "--kinematics", kinematics, "--loads", loads,
            "--mass", mass, "--height", height, "-o", out, "--no-plots", "--no-html", *extra]


def is_root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0
