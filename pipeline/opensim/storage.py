"""Reading and writing OpenSim storage files (``.mot`` / ``.sto``).

An OpenSim storage file is a header, a line ``endheader``, a line of column names whose first
is ``time``, and one row of numbers per time step. What this reader accepts:

* header versions 0-1 (legacy) and 2+ (``version=3`` with ``DataType``/``OpenSimVersion``),
  written ``key=value`` or ``key value``; a free-text first line (the storage's name) and
  free-text comment lines;
* tab-, comma- or space-separated columns, cells padded with spaces, trailing empty fields
  (as in files exported from spreadsheets);
* column names that are plain coordinate names or OpenSim 4 component paths, normalised by
  :func:`normalise_column_name` (``/jointset/knee_r/knee_angle_r/value`` -> ``knee_angle_r``,
  ``.../speed`` -> ``knee_angle_r_speed``, ``/forceset/soleus_r`` -> ``soleus_r``).

Units. Inside the package everything is SI. When a file declares ``inDegrees=yes``, the
*rotational* columns are converted from degrees to radians (and deg/s to rad/s for their
``_speed`` columns); every other column is left as it is (translations in m, forces in N,
moments in N·m, points in m). Which columns are rotational is decided either by the caller
(``rotational=`` the set of rotational coordinate names, which the model knows) or, by
default, by :func:`is_rotational_name`.

What OpenSim 4.6 does, and so this reader (``OpenSim/Common/Storage.cpp``, the reader of the
InverseDynamicsTool; checked against ``opensim.Storage`` in ``tests/ingest/test_against_opensim.py``):

* ``inDegrees``: as the header says; without an ``inDegrees`` line, radians, except in a
  ``.mot`` file without a ``version`` line (a SIMM motion), which OpenSim always reads in
  degrees (even with ``inDegrees=no``). :func:`units_note` says which rule applied.
* version 2 and later (read by OpenSim's STOFileAdapter): ``nRows`` and ``nColumns`` are
  ignored; the column line and the rows decide.
* versions 0 and 1 (OpenSim's legacy reader, which reads ``nRows`` rows of ``nColumns``
  numbers, time included): the counts are read under the keys ``Storage::parseHeaders`` takes,
  with their exact case (:data:`COUNT_KEYS`): ``nRows``/``nColumns`` (OpenSim 3-4),
  ``datarows``/``datacolumns`` (the SIMM / OpenSim 1-2 header, whose ``name <file>`` line names
  the storage and whose ``range a b`` line OpenSim ignores when there is a time column) or
  ``nr``/``nc``, written ``key=value`` or ``key value``. A header with neither count is refused
  (OpenSim: "Failed to parse headers"; a case variant such as ``nrows`` is not a count for
  OpenSim and the message says so), and so are a missing column count (OpenSim crashes), a
  missing row count (OpenSim reads no row), a column count that disagrees with the column line
  and a row count below the number of rows (OpenSim would misread or drop rows); a row count
  above it is tolerated (OpenSim reads the rows there are). A key given twice, or a count given
  twice with two values (OpenSim would take the last), is refused.

Every problem in a file raises :class:`~pipeline.errors.UnloaderError` naming the file, the
line and (for a cell) the column number; nothing else escapes for a malformed file.

Speed. Only the head (through the column names) is decoded as text; the block of numbers is
read from the file's bytes by a compiled kernel (:mod:`pipeline.opensim.fast_text`: correctly
rounded, bit for bit what Python's ``float`` reads) when it is plain — every row its numbers,
nothing else. Anything unusual (a word, ``nan``, a short row, a stray byte) leaves the file to
the general path above, which names the problem. Writing formats the numbers the same way,
compiled.
"""

from __future__ import annotations

import io
import logging
import math
import os
import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError, read_input_bytes
from pipeline.files import atomic_write_bytes
from pipeline.opensim import fast_text
from pipeline.trial import Table

#: Header keys OpenSim writes; they may be written ``key=value`` or ``key value``.
KNOWN_HEADER_KEYS = ("version", "nRows", "nColumns", "inDegrees", "DataType", "OpenSimVersion")

#: The keys under which OpenSim's legacy reader (``Storage::parseHeaders``, case-sensitive) takes
#: the row and the column count (time included) of a version 0/1 file: ``nRows``/``nColumns``
#: (OpenSim 3-4), ``datarows``/``datacolumns`` (SIMM and OpenSim 1-2), ``nr``/``nc``. Both are
#: kept in the header under ``nRows``/``nColumns`` whatever the spelling.
COUNT_KEYS = {"nRows": ("nRows", "datarows", "nr"), "nColumns": ("nColumns", "datacolumns", "nc")}
_COUNT_OF = {spelling: key for key, spellings in COUNT_KEYS.items() for spelling in spellings}
_COUNT_WORD = {"nRows": "row count", "nColumns": "column count"}

