"""The command line's garbage-collector settings (pipeline.cli): set for the process's own command
only, never for a caller of main()."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
from pathlib import Path

from pipeline.cli import YOUNG_COLLECTION_THRESHOLD, main

ROOT = Path(__file__).resolve().parents[2]


def test_a_caller_of_main_keeps_its_collector(capsys):
    thresholds, frozen = gc.get_threshold(), gc.get_freeze_count()
    assert main(["config"]) == 0
    assert gc.get_threshold() == thresholds and gc.get_freeze_count() == frozen
    assert "[contact]" in capsys.readouterr().out


def test_the_process_of_a_command_collects_young_objects_less_often_and_not_at_exit():
    code = ("import atexit, gc, sys; from pipeline.cli import main; "
            "atexit.register(lambda: print(gc.get_threshold()[0], gc.get_freeze_count() > 1000, file=sys.stderr)); "
            "sys.argv = ['unloader', 'config']; raise SystemExit(main())")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=ROOT)
    assert done.returncode == 0 and "[contact]" in done.stdout
    assert done.stderr.split() == [str(YOUNG_COLLECTION_THRESHOLD), "True"]
