"""Without the compiled kernel (numba missing or ``UNLOADER_NUMBA=0``), a large numeric block (a
10,000-frame trial's 600 Hz GRF) is parsed by pandas' C reader: the same numbers, bit for bit, as
the reader's general path; anything unusual is left to the general path, which names the problem
with its line. (The compiled kernel: tests/ingest/test_compiled_blocks.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.opensim import fast_text, storage
from pipeline.opensim.storage import read_storage
from pipeline.paths import shipped_file


@pytest.fixture
def always_large(monkeypatch):
    """Every block counts as large (the shipped files are small); the compiled kernel off."""
    monkeypatch.setenv("UNLOADER_NUMBA", "0")
    monkeypatch.setattr(storage, "_PANDAS_FROM_BYTES", 0)
    monkeypatch.setattr(storage, "_PANDAS_LOADED_FROM_BYTES", 0)


@pytest.mark.parametrize("name", ["subject01/subject01_walk1_ik.mot", "subject01/subject01_walk1_grf.mot",
                                  "rajagopal_walk/grf_walk.mot"])
def test_shipped_files_read_the_same_through_pandas(name, monkeypatch, always_large):
    path = shipped_file("datasets", name)
    calls, original = [], storage._parse_block
    monkeypatch.setattr(storage, "_parse_block", lambda *args: calls.append(original(*args)) or calls[-1])
    fast = read_storage(path)
    assert calls and calls[0] is not None
    monkeypatch.setattr(storage, "_parse_block", lambda *args: None)
    slow = read_storage(path)
    assert np.array_equal(fast.data.view(np.int64), slow.data.view(np.int64))
    assert np.array_equal(fast.time, slow.time) and np.array_equal(fast.row_lines, slow.row_lines)


def test_random_doubles_in_every_format_are_correctly_rounded(always_large):
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.normal(0, 1, 30000) * 10.0 ** rng.integers(-300, 300, 30000), rng.uniform(-2000, 2000, 30000)])
    rows = x.reshape(-1, 6)
    for fmt in (repr, "%.8f".__mod__, "%.6e".__mod__, "%.17g".__mod__):
        text = "\n".join("\t".join(fmt(float(v)) for v in row) for row in rows) + "\n"
        values, lines = storage._parse_block(text.encode(), "\t", 6)
        expected = np.array([float(cell) for cell in text.split()]).reshape(-1, 6)
        assert np.array_equal(values.view(np.int64), expected.view(np.int64)) and lines[-1] == len(rows)


@pytest.mark.parametrize("text, separator, n", [
    ("1 2\n3\n", None, 2), ("1 2 3\n", None, 2), ("1 nan\n", None, 2), ("1 inf\n", None, 2), ("1 2x\n", None, 2),
    ("1 2\n\n3 4\n", None, 2), ("1\t2\t\n", "\t", 2), ("1,,2\n", ",", 3),
])
def test_anything_unusual_is_left_to_the_general_path(text, separator, n, always_large):
    assert storage._parse_block(text.encode(), separator, n) is None


def test_small_blocks_do_not_import_pandas(monkeypatch):
    import sys

    monkeypatch.delitem(sys.modules, "pandas", raising=False)
    assert storage._parse_block(b"1 2\n3 4\n", None, 2) is None and "pandas" not in sys.modules


def _large_file(tmp_path, bad_row=None, comment="Units are S.I."):
    rng = np.random.default_rng(11)
    rows = np.column_stack([np.arange(60000) / 600.0, rng.normal(size=(60000, 4)) * 100.0])
    body = "\n".join("\t".join(repr(float(v)) for v in row) for row in rows)
    if bad_row is not None:
        lines = body.split("\n")
        lines[bad_row] = lines[bad_row].replace("\t", "\tx", 1)
        body = "\n".join(lines)
    text = f"grf\nversion=1\nnRows={len(rows)}\nnColumns=5\ninDegrees=no\n{comment}\nendheader\ntime\ta\tb\tc\td\n{body}\n"
    path = tmp_path / "grf.mot"
    path.write_text(text, encoding="utf-8")
    return path, rows


def test_large_ascii_file_read_from_its_head_equals_the_whole_decode(tmp_path, monkeypatch):
    """A large ASCII file: only the head is decoded (the numbers go to pandas as bytes); the same
    table, bit for bit, as decoding the whole file."""
    import pandas  # noqa: F401  (a batch worker has it: the large-block path applies from 1 MB)

    monkeypatch.setenv("UNLOADER_NUMBA", "0")
    path, rows = _large_file(tmp_path)
    fast = read_storage(path)
    monkeypatch.setattr(storage, "_head_of_bytes", lambda raw: (None, None))
    slow = read_storage(path)
    assert np.array_equal(fast.data.view(np.int64), slow.data.view(np.int64))
    assert np.array_equal(fast.time, rows[:, 0]) and fast.header == slow.header and fast.columns == slow.columns
    assert np.array_equal(fast.row_lines, slow.row_lines) and fast.row_lines[0] == 9


@pytest.mark.parametrize("numba", ["0", "1"])
def test_large_file_problems_still_name_their_line(tmp_path, monkeypatch, numba):
    """A bad cell deep in a large file, or a non-ASCII header: the general path reads it and names the line
    (pandas or the compiled kernel before it)."""
    import pandas  # noqa: F401

    monkeypatch.setenv("UNLOADER_NUMBA", numba)
    monkeypatch.setattr(fast_text, "_WARM", True)  # the kernel whatever the size (when numba is on)
    from pipeline.errors import UnloaderError

    path, _ = _large_file(tmp_path, bad_row=41234)
    with pytest.raises(UnloaderError, match=r"grf.mot:41243:2: 'x"):
        read_storage(path)
    path, rows = _large_file(tmp_path, comment="Einheiten: SI (Grad → rad)")
    assert np.array_equal(read_storage(path).data, rows[:, 1:])