#: ``_``-separated name tokens (lower case) that mark a column as *not* an angle: translations
#: (``pelvis_tx``, ``pf_tx_r``), force/point/torque components of GRF and joint-reaction files
#: (``ground_force_vx``, ``ground_force_px``, ``ground_torque_x``, ``..._fx``, ``..._mx``),
#: generalized forces and actuator outputs.
NON_ANGLE_TOKENS = frozenset(
    """tx ty tz x y z vx vy vz px py pz fx fy fz mx my mz
    force forces torque moment reserve residual activation length power""".split()
)

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_SEPARATOR_NAME = {"\t": "tab", ",": "comma", None: "space"}

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- column names


def normalise_column_name(name: str) -> str:
    """The plain name of a storage column: OpenSim 4 component paths shortened.

    ``/jointset/<joint>/<coordinate>/value`` becomes ``<coordinate>``, ``.../speed`` becomes
    ``<coordinate>_speed``; ``/forceset/<force>[/<output>]`` becomes ``<force>[_<output>]``;
    any other path keeps its components after the first, joined by ``_``. Plain names are
    returned unchanged (surrounding spaces removed).

    Example
    -------
    >>> normalise_column_name("/jointset/knee_r/knee_angle_r/value")
    'knee_angle_r'
    >>> normalise_column_name("/jointset/knee_r/knee_angle_r/speed")
    'knee_angle_r_speed'
    >>> normalise_column_name("/forceset/soleus_r")
    'soleus_r'
    """
    name = name.strip()
    if not name.startswith("/"):
        return name
    parts = [p for p in name.split("/") if p]
    if not parts:
        return name
    if parts[0] == "jointset" and len(parts) >= 3:
        parts = parts[2:]
    elif len(parts) >= 2:
        parts = parts[1:]
    if len(parts) > 1 and parts[-1] == "value":
        parts = parts[:-1]
    return "_".join(parts)


def is_rotational_name(name: str) -> bool:
    """Default rule: is the column ``name`` an angle (deg in a file with ``inDegrees=yes``)?

    A column is *not* rotational when it is ``time``, when it is an OpenSim path outside
    ``/jointset`` (forces, activations, ...), or when one of its ``_``-separated tokens (case
    ignored) is in :data:`NON_ANGLE_TOKENS`: translations (``pelvis_tx``, ``pf_tx_r``),
    force/point/torque components (``ground_force_vy``, ``ground_force_px``,
    ``ground_torque_x``, ``knee_r_on_tibia_r_in_tibia_r_fx``), generalized forces
    (``knee_angle_r_moment``, ``pelvis_tx_force``), reserves and residuals. Every other
    column, including ``<coordinate>_speed``, is rotational. Pass ``rotational=`` to
    :func:`read_storage` when the model's own list is known.

    Example
    -------
    >>> is_rotational_name("knee_angle_r"), is_rotational_name("pelvis_tx")
    (True, False)
    >>> is_rotational_name("ground_force_vy"), is_rotational_name("pf_l_r3")
    (False, True)
    """
    stripped = name.strip()
    if stripped.lower() == "time":
        return False
    if stripped.startswith("/") and not stripped.startswith("/jointset/"):
        return False
    tokens = re.split(r"[_/]+", normalise_column_name(stripped).lower())
    return not any(token in NON_ANGLE_TOKENS for token in tokens)


def rotational_mask(columns: Iterable[str], rotational: Iterable[str] | None = None) -> list[bool]:
    """Which ``columns`` are rotational: by the given set of names, or by the default rule.

    With a set, a column is rotational when its name, or its name without a ``_speed``
    suffix, is in the set.

    Example
    -------
    >>> rotational_mask(["knee_angle_r", "knee_angle_r_speed", "pelvis_tx"], {"knee_angle_r"})
    [True, True, False]
    """
    if rotational is None:
        return [is_rotational_name(c) for c in columns]
    names = set(rotational)
    return [c in names or (c.endswith("_speed") and c[: -len("_speed")] in names) for c in columns]


# --------------------------------------------------------------------------- reading


