"""Fixtures of the hostile-input suite (helpers in ``hostile_helpers``)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # hostile_helpers

from pipeline.cli import main  # noqa: E402


@pytest.fixture(scope="session")
def good_results(tmp_path_factory) -> Path:
    """A complete results file of the shipped trial (for view/plot cases), made once."""
    out = tmp_path_factory.mktemp("good")
    assert main(["-q", "run", "-o", str(out), "--no-plots", "--no-html"]) == 0
    return out / "subject01" / "subject01_walk1.h5"
