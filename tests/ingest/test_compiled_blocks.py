"""The compiled number kernels (pipeline/opensim/fast_text.py) against Python's own conversions.

Reading: every value the correctly rounded double of its text (what ``float`` gives), in every
number format a storage file may hold; a block the kernel does not take leaves the general reader
to name the problem, with the same message as without the kernel. Writing: every number's text is
``repr``'s, byte for byte (so it reads back to the same double).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.errors import UnloaderError
from pipeline.opensim import fast_text
from pipeline.opensim.storage import read_storage, write_columns
from pipeline.paths import data_dir

pytestmark = pytest.mark.skipif(not fast_text.available(), reason="numba not installed")


@pytest.fixture(autouse=True, params=[1, 2], ids=["1 thread", "2 threads"])
def compiled_whatever_the_size(monkeypatch, request):
    """The kernels for every block here (a process's default: only where numba's set-up pays, fast_text.wanted),
    on one thread and on two (each block cut in two halves, as a large block is on an idle machine)."""
    monkeypatch.setattr(fast_text, "_WARM", True)
    monkeypatch.setattr(fast_text, "THREADS", request.param)

SHIPPED_STORAGE = sorted(p for p in data_dir("datasets").rglob("*") if p.suffix in (".mot", ".sto"))


def _doubles(rng, n: int) -> np.ndarray:
    """Random finite doubles over every exponent (random bit patterns), plus gait-sized numbers and edge cases."""
    bits = rng.integers(0, 2**63, size=n, dtype=np.uint64) | (rng.integers(0, 2, size=n, dtype=np.uint64) << np.uint64(63))
    wild = bits.view(np.float64)
    edges = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308,
             1e16, 9999999999999998.0, 1e-4, 1e-5, 0.1, 0.2, 0.3, 9007199254740993.0, 123456789012345678.0, 1e22, 1e23]
    return np.concatenate([wild[np.isfinite(wild)], rng.normal(size=n) * 100, rng.normal(size=n) * 1e-3,
                           np.round(rng.normal(size=n) * 1000, 4), edges])


def _general(path, monkeypatch, **kwargs):
    """read_storage without the kernel (and without pandas): the reference."""
    with monkeypatch.context() as m:
        m.setenv("UNLOADER_NUMBA", "0")
        return read_storage(path, **kwargs)


@pytest.mark.parametrize("path", SHIPPED_STORAGE, ids=lambda p: p.name)
def test_shipped_files_read_bit_for_bit_as_the_general_path(path, monkeypatch):
    calls, original = [], fast_text.parse_block
    monkeypatch.setattr(fast_text, "parse_block", lambda *a, **k: calls.append(original(*a, **k)) or calls[-1])
    fast = read_storage(path, rotational=())
    assert calls and calls[0] is not None  # the kernel read it
    slow = _general(path, monkeypatch, rotational=())
    assert np.array_equal(fast.data.view(np.int64), slow.data.view(np.int64))
    assert np.array_equal(fast.time, slow.time) and np.array_equal(fast.row_lines, slow.row_lines)
    assert fast.header == slow.header and fast.columns == slow.columns and fast.column_line == slow.column_line


@pytest.mark.parametrize("fmt, separator", [
    (repr, "\t"), ("%.8f".__mod__, "\t"), ("%16.8f".__mod__, "\t"), ("%.6e".__mod__, ","), ("%.17g".__mod__, None),
    ("%.15g".__mod__, ","), ("%.20e".__mod__, "\t"), ("%+.3E".__mod__, None),
])
def test_random_doubles_are_correctly_rounded(fmt, separator):
    rng = np.random.default_rng(3)
    x = _doubles(rng, 6000)
    x = x[: len(x) // 6 * 6].reshape(-1, 6)
    if fmt(1.0) == "%.20e" % 1.0:  # 21 digits each: every number is Python's (at most 4096 a block)
        x = x[:600]
    x = x[[all(np.isfinite(float(fmt(float(v)))) for v in row) for row in x]]  # %.15g of the largest double: inf
    join = separator if separator else "   "
    text = "".join(join.join(fmt(float(v)) for v in row) + "\n" for row in x)
    time, data, lines = fast_text.parse_block(text.encode(), 6, separator)
    values = np.column_stack([time, data])
    expected = np.array([float(c) for c in text.replace(",", " ").split()]).reshape(-1, 6)
    assert np.array_equal(values.view(np.int64), expected.view(np.int64))
    assert lines.tolist() == list(range(1, len(x) + 1))


def test_long_and_awkward_numbers():
    """More than 19 digits, halfway cases, subnormals, leading zeros, huge exponents: each as float() reads it."""
    cells = ["0.1000000000000000055511151231257827021181583404541015625", "9007199254740993", "9007199254740992.5",
             "2.4703282292062327e-324", "4.9406564584124654e-324", "1e-320", "0000000000000000000000123.5",
             "0.000000000000000000000000000001", "123456789012345678901234567890", "1.7976931348623157e308",
             "2.2250738585072011e-308", "-0", "+.5", "5.", "1E+2", "7e-0", "1e0000000000000000000000000003"]
    text = "\t".join(cells) + "\n"
    time, data, _ = fast_text.parse_block(text.encode(), len(cells), "\t")
    expected = np.array([float(c) for c in cells])
    assert np.array_equal(np.concatenate([time, data[0]]).view(np.int64), expected.view(np.int64))


@pytest.mark.parametrize("text, separator, n", [
    ("1 2\n3\n", None, 2), ("1 2 3\n", None, 2), ("1 nan\n", None, 2), ("1 inf\n", None, 2), ("1 2x\n", None, 2),
    ("1\t\t2\n", "\t", 3), ("\t1\t2\n", "\t", 2), ("1,,2\n", ",", 3), ("1 1e999\n", None, 2), ("1 .\n", None, 2),
    ("1 1e\n", None, 2), ("1 1.2.3\n", None, 2), ("1\r2\n", None, 2), ("1 2\r\r\n", None, 2), ("1 \xe9\n", None, 2),
    ("1 2\n\x0c\n", None, 2), ("1 0x10\n", None, 2), ("1 2\x00\n", None, 2),
])
def test_anything_unusual_is_left_to_the_general_path(text, separator, n):
    assert fast_text.parse_block(text.encode("utf-8"), n, separator) is None


def test_blank_lines_crlf_and_padding_are_read():
    time, data, lines = fast_text.parse_block(b"  1.5\t 2 \r\n\r\n \t \n3\t4\t\t\n5\t6", 2, "\t")
    assert time.tolist() == [1.5, 3.0, 5.0] and data.tolist() == [[2.0], [4.0], [6.0]] and lines.tolist() == [1, 4, 5]
    assert data.flags.c_contiguous and time.flags.c_contiguous


_CELL = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.floats(-1e4, 1e4).map("%.8f".__mod__),
    st.sampled_from(["nan", "inf", "", "x", "1e", "-", ".", "1.2.3", "1e999", "0x1", "1,5", "\u00e9", "12 ", " 7"]),
    st.integers(-10**25, 10**25).map(str),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.lists(st.lists(_CELL, min_size=2, max_size=4), min_size=1, max_size=6),
       separator=st.sampled_from(["\t", ",", " "]), blank=st.sampled_from(["", "\n", " \t\n", "\r\n"]),
       ending=st.sampled_from(["\n", "\r\n"]))
def test_files_read_as_without_the_kernel(tmp_path_factory, rows, separator, blank, ending):
    """Any file: the same table, or the same one-line error, with the kernel as without it."""
    import os

    width = len(rows[0])
    names = separator.join(["time"] + [f"c{j}" for j in range(1, width)])
    body = "".join(separator.join(row) + ending + (blank if i % 2 else "") for i, row in enumerate(rows))
    path = tmp_path_factory.mktemp("k") / "f.sto"
    path.write_text(f"f\nversion=3\nendheader\n{names}\n{body}", encoding="utf-8")

    def read(numba: str):
        saved = os.environ.get("UNLOADER_NUMBA")
        os.environ["UNLOADER_NUMBA"] = numba
        try:
            return read_storage(path, rotational=())
        except UnloaderError as exc:
            return str(exc)
        finally:
            if saved is None:
                del os.environ["UNLOADER_NUMBA"]
            else:
                os.environ["UNLOADER_NUMBA"] = saved

    fast, slow = read("1"), read("0")
    if isinstance(slow, str):
        assert fast == slow
    else:
        assert not isinstance(fast, str), fast
        assert np.array_equal(fast.data.view(np.int64), slow.data.view(np.int64))
        assert np.array_equal(fast.time, slow.time) and np.array_equal(fast.row_lines, slow.row_lines)


def test_written_numbers_read_back_to_the_same_doubles():
    x = _doubles(np.random.default_rng(5), 50000)
    x = x[: len(x) // 8 * 8].reshape(-1, 8)
    text = fast_text.format_block(x).decode("ascii")
    lines = text.split("\n")
    assert lines[-1] == "" and len(lines) == len(x) + 1
    cells = [c for line in lines[:-1] for c in line.split("\t")]
    back = np.array([float(c) for c in cells])
    assert np.array_equal(back.view(np.int64), x.ravel().view(np.int64))
    assert cells == [repr(float(v)) for v in x.ravel()]  # repr's text (shortest, closest), byte for byte


def test_powers_of_two_integers_and_subnormals_are_written_as_repr():
    """The boundary cases of the shortest-digits search: powers of two (a neighbour twice as close on one
    side), integers below and above 2^53, the smallest normal numbers; a block with a subnormal number
    is written by repr itself (the kernel leaves it)."""
    x = np.concatenate([2.0 ** np.arange(-1022, 1024), -(2.0 ** np.arange(-1022, 1024, 7)),
                        np.arange(1, 3000) * 1e15, 2.0 ** 53 + np.arange(-4, 5) * 2, 2.0 ** 63 + np.arange(5) * 2**11,
                        [2.2250738585072014e-308, np.nextafter(2.2250738585072014e-308, 1.0)]])
    x = x[: len(x) // 4 * 4].reshape(-1, 4)
    assert isinstance(fast_text._format_rows(x), np.ndarray)  # the kernel's text, not repr's fallback
    assert fast_text.format_block(x).decode().split() == [repr(float(v)) for v in x.ravel()]
    tiny = np.array([[5e-324, 1.0], [8e-323, -1e-310]])
    assert fast_text.format_block(tiny) == b"5e-324\t1.0\n8e-323\t-1e-310\n"


def test_write_storage_text_is_repr_for_gait_numbers(tmp_path, monkeypatch):
    """A table of numbers of every size: the compiled writer's file is the repr writer's, byte for byte."""
    rng = np.random.default_rng(9)
    time = np.arange(500) / 60.0
    data = rng.normal(size=(500, 23)) * np.array([10.0 ** k for k in range(-3, 20)])[::-1][:23] * 1e-12
    data[3, 4] = 0.0
    data[5, 6] = -0.0
    fast = write_columns(tmp_path / "fast.sto", time, [f"c{j}" for j in range(23)], data, name="t").read_bytes()
    monkeypatch.setenv("UNLOADER_NUMBA", "0")
    slow = write_columns(tmp_path / "slow.sto", time, [f"c{j}" for j in range(23)], data, name="t").read_bytes()
    assert fast == slow and len(slow.split(b"\n")) == 7 + 500 + 1
    back = read_storage(tmp_path / "fast.sto", rotational=())
    assert np.array_equal(back.data.view(np.int64), data.view(np.int64)) and np.array_equal(back.time, time)


def test_a_one_off_command_does_not_set_up_numba_for_a_normal_trial(tmp_path):
    """Reading a normal trial's files and writing its ID in a fresh process: numba's compiler is not set
    up (0.3 s for a few ms of numbers); a second ID run in the process uses the kernels from then on."""
    import subprocess
    import sys

    script = f"""