def read_storage(
    path: str | os.PathLike,
    *,
    rotational: Iterable[str] | None = None,
    min_rows: int = 1,
    allow_nan: bool = False,
) -> Table:
    """Read an OpenSim ``.mot``/``.sto`` file into a :class:`~pipeline.trial.Table` (SI units).

    ``rotational``: names of the rotational coordinates (the model knows them); None uses
    :func:`is_rotational_name`. Only rotational columns are converted to rad when the file
    declares ``inDegrees=yes``. ``min_rows``: fewer data rows is an error. ``allow_nan``: a
    ``nan``/``inf`` data cell is read as NaN/inf (OpenSim writes them where an analysis failed
    on a frame, e.g. a static optimisation) instead of being an error; time must stay finite.

    Raises UnloaderError (file, line, column) for: a missing file, no ``endheader``, a bad
    header value, legacy header counts OpenSim would misread (module docstring), a first column
    not named ``time``, empty or duplicated column names, a row with the wrong number of
    cells, a non-numeric or non-finite cell, time not strictly increasing, too few rows.

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> ik = read_storage(shipped_file("datasets", "subject01/subject01_walk1_ik.mot"))
    >>> ik.data.shape, ik.in_degrees
    ((73, 23), True)
    >>> round(float(ik.column("knee_angle_r")[0]), 4)  # -55.246 deg in the file
    -0.9642
    """
    path = Path(path)
    raw = read_input_bytes(path, "a storage file")
    text = None
    lines = offset = body = None
    if fast_text.wanted(len(raw)):  # the head decoded, the numbers read from the bytes by the compiled kernel
        lines, offset = _head_of_bytes(raw)
    elif len(raw) >= _PANDAS_LOADED_FROM_BYTES and raw.isascii() and b"\x00" not in raw:
        lines, start = _head_of_bytes(raw)  # a large ASCII file whose numbers pandas reads: only its head decoded
        body = raw[start:] if lines is not None else None
    if lines is None:
        offset = None
        text = _decode_text(raw, path)
        lines, body = _head(text)  # the lines up to the column names, the numbers' text after them
    if lines is None:
        lines = _split_lines(text)
    end = _endheader_index(lines, path)
    header, key_lines, spelling = _parse_header(lines[:end], path)
    column_index = _column_line_index(lines, end, path)
    separator = _separator_of(lines[column_index])
    raw_names = _split_fields(lines[column_index], separator)
    names = _column_names(raw_names, path, column_index + 1)
    time = data = None
    if offset is not None:  # a plain block, by the compiled kernel (None: anything unusual)
        declared = header.get("nRows")  # room for the rows the header declares (validated digits), if any
        fast = fast_text.parse_block(raw, len(names), separator, offset,
                                     rows=int(declared) if declared is not None and len(declared) < 12 else None)
        if fast is not None:
            time, data, block_lines = fast
            row_lines = block_lines + (column_index + 1)
    elif body is not None:  # a large plain block, by pandas' C reader (None for any non-finite value)
        fast = _parse_block(body, separator, len(names))
        if fast is not None:
            values, block_lines = fast
            row_lines = block_lines + (column_index + 1)
            time, data = values[:, 0].copy(), values[:, 1:].copy()
    if time is None:
        if text is None:
            text = _decode_text(raw, path)
        lines = lines if body is None and offset is None else _split_lines(text)
        rows = [(number, text) for number, text in enumerate(lines[column_index + 1 :], column_index + 2) if text.strip()]
        values = _parse_numbers(rows, separator, names, path, allow_nan)
        row_lines = np.array([number for number, _ in rows], dtype=int)
        time, data = values[:, 0].copy(), values[:, 1:].copy()
    _check_counts(header, key_lines, spelling, len(row_lines), len(names), path, column_index + 1)
    if len(row_lines) < min_rows:
        raise UnloaderError(
            f"only {len(row_lines)} data row(s); at least {min_rows} needed", file=path, line=column_index + 1
        )
    _check_time_increasing(time, row_lines, path)
    in_degrees = opensim_in_degrees(header, path)
    columns = names[1:]
    if rotational is None:  # the default rule sees the raw names (paths outside /jointset)
        mask = [is_rotational_name(raw) for raw in raw_names[1:]]
    else:
        mask = rotational_mask(columns, rotational)
    if in_degrees and any(mask):
        data[:, mask] = np.deg2rad(data[:, mask])
    return Table(
        time=time,
        columns=columns,
        data=data,
        in_degrees=in_degrees,
        header=header,
        path=path,
        raw_columns=list(raw_names[1:]),
        rotational=mask,
        row_lines=row_lines,
        column_line=column_index + 1,
        header_lines=dict(key_lines),
    )


def _split_lines(text: str) -> list[str]:
    return [line.rstrip("\r") for line in text.split("\n")]


_HEAD_LINES = 64  # lines split off first to find the header and the column names


