"""The numeric block of a storage file parsed in one compiled pass over its bytes (numba).

One pass finds the rows (lines with a number on them), checks that each has exactly the
expected number of cells (and of separators, for a tab- or comma-separated file), and
converts each cell ``w·10^q`` (``w`` its at most 19 significant digits): by Clinger's fast path
when ``w ≤ 2^53`` and ``|q| ≤ 22`` (one exact power of ten, one correctly rounded operation),
else by the Eisel-Lemire algorithm (a 128-bit product with a table of powers of five, as in
fast_float; always exact for such ``w``: Mushtak & Lemire 2023). Cells with more than 19
non-zero significant digits are copied out and converted afterwards by ``np.fromstring``
(C ``strtod``). Every path gives the correctly rounded double (ties to even), so the numbers
are bit for bit those ``np.fromstring`` over the whole block gives (tests compare millions
of values, subnormals and every exponent range included); only the work differs.

Anything unusual — a character that is not part of a decimal number, a malformed number, a
row with another number of cells, a non-finite value — makes :func:`parse_block` return
None, and the reader's general path (which names the problem) takes over.
"""

from __future__ import annotations

import threading

import numpy as np

_KERNEL = None

# exact doubles 1e0 … 1e22 (every power of ten up to 10^22 is a double)
_POWERS = np.array([10.0**k for k in range(23)])
_TWO_53 = 1 << 53


def _power_of_five_table() -> tuple[np.ndarray, np.ndarray]:
    """5^q for q in [-342, 308] as 128-bit significands (MSB set), high and low words: the
    Eisel-Lemire table (fast_float's script/table_generation.py; negative powers rounded up)."""
    table = []
    for q in range(-342, 0):
        p5 = 5**-q
        z = p5.bit_length()
        c = ((1 << (z + 127)) // p5 + 1) if q >= -27 else ((1 << (2 * z + 128)) // p5 + 1)
        while c >= 1 << 128:
            c //= 2
        table.append(c)
    for q in range(0, 309):
        p5 = 5**q
        while p5 < 1 << 127:
            p5 *= 2
        while p5 >= 1 << 128:
            p5 //= 2
        table.append(p5)
    mask = (1 << 64) - 1
    return np.array([c >> 64 for c in table], dtype=np.uint64), np.array([c & mask for c in table], dtype=np.uint64)


_T_HI, _T_LO = _power_of_five_table()


def _full_multiplication(a, b):
    """(high, low) 64-bit words of the 128-bit product of two uint64."""
    m32 = np.uint64(0xFFFFFFFF)
    s32 = np.uint64(32)
    a_lo, a_hi = a & m32, a >> s32
    b_lo, b_hi = b & m32, b >> s32
    p0, p1, p2, p3 = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    middle = (p0 >> s32) + (p1 & m32) + (p2 & m32)
    low = (p0 & m32) | (middle << s32)
    high = p3 + (p1 >> s32) + (p2 >> s32) + (middle >> s32)
    return high, low


def _eisel_lemire(w, q, t_hi, t_lo):
    """The bits of the double nearest to w·10^q (w ≠ 0 of at most 19 digits, −342 ≤ q ≤ 308), ties
    to even: Eisel-Lemire as in fast_float's compute_float, whose 128-bit product is always
    sufficient for such w (Mushtak & Lemire 2023, "Fast number parsing without fallback")."""
    one = np.uint64(1)
    lz = 0
    top = np.uint64(1) << np.uint64(63)
    while not (w & top):
        w = w << one
        lz += 1
    index = q + 342
    high, low = _full_multiplication(w, t_hi[index])
    mask = np.uint64(0x1FF)  # 64 − 52 − 3 low bits of the high word
    if (high & mask) == mask:
        second_high, _ = _full_multiplication(w, t_lo[index])
        low = low + second_high
        if second_high > low:
            high = high + one
    upper = int(high >> np.uint64(63))
    shift = np.uint64(upper + 9)
    mantissa = high >> shift
    power2 = (((152170 + 65536) * q) >> 16) + 63 + upper - lz + 1023
    if power2 <= 0:  # subnormal
        if -power2 + 1 >= 64:
            return np.uint64(0)
        mantissa = mantissa >> np.uint64(-power2 + 1)
        mantissa = mantissa + (mantissa & one)
        mantissa = mantissa >> one
        exponent = np.uint64(0) if mantissa < (one << np.uint64(52)) else one
        return (mantissa & ((one << np.uint64(52)) - one)) | (exponent << np.uint64(52))
    if low <= one and -4 <= q <= 23 and (mantissa & np.uint64(3)) == one:
        if (mantissa << shift) == high:
            mantissa = mantissa & ~one
    mantissa = mantissa + (mantissa & one)
    mantissa = mantissa >> one
    if mantissa >= (np.uint64(2) << np.uint64(52)):
        mantissa = one << np.uint64(52)
        power2 += 1
    mantissa = mantissa & ~(one << np.uint64(52))
    if power2 >= 0x7FF:
        return np.uint64(0x7FF) << np.uint64(52)  # infinity
    return mantissa | (np.uint64(power2) << np.uint64(52))


def _scan(buf, separator, n_columns, powers, t_hi, t_lo, values, bits, row_starts, slow_index, slow_text):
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
            exact = True
            while i < n and 48 <= buf[i] <= 57:
                d = buf[i] - 48
                digits += 1
                if significant < 19:
                    if significant > 0 or d != 0:
                        w = w * np.uint64(10) + np.uint64(d)
                        significant += 1
                else:
                    dropped += 1
                    if d != 0:
                        exact = False
                i += 1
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
            elif exact and w <= np.uint64(_TWO_53) and -22 <= q <= 22:
                v = float(w)
                v = v * powers[q] if q >= 0 else v / powers[-q]
                values[index] = -v if negative else v
            elif exact and -342 <= q <= 308:
                word = _eisel_lemire(w, q, t_hi, t_lo)
                bits[index] = word | np.uint64(1 << 63) if negative else word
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


_KERNEL_LOCK = threading.Lock()  # threaded workers may parse at the same time


def _kernel():
    global _KERNEL
    if _KERNEL is None:
        with _KERNEL_LOCK:
            if _KERNEL is None:
                import numba

                jit = numba.njit(cache=True, nogil=True)
                g = globals()
                for helper in ("_full_multiplication", "_eisel_lemire"):  # compiled first: the scan calls them
                    g[helper] = jit(getattr(g[helper], "py_func", g[helper]))
                _KERNEL = jit(_scan)
    return _KERNEL


def available() -> bool:
    """True when the compiled parser can run: numba installed and not disabled (UNLOADER_NUMBA=0),
    as for the other compiled loops (:func:`pipeline.control.compiled.available`, not imported
    here: the control package costs a reader half a second)."""
    import importlib.util
    import os

    return os.environ.get("UNLOADER_NUMBA", "1") != "0" and importlib.util.find_spec("numba") is not None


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
    rows, slow, length = _kernel()(buf, code, n_columns, _POWERS, _T_HI, _T_LO, values, values.view(np.uint64), row_starts,
                                   slow_index, slow_text)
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
