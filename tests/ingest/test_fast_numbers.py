"""The compiled parse of a storage file's numeric block (pipeline/opensim/fast_numbers.py) gives
bit for bit the numbers of C strtod (np.fromstring) and Python's float, and hands anything
unusual back to the reader's general path (which names the problem)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.opensim import fast_numbers
from pipeline.opensim.storage import read_storage
from pipeline.paths import shipped_file

pytestmark = pytest.mark.skipif(not fast_numbers.available(), reason="numba is not installed")


def _reference(text: str) -> np.ndarray:
    return np.array([float(cell) for cell in text.replace(",", " ").split()])


def _same(text: str, separator, n_columns: int):
    parsed = fast_numbers.parse_block(text.encode(), separator, n_columns)
    assert parsed is not None, text[:200]
    values, lines = parsed
    expected = _reference(text)
    assert values.size == expected.size
    assert np.array_equal(values.ravel().view(np.int64), expected.view(np.int64))  # same bits (-0.0 too)
    return values, lines


def test_random_doubles_as_repr_and_as_lab_decimals_are_strtods():
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.normal(0, 1, 3000) * 10.0 ** rng.integers(-30, 30, 3000), rng.uniform(-2000, 2000, 3000)])
    rows = x.reshape(-1, 6)
    for fmt in (repr, lambda v: f"{v:.8f}", lambda v: f"{v:.6e}", lambda v: f"{v:.3g}"):
        text = "\n".join("\t".join(fmt(float(v)) for v in row) for row in rows) + "\n"
        _same(text, "\t", 6)


@pytest.mark.parametrize("cells", [
    "+1.5 .5 5. 1e5 2E-3 -0",
    "-0.0 0e999 000123.4500 1.000000000000000000000001 123456789012345678901234 0.30000000000000004",
    "4.9e-324 2.2250738585072014e-308 1.7976931348623157e308 9007199254740993 9007199254740992 1e-22",
    "1e22 1e23 123456789e-22 0.000000000000000000000000000001 5e-324 -1.0E+0",
])
def test_edge_cases_are_strtods(cells):
    _same(cells + "\n" + cells, None, len(cells.split()))


def test_rows_lines_blank_lines_crlf_and_commas():
    values, lines = _same("1 2\r\n\r\n  \n3 4\r\n5 6", None, 2)
    assert lines.tolist() == [1, 4, 5]
    values, lines = _same("1, 2,3\n4,5 ,6\n", ",", 3)
    assert values.shape == (2, 3) and lines.tolist() == [1, 2]


@pytest.mark.parametrize("text, separator, n", [
    ("1 2\n3\n", None, 2),            # a short row
    ("1 2 3\n", None, 2),             # a long row
    ("1\t2 3\n", "\t", 3),            # a cell that is not tab-separated
    ("1,,2\n", ",", 3),               # an empty comma field
    ("1 nan\n", None, 2), ("1 inf\n", None, 2), ("1 1e400\n", None, 2),
    ("1 2x\n", None, 2), ("1 e5\n", None, 2), ("1 1e\n", None, 2), ("1 --5\n", None, 2), ("1 1.2.3\n", None, 2),
    ("1 \u00e9\n", None, 2), ("1 2\x0c\n", None, 2), (",,,\n1,2\n", ",", 2),
])
def test_anything_unusual_is_left_to_the_general_path(text, separator, n):
    assert fast_numbers.parse_block(text.encode(), separator, n) is None


@pytest.mark.parametrize("name", ["subject01/subject01_walk1_ik.mot", "subject01/subject01_walk1_grf.mot"])
def test_shipped_files_read_the_same_with_and_without_the_compiled_parse(name, monkeypatch):
    import numba  # noqa: F401  (loaded: the reader then takes the compiled path whatever the size)

    path = shipped_file("datasets", name)
    calls, original = [], fast_numbers.parse_block
    monkeypatch.setattr(fast_numbers, "parse_block", lambda *args: calls.append(1) or original(*args))
    fast = read_storage(path)
    assert calls == [1]
    monkeypatch.setattr(fast_numbers, "available", lambda: False)
    slow = read_storage(path)
    assert np.array_equal(fast.data, slow.data) and np.array_equal(fast.time, slow.time)
    assert np.array_equal(fast.row_lines, slow.row_lines) and fast.columns == slow.columns


@pytest.mark.parametrize("fmt", [repr, "%.17e".__mod__, "%.19g".__mod__, "%.15g".__mod__, "%.3e".__mod__])
def test_every_exponent_range_and_subnormals_are_strtods(fmt):
    """Random bit patterns (every binary exponent, subnormals included) in 17-19 and fewer digits:
    the Eisel-Lemire path, Clinger's and strtod's agree with Python's float on every value."""
    rng = np.random.default_rng(5)
    x = rng.integers(0, 2**63 - 2**52, 60000, dtype=np.int64).view(np.float64)
    x = np.concatenate([x[np.abs(x) < 1.7e308], [5e-324, 2.2250738585072009e-308, 2.2250738585072014e-308, 9007199254740993.0]])
    _same("\n".join(fmt(float(v)) for v in x), None, 1)