def _head(text: str) -> tuple[list[str] | None, bytes | None]:
    """(the lines through the column-name line, the UTF-8 text after it) when both are found
    in the file's first lines and more lines follow; else (None, None): split the whole file."""
    parts = text.split("\n", _HEAD_LINES)
    if len(parts) <= _HEAD_LINES:
        return None, None
    lines = [line.rstrip("\r") for line in parts[:-1]]
    end = next((i for i, line in enumerate(lines) if _strip_header_line(line).lower() == "endheader"), None)
    if end is None:
        return None, None
    column = next((i for i in range(end + 1, len(lines)) if lines[i].strip()), None)
    if column is None:
        return None, None
    offset = sum(len(part) + 1 for part in parts[: column + 1])
    return lines[: column + 1], text[offset:].encode("utf-8")


_PANDAS_FROM_BYTES = 24 << 20  # a block this large pays for importing pandas (~0.3 s) in a process without it
_PANDAS_LOADED_FROM_BYTES = 1 << 20  # with pandas already imported (a batch worker), any large block


def _parse_block(body: bytes, separator: str | None, n_columns: int):
    """(values, 1-based line of each row within the block) by pandas' C reader, or None (used without
    the compiled kernel of :mod:`pipeline.opensim.fast_text`, i.e. without numba or with UNLOADER_NUMBA=0).

    For large numeric blocks (a 10,000-frame trial's 600 Hz GRF is ~30 MB) pandas' C parser is
    ~4x faster than ``np.fromstring``, with correctly rounded doubles. It is used only where it
    pays (pandas already imported, or a block large enough for its import) and only for a plain
    block: every line a row of ``n_columns`` finite numbers, no blank lines. Anything else —
    a short or long row, a word, ``nan``, a blank line — returns None and the reader's general
    path, which names the problem with its line, takes over.
    """
    import sys

    if len(body) < (_PANDAS_LOADED_FROM_BYTES if "pandas" in sys.modules else _PANDAS_FROM_BYTES):
        return None
    n_lines = body.count(b"\n") + (0 if body.endswith(b"\n") else 1)
    import io
    import warnings

    import pandas as pd

    sep = {"\t": "\t", ",": ","}.get(separator, r"\s+")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # float_precision: deprecated in pandas 3, where round trip is the default
            frame = pd.read_csv(io.BytesIO(body), sep=sep, header=None, engine="c", skip_blank_lines=False,
                                float_precision="round_trip", dtype=float)
    except (ValueError, pd.errors.ParserError):
        return None
    values = frame.to_numpy(dtype=float)
    if values.shape != (n_lines, n_columns) or not np.isfinite(values).all():
        return None
    return values, np.arange(1, n_lines + 1)


def _head_of_bytes(raw: bytes) -> tuple[list[str] | None, int | None]:
    """(the decoded lines through the column-name line, the byte offset after that line), found in
    the first :data:`_HEAD_LINES` lines; (None, None) when they are not there or their bytes are not
    clean UTF-8 text (then decoding the whole file names the problem). The numbers after the
    offset are not decoded: the compiled kernel reads them as bytes."""
    lines, position, end = [], 0, None
    for _ in range(_HEAD_LINES):
        stop = raw.find(b"\n", position)
        if stop < 0:
            return None, None
        chunk = raw[position:stop]
        position = stop + 1
        if b"\x00" in chunk:
            return None, None
        try:
            line = chunk.decode("utf-8")
        except UnicodeDecodeError:
            return None, None
        if not lines and line.startswith("\ufeff"):
            line = line[1:]
        lines.append(line.rstrip("\r"))
        if end is None:
            if _strip_header_line(lines[-1]).lower() == "endheader":
                end = len(lines) - 1
        elif lines[-1].strip():
            return lines, position
    return None, None


