"""Shared test configuration.

``pytest --update-golden`` rewrites the stored expected values under ``tests/golden/``;
without it a regression test only compares (and fails when a golden file is missing).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for `import regression`


def pytest_addoption(parser):
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite tests/golden/<trial>/<stage>.json from the current outputs",
    )


@pytest.fixture
def update_golden(request) -> bool:
    return bool(request.config.getoption("--update-golden"))


@pytest.fixture(scope="session")
def osim():
    """The ``opensim`` module (tests/_opensim.py: skipped without it unless UNLOADER_REQUIRE_OPENSIM=1)."""
    from _opensim import require_opensim

    return require_opensim()
