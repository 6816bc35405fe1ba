"""tests/results: the browser helpers (browser_check.py) are importable by the tests here."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