def _decode_text(raw: bytes, path: Path) -> str:
    """The file's text: UTF-8, except that a header (through its ``endheader`` line) that is not
    UTF-8 is read as Windows-1252/Latin-1, as a Windows exporter writes its comments (``°``, ``ü``,
    ``©``) and as OpenSim reads them (byte-wise: only its ``key=value`` lines matter)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        text, bad = None, exc.start
        head_end = _endheader_end(raw)
        if head_end is not None and exc.start < head_end:
            try:
                text = raw[:head_end].decode("cp1252", errors="replace") + raw[head_end:].decode("utf-8")
                log.info("%s: its header is not UTF-8 text; read as Windows-1252 (Latin-1)", path)
            except UnicodeDecodeError as body:
                bad = head_end + body.start
        if text is None:
            line = raw[:bad].count(b"\n") + 1
            column = bad - (raw.rfind(b"\n", 0, bad) + 1) + 1
            raise UnloaderError("not a text file (invalid UTF-8 byte)", file=path, line=line, column=column) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    if "\x00" in text:
        before = text[: text.index("\x00")]
        raise UnloaderError("not a text file (NUL byte)", file=path, line=before.count("\n") + 1)
    return text


def _endheader_end(raw: bytes) -> int | None:
    """Byte offset just after the ``endheader`` line (any case, surrounding blanks), or None."""
    match = re.search(rb"(?im)^[ \t]*endheader[ \t]*\r?$\n?", raw[:1 << 20])
    return match.end() if match else None


def _endheader_index(lines: list[str], path: Path) -> int:
    for index, line in enumerate(lines):
        if _strip_header_line(line).lower() == "endheader":
            return index
    raise UnloaderError(
        "no 'endheader' line: an OpenSim storage header must end with a line 'endheader'",
        file=path,
        line=len(lines),
    )


def _strip_header_line(line: str) -> str:
    """A header line without surrounding blanks and trailing empty fields (tabs, commas)."""
    return line.strip().rstrip(",\t ").strip()


def _parse_header(lines: list[str], path: Path) -> tuple[dict[str, str], dict[str, int], dict[str, str]]:
    """Header entries (original key spelling; the counts under ``nRows``/``nColumns``), the line
    number of each known key (lower case) and the spelling each count was written with
    (``{"nRows": "datarows"}``; a case variant OpenSim does not read under ``"?<key>"``)."""
    header: dict[str, str] = {}
    key_lines: dict[str, int] = {}
    spelling: dict[str, str] = {}
    comments: list[str] = []
    known = {k.lower(): k for k in KNOWN_HEADER_KEYS if k not in COUNT_KEYS}
    entry_keys = known | {k.lower(): k for k in _COUNT_OF}
    for number, line in enumerate(lines, 1):
        text = _strip_header_line(line)
        if not text:
            continue
        key, value = _header_entry(text, entry_keys)
        if key is None:
            if number == 1 or (text.split()[0] == "name" and "name" not in header):
                header["name"] = text[4:].strip() if text.split()[0] == "name" else text  # OpenSim: "name <file>"
            else:
                comments.append(text)
            continue
        if key in _COUNT_OF:
            _take_count(_COUNT_OF[key], key, value, number, header, key_lines, spelling, path)
            continue
        if key.lower() in entry_keys and key.lower() not in known:  # nrows, DataColumns: not a count for OpenSim
            spelling.setdefault(f"?{_COUNT_OF[entry_keys[key.lower()]]}", f"{key!r} on line {number}")
        if key.lower() in known:
            if key.lower() in key_lines:
                raise UnloaderError(f"header key {key!r} appears twice", file=path, line=number)
            key = known[key.lower()]  # one spelling (version, indegrees -> inDegrees) for every reader
            key_lines[key.lower()] = number
        header[key] = value
    if comments:
        header["comments"] = "\n".join(comments)
    _check_header_values(header, key_lines, path)
    return header, key_lines, spelling


def _take_count(key: str, written: str, value: str, number: int, header: dict[str, str], key_lines: dict[str, int],
                spelling: dict[str, str], path: Path) -> None:
    """Record a row or column count (``key`` nRows/nColumns) written as ``written``. A key given twice is
    refused; the same count under two spellings (``nRows=5`` and ``datarows 5``) is taken, two different
    ones are refused (OpenSim takes the last)."""
    if key.lower() in key_lines:
        first = spelling[key]
        if first == written:
            raise UnloaderError(f"header key {written!r} appears twice", file=path, line=number)
        if header[key] == value:
            return
        raise UnloaderError(
            f"the {_COUNT_WORD[key]} is given twice: {first}={header[key]} on line {key_lines[key.lower()]}, "
            f"{written}={value} here (keep one)", file=path, line=number)
    header[key] = value
    key_lines[key.lower()] = number
    spelling[key] = written


def _header_entry(text: str, known: dict[str, str]) -> tuple[str | None, str]:
    if "=" in text:
        key, value = (part.strip() for part in text.split("=", 1))
        if key and not any(c.isspace() for c in key):
            return key, value
        return None, ""
    tokens = text.split()
    if len(tokens) == 2 and tokens[0].lower() in known:
        return tokens[0], tokens[1]
    return None, ""


def _header_value(header: dict[str, str], key: str) -> str | None:
    for k, v in header.items():
        if k.lower() == key.lower():
            return v
    return None


def _check_header_values(header: dict[str, str], key_lines: dict[str, int], path: Path) -> None:
    for key in ("version", "nRows", "nColumns"):
        value = _header_value(header, key) if key == "version" else header.get(key)
        if value is not None and not re.fullmatch(r"\d+", value):
            raise UnloaderError(
                f"header {key.lower()} must be a non-negative integer, not {value!r}", file=path,
                line=key_lines[key.lower()],
            )
    value = _header_value(header, "inDegrees")
    if value is not None and value.lower() not in ("yes", "no", "true", "false"):
        raise UnloaderError(f"header inDegrees must be yes or no, not {value!r}", file=path, line=key_lines["indegrees"])
    value = _header_value(header, "DataType")
    if value is not None and value.lower() != "double":
        raise UnloaderError(
            f"DataType={value} is not supported: only scalar (double) columns can be read",
            file=path,
            line=key_lines["datatype"],
        )


def header_version(header: dict[str, str]) -> int:
    """The storage format version of a header (0 when there is no ``version`` line)."""
    value = _header_value(header, "version")
    return int(value) if value is not None else 0


def opensim_in_degrees(header: dict[str, str], path: Path | None) -> bool:
    """Whether OpenSim 4.6 reads the file's angles as degrees (see the module docstring).

    Example
    -------
    >>> opensim_in_degrees({"nRows": "3"}, Path("walk.mot")), opensim_in_degrees({"version": "1"}, Path("walk.mot"))
    (True, False)
    """
    if path is not None and ".mot" in path.name.lower() and header_version(header) < 1:
        return True  # OpenSim: "Motion files from SIMM are in degrees"
    value = _header_value(header, "inDegrees")
    return value is not None and value.lower() in ("yes", "true")


def units_note(table: Table) -> str:
    """How the angles' unit of a read storage file was decided, in words (for ``unloader inspect``).

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> units_note(read_storage(shipped_file("datasets", "subject01/subject01_walk1_ik.mot")))
    'file declares inDegrees=yes'
    """
    value = _header_value(table.header, "inDegrees")
    simm = table.path is not None and ".mot" in table.path.name.lower() and header_version(table.header) < 1
    if value is None:
        unit = "degrees" if table.in_degrees else "radians"
        why = " (a .mot without a version line)" if simm else ""
        return f"no inDegrees line: taken as {unit}, as OpenSim does{why}"
    if simm and value.lower() in ("no", "false"):
        return "file declares inDegrees=no, but OpenSim reads a .mot without a version line in degrees: taken as degrees"
    return f"file declares inDegrees={'yes' if table.in_degrees else 'no'}"


def _column_line_index(lines: list[str], end: int, path: Path) -> int:
    for index in range(end + 1, len(lines)):
        if lines[index].strip():
            return index
    raise UnloaderError("no line of column names after 'endheader'", file=path, line=end + 1)


def _separator_of(line: str) -> str | None:
    """The separator of the column-name line: tab, comma, or None for runs of spaces."""
    if "\t" in line:
        return "\t"
    if "," in line:
        return ","
    return None


def _split_fields(line: str, separator: str | None) -> list[str]:
    """Cells of one line, stripped, without trailing empty fields."""
    if separator is None:
        fields = re.split(r"[ \t]+", line.strip(" \t"))
    else:
        fields = [f.strip(" \t") for f in line.split(separator)]
    while fields and fields[-1] == "":
        fields.pop()
    return fields


def _column_names(raw_names: list[str], path: Path, line: int) -> list[str]:
    if not raw_names or raw_names[0].lower() != "time":
        found = raw_names[0] if raw_names else ""
        raise UnloaderError(f"the first column must be 'time', not {found!r}", file=path, line=line, column=1)
    for index, name in enumerate(raw_names, 1):
        if not name:
            raise UnloaderError("empty column name", file=path, line=line, column=index)
    names = ["time"] + [normalise_column_name(n) for n in raw_names[1:]]
    first_seen: dict[str, int] = {}
    for index, name in enumerate(names, 1):
        if name in first_seen:
            other = first_seen[name]
            same = raw_names[other - 1] == raw_names[index - 1]
            what = f"column {name!r}" if same else f"columns {raw_names[other - 1]!r} and {raw_names[index - 1]!r} (both {name!r})"
            raise UnloaderError(
                f"duplicated {what}: also column {other}", file=path, line=line, column=index
            )
        first_seen[name] = index
    return names


def _parse_numbers(rows: list[tuple[int, str]], separator: str | None, names: list[str], path: Path,
                   allow_nan: bool = False) -> np.ndarray:
    """The (rows, columns) numbers: numpy's C parser, then a line-by-line check to locate problems."""
    n_columns = len(names)
    if not rows:
        return np.empty((0, n_columns))
    values = _parse_fast(rows, separator, n_columns)
    if values is not None:
        return values
    return _parse_line_by_line(rows, separator, names, path, allow_nan)