import numpy as np
from pipeline.opensim import fast_text
from pipeline.opensim.storage import read_storage, write_columns
from pipeline.inverse_dynamics_tool import run_id
from pipeline.paths import shipped_file
d = lambda f: shipped_file("datasets", "subject01/" + f)
read_storage(d("subject01_walk1_grf.mot"))
write_columns({str(tmp_path / "a.sto")!r}, np.arange(100) / 100, ["x"], np.ones((100, 1)))
args = (d("subject01_simbody.osim"), d("subject01_walk1_ik.mot"), d("subject01_walk1_grf.xml"))
run_id(*args, {str(tmp_path / "b.sto")!r}, cutoff_hz=6.0, start=0.5, end=1.5)
print(fast_text._numba_ready(), bool(fast_text._KERNELS))
run_id(*args, {str(tmp_path / "c.sto")!r}, cutoff_hz=6.0, start=0.5, end=1.5)
print(fast_text._numba_ready(), bool(fast_text._KERNELS))
"""
    import os

    env = {k: v for k, v in os.environ.items() if k != "UNLOADER_NUMBA"}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True).stdout
    assert out.split() == ["False", "False", "True", "True"]
    first, second = (read_storage(tmp_path / n, rotational=()) for n in ("b.sto", "c.sto"))
    assert np.array_equal(first.data, second.data) and first.columns == second.columns


@pytest.mark.parametrize("head", ["\ufeffgrf\nversion=1\nnRows=3\nnColumns=3\n", "Kräfte (N)\r\nversion=3\r\n# µ\r\n"])
def test_a_byte_order_mark_crlf_and_a_non_ascii_head_read_as_without_the_kernel(head, tmp_path, monkeypatch):
    path = tmp_path / "grf.mot"
    path.write_bytes((head + "endheader\r\n\r\ntime\tfx\tfy\r\n0\t1.5\t-2\r\n0.01\t1e-3\t4\r\n0.02\t7\t8\r\n").encode("utf-8"))
    calls, original = [], fast_text.parse_block
    monkeypatch.setattr(fast_text, "parse_block", lambda *a, **k: calls.append(original(*a, **k)) or calls[-1])
    fast = read_storage(path, rotational=())
    assert calls and calls[0] is not None
    slow = _general(path, monkeypatch, rotational=())
    assert fast.header == slow.header and fast.columns == slow.columns == ["fx", "fy"]
    assert np.array_equal(fast.data, slow.data) and np.array_equal(fast.row_lines, slow.row_lines)


def test_two_halves_read_as_one_block(monkeypatch):
    """A block cut after the newline past its middle: blank lines, CRLF, Python's numbers (> 19 digits) and
    rows on either side of the cut, the same values and line numbers as read whole; a bad cell in the
    second half makes the whole block unusual."""
    rng = np.random.default_rng(11)
    rows = []
    for i in range(400):
        cells = [repr(float(v)) for v in rng.normal(size=4) * 10.0 ** rng.integers(-30, 30, size=4)]
        if i % 37 == 0:
            cells[1] = "0.1000000000000000055511151231257827021181583404541015625"  # > 19 digits: Python's
        rows.append("\t".join(cells) + ("\r\n" if i % 5 == 0 else "\n") + ("\n \t\n" if i % 11 == 0 else ""))
    text = "".join(rows).encode()
    results = {}
    for threads in (1, 2):
        monkeypatch.setattr(fast_text, "THREADS", threads)
        results[threads] = fast_text.parse_block(b"head\n" + text, 4, "\t", offset=5)
    (t1, d1, l1), (t2, d2, l2) = results[1], results[2]
    assert np.array_equal(t1.view(np.int64), t2.view(np.int64)) and np.array_equal(d1.view(np.int64), d2.view(np.int64))
    assert np.array_equal(l1, l2) and len(t2) == 400 and d2.flags.c_contiguous
    expected = np.array([float(c) for c in text.split()]).reshape(-1, 4)
    assert np.array_equal(np.column_stack([t2, d2]).view(np.int64), expected.view(np.int64))
    lines = text.decode().split("\n")
    assert [lines[k - 1].split("\t")[0] for k in l2[[0, 199, 200, 399]]] == [repr(float(t2[k])) for k in (0, 199, 200, 399)]
    bad = text[: len(text) * 3 // 4] + b"x" + text[len(text) * 3 // 4:]
    assert fast_text.parse_block(bad, 4, "\t") is None


@pytest.mark.parametrize("threads", [1, 2])
def test_a_row_count_hint_makes_room_not_results(threads, monkeypatch):
    """parse_block(rows=): room for the declared rows (a header's nRows) first; a count too small (the
    block read again with room for the most rows), too large or absurd gives the same values and lines."""
    rng = np.random.default_rng(4)
    text = "".join("\t".join(repr(float(v)) for v in rng.normal(size=5) * 100.0) + ("\n\n" if i % 9 == 0 else "\n")
                   for i in range(3000)).encode()
    monkeypatch.setattr(fast_text, "THREADS", threads)
    reference = fast_text.parse_block(text, 5, "\t")
    for rows in (3000, 0, 10, 2999, 3001, 40_000, 10**11):
        got = fast_text.parse_block(text, 5, "\t", rows=rows)
        assert all(np.array_equal(a, b) for a, b in zip(got, reference)), rows
        assert len(got[0]) == 3000 and got[1].flags.c_contiguous
    assert fast_text.parse_block(text + b"1\t2\n", 5, "\t", rows=3000) is None  # a short row: unusual either way


def test_two_threads_write_the_text_of_one(monkeypatch):
    x = _doubles(np.random.default_rng(13), 3000)
    x = x[: len(x) // 5 * 5].reshape(-1, 5)
    texts = {}
    for threads in (1, 2):
        monkeypatch.setattr(fast_text, "THREADS", threads)
        texts[threads] = fast_text.format_block(x)
    assert texts[1] == texts[2]


def test_a_second_thread_only_for_a_large_block_in_the_main_thread(monkeypatch):
    import threading

    monkeypatch.setattr(fast_text, "THREADS", None)
    assert fast_text.threads_for(fast_text.PARALLEL_FROM_BYTES - 1) == 1
    seen = []
    worker = threading.Thread(target=lambda: seen.append(fast_text.threads_for(10 * fast_text.PARALLEL_FROM_BYTES)))
    worker.start()
    worker.join()
    assert seen == [1]
    monkeypatch.setattr("os.getloadavg", lambda: (5.0, 5.0, 5.0))  # a busy machine: no core to spare
    assert fast_text.threads_for(10 * fast_text.PARALLEL_FROM_BYTES) == 1
