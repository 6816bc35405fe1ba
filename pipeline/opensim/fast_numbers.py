"""The numeric block of a storage file parsed in one compiled pass over its bytes (numba).

One pass finds the rows (lines with a number on them), checks that each has exactly the
expected number of cells (and of separators, for a tab- or comma-separated file), and
converts each cell. A cell of at most 19 significant digits whose value is ``w·10^q`` with
``w ≤ 2^53`` and ``|q| ≤ 22`` is converted by Clinger's fast path (one exact power of ten and
one correctly rounded multiplication or division: the correctly rounded value, the same as
``strtod``'s); any other cell (longer mantissas, as ``repr`` writes for most doubles, large
exponents) is copied out and converted afterwards by ``np.fromstring`` (C ``strtod``, also
correctly rounded). So the numbers are bit for bit those the reader's ``np.fromstring`` over
the whole block gives; only the work differs: a file written with ~8 decimals (force plates,
OpenSim's own) takes the fast path throughout, one of 17-digit ``repr`` values mostly not.

Anything unusual — a character that is not part of a decimal number, a malformed number, a
row with another number of cells, a non-finite value — makes :func:`parse_block` return
None, and the reader's general path (which names the problem) takes over.
"""

from __future__ import annotations

import numpy as np

_KERNEL = None

# exact doubles 1e0 … 1e22 (every power of ten up to 10^22 is a double)
_POWERS = np.array([10.0**k for k in range(23)])
_TWO_53 = 1 << 53


def _scan(buf, separator, n_columns, powers, values, row_starts, slow_index, slow_text):
    """Parse ``buf`` (uint8) into ``values`` (flat, row after row, preallocated for the worst case).

    Returns (rows, slow, length): rows parsed (−1: not a plain numeric block), how many cells
    were left for a correctly rounded general conversion (their value slots in ``slow_index``,
    their text copied into ``slow_text``, space-separated, ``length`` bytes in all).
    ``separator``: 0 whitespace, 9 tab, 44 comma.
    """
    n = buf.shape[0]
    i = 0
    row = 0
    slow = 0
    length = 0
    line_number = 0
    capacity = values.shape[0] // n_columns
    while i < n:
        line_number += 1
        cells = 0
        separators = 0
        while i < n and buf[i] != 10:
            c = buf[i]
            if c == 32 or c == 9 or c == 13:
                if c == separator:
                    separators += 1
                i += 1
                continue
            if c == 44:
                if separator != 44:
                    return -1, 0, 0
                separators += 1
                i += 1
                continue
            # a number: [+-] digits [. digits] [(e|E) [+-] digits]
            if cells >= n_columns or row >= capacity:
                return -1, 0, 0
            start = i
            negative = False
            if c == 43 or c == 45:
                negative = c == 45
                i += 1
            w = np.uint64(0)
            significant = 0
            dropped = 0  # integer digits beyond the 19 kept (each a factor 10)
            fraction = 0  # fraction digits kept (each a factor 1/10)
            digits = 0
            while i < n and 48 <= buf[i] <= 57:
                d = buf[i] - 48
                digits += 1
                if significant < 19:
                    if significant > 0 or d != 0:
                        w = w * np.uint64(10) + np.uint64(d)
                        significant += 1
                else:
                    dropped += 1
                i += 1
            exact = True
            if i < n and buf[i] == 46:
                i += 1
                while i < n and 48 <= buf[i] <= 57:
                    d = buf[i] - 48
                    digits += 1
                    if significant < 19:
                        if significant > 0 or d != 0:
                            w = w * np.uint64(10) + np.uint64(d)
                            significant += 1
                        fraction += 1
                    elif d != 0:
                        exact = False  # a non-zero digit beyond 19: strtod decides
                    i += 1
            if digits == 0:
                return -1, 0, 0
            exponent = 0
            if i < n and (buf[i] == 101 or buf[i] == 69):
                i += 1
                exponent_negative = False
                if i < n and (buf[i] == 43 or buf[i] == 45):
                    exponent_negative = buf[i] == 45
                    i += 1
                exponent_digits = 0
                while i < n and 48 <= buf[i] <= 57:
                    if exponent < 100000:
                        exponent = exponent * 10 + (buf[i] - 48)
                    exponent_digits += 1
                    i += 1
                if exponent_digits == 0:
                    return -1, 0, 0
                if exponent_negative:
                    exponent = -exponent
            if i < n and not (buf[i] == 10 or buf[i] == 32 or buf[i] == 9 or buf[i] == 13 or buf[i] == 44):
                return -1, 0, 0  # the number runs into another character
            q = exponent + dropped - fraction
            index = row * n_columns + cells
            if w == 0 and exact:
                values[index] = -0.0 if negative else 0.0
            elif exact and w <= np.uint64(_TWO_53) and -22 <= q <= 22 and dropped == 0:
                v = float(w)
                v = v * powers[q] if q >= 0 else v / powers[-q]
                values[index] = -v if negative else v
            else:
                slow_index[slow] = index
                slow += 1
                for k in range(start, i):
                    slow_text[length] = buf[k]
                    length += 1
                slow_text[length] = 32
                length += 1
            cells += 1
        if cells == 0:
            if separator == 44 and separators > 0:
                return -1, 0, 0  # a row of empty comma fields: the general path says so
        else:
            if cells != n_columns:
                return -1, 0, 0
            if separator != 0 and separators != n_columns - 1:
                return -1, 0, 0
            row_starts[row] = line_number
            row += 1
        i += 1  # past the newline
    return row, slow, length


def _kernel():
    global _KERNEL
    if _KERNEL is None:
        import numba

        _KERNEL = numba.njit(cache=True, nogil=True)(_scan)
    return _KERNEL


def available() -> bool:
    """True when the compiled parser can run (numba installed and not disabled)."""
    from pipeline.control import compiled

    return compiled.available()


def parse_block(body: bytes, separator: str | None, n_columns: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(values (rows, n_columns), line of each row counted from 1 at the block's first line), or None.

    ``body``: the bytes after the column-name line; ``separator``: None (whitespace), ``"\\t"``
    or ``","`` — as the storage reader found it on the column line.
    """
    if separator not in (None, "\t", ","):
        return None
    code = {None: 0, "\t": 9, ",": 44}[separator]
    buf = np.frombuffer(body, dtype=np.uint8)
    lines = body.count(b"\n") + 1
    values = np.empty(lines * n_columns)
    row_starts = np.empty(lines, dtype=np.int64)
    slow_index = np.empty(lines * n_columns, dtype=np.int64)
    slow_text = np.empty(len(body) + lines * n_columns + 1, dtype=np.uint8)
    rows, slow, length = _kernel()(buf, code, n_columns, _POWERS, values, row_starts, slow_index, slow_text)
    if rows <= 0:
        return None
    if slow:  # C strtod over the remaining cells (correctly rounded, as Python's float)
        converted = np.fromstring(slow_text[:length].tobytes(), sep=" ")
        if converted.size != slow:
            return None
        values[slow_index[:slow]] = converted
    values = values[: rows * n_columns].reshape(rows, n_columns)
    if not np.isfinite(values).all():
        return None
    return values, row_starts[:rows]