_NUMBER_CHARS = str.maketrans("", "", "0123456789+-.eE \t\r\n,")


def _parse_fast(rows: list[tuple[int, str]], separator: str | None, n_columns: int) -> np.ndarray | None:
    """Fast path (numpy's C number parser); None when anything is unusual (the slow path then
    names the problem): a row with another number of cells, a character that is not part of
    a decimal number (nan, inf, quotes, letters), or text strtod does not read to its end."""
    lines = [line for _, line in rows]
    if separator is None:
        counts = [len(line.split()) for line in lines]
    else:
        counts = [line.rstrip(" \t\r").count(separator) + 1 for line in lines]
    if min(counts) != n_columns or max(counts) != n_columns:
        return None
    text = "\n".join(lines)
    if text.translate(_NUMBER_CHARS):
        return None
    if separator == ",":
        text = text.replace(",", " ")
    try:
        values = np.fromstring(text, sep=" ")  # C strtod over the whole text
    except ValueError:  # unmatched data, e.g. "1.2.3" or "--5"
        return None
    if values.size != len(lines) * n_columns:
        return None
    values = values.reshape(len(lines), n_columns)
    if not np.isfinite(values).all():
        return None
    return values


def _parse_line_by_line(rows: list[tuple[int, str]], separator: str | None, names: list[str], path: Path,
                        allow_nan: bool = False) -> np.ndarray:
    values = np.empty((len(rows), len(names)))
    for index, (number, line) in enumerate(rows):
        cells = _split_fields(line, separator)
        if len(cells) != len(names):
            raise UnloaderError(
                f"{len(cells)} value(s) on this row but {len(names)} column names "
                f"({_SEPARATOR_NAME[separator]}-separated)",
                file=path,
                line=number,
            )
        for column, cell in enumerate(cells):
            values[index, column] = _number(cell, path, number, column + 1, names[column], allow_nan and column > 0)
    return values


