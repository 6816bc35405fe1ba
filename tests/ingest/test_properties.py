"""Property-based tests: random valid storage files read back exactly; random corruption of a
valid file (or of an ExternalLoads xml) gives UnloaderError, never another exception."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.errors import UnloaderError
from pipeline.opensim.external_loads import read_external_loads
from pipeline.opensim.storage import read_storage, write_storage
from pipeline.trial import Table

DATA = Path(__file__).resolve().parent / "data"
# UNLOADER_HYPOTHESIS_EXAMPLES=5000 pytest tests/ingest/test_properties.py for a longer hunt
EXAMPLES = int(os.environ.get("UNLOADER_HYPOTHESIS_EXAMPLES", "120"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])

NAME = st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,12}", fullmatch=True).filter(lambda s: s.lower() != "time")
FINITE = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def tables(draw):
    columns = draw(st.lists(NAME, min_size=1, max_size=6, unique_by=str.lower))
    n = draw(st.integers(min_value=1, max_value=12))
    t0 = draw(st.floats(min_value=-1e3, max_value=1e3, allow_nan=False))
    steps = draw(st.lists(st.floats(min_value=1e-3, max_value=10.0), min_size=n - 1, max_size=n - 1))
    time = t0 + np.concatenate([[0.0], np.cumsum(steps)])
    data = np.array(draw(st.lists(st.lists(FINITE, min_size=len(columns), max_size=len(columns)), min_size=n, max_size=n)))
    return time, columns, data.reshape(n, len(columns))


@st.composite
def storage_texts(draw):
    """A random valid storage file: header variant, separator, padding, trailing empty fields."""
    time, columns, data = draw(tables())
    separator = draw(st.sampled_from(["\t", ",", " ", "  "]))
    pad = draw(st.sampled_from(["", "  "])) if separator == "\t" else ""
    trailing = draw(st.sampled_from(["", "\t\t"])) if separator == "\t" else ""
    key_value = draw(st.sampled_from(["{}={}", "{} {}"]))
    header = []
    if draw(st.booleans()):
        header.append(draw(st.sampled_from(["Coordinates", "walk_grf.mot", "COMAK Model Values", "My trial, take 3"])))
    version = draw(st.sampled_from(["1", "2", "3"]))
    entries = [("version", version)]
    if version == "1" or draw(st.booleans()):  # OpenSim's legacy reader (version 0/1) needs the counts
        entries += [("nRows", str(len(time))), ("nColumns", str(len(columns) + 1))]
    if draw(st.booleans()):
        entries.append(("inDegrees", "no"))
    if draw(st.booleans()):
        entries += [("DataType", "double"), ("OpenSimVersion", "4.6")]
    entries = draw(st.permutations(entries))
    header += [key_value.format(k, v) + trailing for k, v in entries]
    if draw(st.booleans()):
        header.append("Units are S.I. units (second, meters, Newtons, ...)")
    header.append("endheader" + trailing)
    lines = header + [separator.join(["time", *columns]) + trailing]
    for t, row in zip(time, data):
        lines.append(separator.join(pad + repr(float(v)) for v in [t, *row]) + trailing)
    return "\n".join(lines) + draw(st.sampled_from(["\n", "", "\n\n"])), time, columns, data


@SETTINGS
@given(storage_texts())
def test_random_valid_files_read_back_exactly(case):
    text, time, columns, data = case
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "random.sto"
        path.write_text(text)
        table = read_storage(path)
    assert table.columns == columns
    np.testing.assert_array_equal(table.time, time)
    np.testing.assert_array_equal(table.data, data)


@SETTINGS
@given(tables())
def test_write_then_read_round_trips_exactly(case):
    time, columns, data = case
    with tempfile.TemporaryDirectory() as folder:
        path = write_storage(Path(folder) / "out.sto", Table(time, columns, data, False))
        first = read_storage(path, rotational=())
        again = read_storage(write_storage(Path(folder) / "again.sto", first), rotational=())
    for table in (first, again):
        assert table.columns == columns
        np.testing.assert_array_equal(table.time, time)
        np.testing.assert_array_equal(table.data, data)


def corrupt(data: bytes, draw) -> bytes:
    kind = draw(st.sampled_from(["flip", "truncate", "delete line", "duplicate line", "insert"]))
    if kind == "flip":
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(data) - 1))
            data = data[:i] + bytes([draw(st.integers(0, 255))]) + data[i + 1 :]
        return data
    if kind == "truncate":
        return data[: draw(st.integers(0, len(data) - 1))]
    lines = data.split(b"\n")
    i = draw(st.integers(0, len(lines) - 1))
    if kind == "delete line":
        return b"\n".join(lines[:i] + lines[i + 1 :])
    if kind == "duplicate line":
        return b"\n".join(lines[: i + 1] + lines[i:])
    junk = draw(st.sampled_from([b"nan", b"1e999", b"\t", b",", b"endheader", b"nRows=x", b"time", b"\r", b"\x00", b'"']))
    j = draw(st.integers(0, len(data)))
    return data[:j] + junk + data[j:]


VALID_STORAGE = [
    (DATA / name).read_bytes()
    for name in ("valid_v1.mot", "valid_v3_space_keys.sto", "valid_comma.sto", "valid_spaces.mot", "valid_trailing_fields.mot", "valid_state_paths.sto")
]


@SETTINGS
@given(st.sampled_from(VALID_STORAGE), st.data())
def test_corrupted_storage_gives_unloader_error_or_a_table(original, data):
    damaged = corrupt(original, data.draw)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "damaged.mot"
        path.write_bytes(damaged)
        try:
            table = read_storage(path, min_rows=2)
        except UnloaderError as error:
            assert str(error).startswith(str(path)) and "\n" not in str(error)
        else:  # the damage happened to leave a valid file: it must be self-consistent
            assert table.data.shape == (len(table.time), len(table.columns))
            assert np.isfinite(table.data).all() and (np.diff(table.time) > 0).all()


@SETTINGS
@given(st.data())
def test_corrupted_external_loads_xml_gives_unloader_error_or_loads(data):
    original = (DATA / "mini_grf.xml").read_bytes()
    damaged = corrupt(original, data.draw)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "damaged.xml"
        path.write_bytes(damaged)
        (Path(folder) / "mini_grf.mot").write_bytes((DATA / "mini_grf.mot").read_bytes())
        try:
            loads = read_external_loads(path)
        except UnloaderError as error:
            assert "\n" not in str(error)
        else:
            assert all(load.force.shape == (121, 3) for load in loads)