def _number(cell: str, path: Path, line: int, column: int, name: str, allow_nan: bool = False) -> float:
    if _NUMBER.fullmatch(cell):
        value = float(cell)
        if math.isfinite(value) or allow_nan:
            return value
        raise UnloaderError(f"{cell!r} in column {name!r} overflows to infinity", file=path, line=line, column=column)
    if _NON_FINITE.fullmatch(cell):
        if allow_nan:
            return float(cell)
        raise UnloaderError(f"{cell!r} in column {name!r} is not a finite number", file=path, line=line, column=column)
    if cell == "":
        raise UnloaderError(f"empty cell in column {name!r}", file=path, line=line, column=column)
    shown = cell if len(cell) <= 30 else cell[:27] + "..."
    raise UnloaderError(f"{shown!r} in column {name!r} is not a number", file=path, line=line, column=column)


def _check_counts(
    header: dict[str, str], key_lines: dict[str, int], spelling: dict[str, str], n_rows: int, n_columns: int,
    path: Path, column_line: int
) -> None:
    """The legacy (version 0/1) header counts OpenSim's reader relies on; later versions ignore them.

    ``spelling``: how each count was written (``datarows``, ``nRows``, ...), from :func:`_parse_header`.
    """
    if header_version(header) >= 2:
        return  # OpenSim's STOFileAdapter ignores nRows and nColumns
    declared_rows = header.get("nRows")
    declared_columns = header.get("nColumns")
    rows_key, columns_key = spelling.get("nRows", "nRows"), spelling.get("nColumns", "nColumns")
    legacy = "a version 0/1 header (OpenSim's legacy reader)"
    variants = [v for k, v in spelling.items() if k.startswith("?") and k[1:] not in header]  # in the file's order
    hint = f"; {' and '.join(variants)} not read: OpenSim's header keys are case-sensitive" if variants else ""
    if declared_rows is None and declared_columns is None:
        raise UnloaderError(
            f"no row or column count (nRows/nColumns, or datarows/datacolumns) in {legacy}: OpenSim 4.6 refuses "
            f"it{hint} (add nRows={n_rows} and nColumns={n_columns}, time included, or version=3)",
            file=path,
            line=column_line - 1,
        )
    if declared_columns is None:
        raise UnloaderError(
            f"no column count (nColumns or datacolumns) in {legacy}: OpenSim 4.6 cannot read it{hint} "
            f"(add nColumns={n_columns}, time included)",
            file=path,
            line=key_lines["nrows"],
        )
    if declared_rows is None:
        raise UnloaderError(
            f"no row count (nRows or datarows) in {legacy}: OpenSim 4.6 would read no row{hint} (add nRows={n_rows})",
            file=path,
            line=key_lines["ncolumns"],
        )
    if int(declared_columns) != n_columns:
        raise UnloaderError(
            f"header declares {columns_key}={declared_columns} but line {column_line} names "
            f"{n_columns} column(s) (time included): OpenSim 4.6 reads {columns_key} numbers per row and "
            f"would misread this version 0/1 file (write {columns_key}={n_columns}, or version=3)",
            file=path,
            line=key_lines["ncolumns"],
        )
    if int(declared_rows) < n_rows:
        raise UnloaderError(
            f"header declares {rows_key}={declared_rows} but the file has {n_rows} data row(s): OpenSim 4.6 would "
            f"read only the first {declared_rows} (write {rows_key}={n_rows})",
            file=path,
            line=key_lines["nrows"],
        )


def _check_time_increasing(time: np.ndarray, row_lines: np.ndarray, path: Path) -> None:
    steps = np.diff(time)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise UnloaderError(
            f"time is not strictly increasing: {float(time[k])!r} s after {float(time[k - 1])!r} s",
            file=path,
            line=int(row_lines[k]),
            column=1,
        )


# --------------------------------------------------------------------------- writing


def write_storage(path: str | os.PathLike, table: Table, *, name: str | None = None) -> Path:
    """Write ``table`` as an OpenSim 4 ``.sto`` (radians, tab-separated, full precision), atomically.

    The header is the storage name, ``version=1``, ``nRows``, ``nColumns`` (time included),
    ``inDegrees=no`` and ``endheader``; every number is written as ``repr``'s text, the shortest that
    reads back to the same double (compiled, :mod:`pipeline.opensim.fast_text`, the same bytes; without
    numba: ``repr``), so read -> write -> read returns identical arrays. The file is written to a
    temporary file in the same directory and renamed over ``path``.

    Example
    -------
    >>> import tempfile, numpy as np
    >>> from pipeline.trial import Table
    >>> t = Table(np.array([0.0, 0.01]), ["knee_angle_r"], np.array([[0.1], [0.2]]), False)
    >>> out = write_storage(Path(tempfile.mkdtemp()) / "knee.sto", t)
    >>> read_storage(out).column("knee_angle_r").tolist()
    [0.1, 0.2]
    """
    path = Path(path)
    time = np.asarray(table.time, dtype=float)
    data = np.asarray(table.data, dtype=float).reshape(len(time), -1)
    _check_writable(time, list(table.columns), data)
    title = name or table.header.get("name") or path.stem
    title = " ".join(str(title).split()) or path.stem
    lines = [
        title,
        "version=1",
        f"nRows={len(time)}",
        f"nColumns={data.shape[1] + 1}",
        "inDegrees=no",
        "endheader",
        "\t".join(["time", *table.columns]),
    ]
    head = ("\n".join(lines) + "\n").encode("utf-8")
    atomic_write_bytes(path, [head, *_number_rows(time, data)])  # the pieces written as they are, not joined
    return path


def _number_rows(time: np.ndarray, data: np.ndarray) -> list:
    """The data rows' text in pieces (bytes-like): time and the columns, tab-separated, each number the
    shortest text that reads back to the same double, ``repr``'s (compiled when numba is there, else
    ``repr`` itself)."""
    body = np.column_stack([time, data])
    if not len(body):
        return []
    if fast_text.wanted(body.size * 18):  # ~18 bytes a number
        return fast_text.format_parts(body)
    # one %-format over every number: the same repr text as row by row, without a join per row
    row = "\t".join(["%r"] * body.shape[1])
    return [("\n".join([row] * len(body)) % tuple(body.ravel().tolist()) + "\n").encode("ascii")]


def write_columns(
    path: str | os.PathLike, time: np.ndarray, columns: list[str], data: np.ndarray, *, name: str | None = None
) -> Path:
    """Write time (s) and SI columns as an OpenSim ``.sto``; see :func:`write_storage`.

    Example
    -------
    >>> import tempfile, numpy as np
    >>> out = write_columns(Path(tempfile.mkdtemp()) / "f.sto", np.arange(3) / 100, ["f"], np.ones((3, 1)))
    >>> read_storage(out).data.shape
    (3, 1)
    """
    table = Table(np.asarray(time, dtype=float), list(columns), np.asarray(data, dtype=float), False)
    return write_storage(path, table, name=name)


def _check_writable(time: np.ndarray, columns: list[str], data: np.ndarray) -> None:
    if time.ndim != 1 or data.shape != (len(time), len(columns)):
        raise ValueError(f"data shape {data.shape} does not match {len(time)} times x {len(columns)} columns")
    if not (np.isfinite(time).all() and np.isfinite(data).all()):
        raise ValueError("cannot write non-finite values to a storage file")
    if time.size > 1 and not (np.diff(time) > 0).all():
        raise ValueError("time must be strictly increasing")
    for column in columns:
        if not column or "\t" in column or "\n" in column or "\r" in column or column != column.strip():
            raise ValueError(f"column name {column!r} cannot be written to a tab-separated file")
    if len(set(columns)) != len(columns) or "time" in columns:
        raise ValueError("column names must be unique and not 'time'")

