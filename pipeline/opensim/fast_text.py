"""Compiled (numba) reading and writing of a storage file's block of numbers.

Two kernels, each exact, each with a plain-Python twin elsewhere that stays the reference:

- :func:`parse_block` reads the rows of decimal numbers after a storage file's column line
  straight from the file's bytes: one pass, no decoding, no splitting into lines. A number is
  converted by Clinger's fast path (at most 15-16 digits and a small exponent: one exact IEEE
  multiplication or division) or by the Eisel-Lemire algorithm (a 128-bit product with a table
  of powers of five, the algorithm of Go's ``strconv`` and of ``fast_float``); the rare number
  neither decides (more than 19 digits, a halfway case, a subnormal) is handed to Python's
  ``float``. Every value is therefore the correctly rounded double of its text, as ``float``
  or ``strtod`` give. The kernel accepts only plain blocks — every non-blank line
  ``n_columns`` decimal numbers with the separator of the column line, spaces around cells —
  and reports anything else (a word, ``nan``, an empty cell, a short row, a non-ASCII byte)
  as "unusual": the general reader then runs and names the problem with its line and column.
- :func:`format_block` writes rows of doubles as text, tab-separated, one row per line, each
  number Python's ``repr`` text, byte for byte: the shortest digits that read back to the same
  double, the closest of them to it (an even last digit on a tie), found by Giulietti's
  Schubfach algorithm ("The Schubfach way to render doubles", 2020; Java's ``Double.toString``
  since JDK 19: three 128-bit products with a table of powers of ten, no loop over digits), laid
  out as ``repr`` lays them out (``0.001``, ``12.5``, ``1e-05``, ``1.5e+16``). A block with a
  subnormal number (below 2.2e-308, where Schubfach may give a digit more than the shortest) is
  written by ``repr`` itself.

The machine-level steps (a 128-bit product, leading and trailing zero counts, unaligned 8-byte
loads and stores) are numba intrinsics (:func:`_intrinsics`), the digits handled eight at a
time (SWAR). A block of megabytes is read or written in two halves by two threads where a CPU
is idle (:func:`threads_for`): the same numbers either way.

Both are compiled on first use (cached on disk by numba) and available only when numba is
(:func:`available`; ``UNLOADER_NUMBA=0`` turns them off); the callers use them where they pay
(:func:`wanted`: numba's one-time set-up in a process costs ~0.3 s) and otherwise their
numpy/Python paths.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

_LOCK = threading.Lock()
_KERNELS: dict[str, object] = {}

# --------------------------------------------------------------------------- tables (exact, from Python integers)

_MIN_E10, _MAX_E10 = -342, 308  # the Eisel-Lemire table's powers of ten


def _eisel_lemire_table() -> tuple[np.ndarray, np.ndarray]:
    """128-bit significands of 10^q, q in [-342, 308] (hi, lo words), as ``fast_float`` builds them:
    5^q truncated to 128 bits for q >= 0, floor(2^b / 5^-q) + 1 truncated for q < 0."""
    hi, lo = [], []
    for q in range(_MIN_E10, 0):
        power5 = 5 ** -q
        z = power5.bit_length() if power5 & (power5 - 1) else power5.bit_length() - 1  # 2^z >= 5^-q
        if q >= -27:
            c = 2 ** (z + 127) // power5 + 1
        else:
            c = 2 ** (2 * z + 128) // power5 + 1
            while c >= 1 << 128:
                c //= 2
        hi.append(c >> 64)
        lo.append(c & ((1 << 64) - 1))
    for q in range(0, _MAX_E10 + 1):
        power5 = 5 ** q
        while power5 < 1 << 127:
            power5 *= 2
        while power5 >= 1 << 128:
            power5 //= 2
        hi.append(power5 >> 64)
        lo.append(power5 & ((1 << 64) - 1))
    return np.array(hi, dtype=np.uint64), np.array(lo, dtype=np.uint64)


_MIN_K, _MAX_K = -324, 292  # Schubfach's powers of ten 10^-k


def _flog2_pow10(q: int) -> int:
    """floor(log2(10^q)), exact for |q| <= 122740."""
    return (q * 913124641741) >> 38


def _schubfach_table() -> tuple[np.ndarray, np.ndarray]:
    """The 126-bit g of each 10^-k, k in [-324, 292], as (g >> 63, g mod 2^63): 10^-k = beta * 2^r
    with 2^125 <= beta < 2^126 and g = floor(beta) + 1 (Giulietti, "The Schubfach way to render doubles")."""
    g1, g0 = [], []
    for k in range(_MIN_K, _MAX_K + 1):
        r = _flog2_pow10(-k) - 125
        num, den = (10 ** -k, 1) if k <= 0 else (1, 10 ** k)
        num, den = (num, den << r) if r >= 0 else (num << -r, den)
        g = num // den + 1
        g1.append(g >> 63)
        g0.append(g & ((1 << 63) - 1))
    return np.array(g1, dtype=np.uint64), np.array(g0, dtype=np.uint64)


_P5_HI, _P5_LO = _eisel_lemire_table()
_G1, _G0 = _schubfach_table()
_EXACT_P10 = np.array([10.0**i for i in range(23)])  # exactly representable powers of ten

_MAX_SLOW = 4096  # numbers the kernel may leave to Python's float (> 19 digits, halfway cases, subnormals)

_U0 = np.uint64(0)
_E4 = np.uint64(10**4)
_E8 = np.uint64(10**8)
_E16 = np.uint64(10**16)
_E11 = np.uint64(10**11)
_E18 = np.uint64(10**18)
_ZEROS = np.uint64(0x3030303030303030)
_SEVENTY_SIXES = np.uint64(0x7676767676767676)
_HIGH_BITS = np.uint64(0x8080808080808080)
_POW10_U = np.array([10**i for i in range(20)], dtype=np.uint64)
_MASK_8 = np.uint64(0x000000FF000000FF)
_MUL_1 = np.uint64(0x000F424000000064)
_MUL_2 = np.uint64(0x0000271000000001)
_U1 = np.uint64(1)
_U32 = np.uint64(32)
_M32 = np.uint64(0xFFFFFFFF)
_MAX_FAST = np.uint64(1 << 53)
_MASK52 = np.uint64((1 << 52) - 1)
_HIDDEN = np.uint64(1 << 52)
_SIGN = np.uint64(1 << 63)
_U9 = np.uint64(9)
_U1FF = np.uint64(0x1FF)
_U3 = np.uint64(3)
_U53 = np.uint64(53)
_U63 = np.uint64(63)
_U10 = np.uint64(10)
_M63 = np.uint64((1 << 63) - 1)


# --------------------------------------------------------------------------- kernels (plain Python, compiled by numba)


def _intrinsics() -> dict:
    """The kernels' machine-level helpers (numba intrinsics, built when numba is first needed):

    - ``_mul128(a, b)``: (hi, lo) 64-bit words of the 128-bit product of two uint64 (one ``mul``);
    - ``_clz(x)``, ``_ctz(x)``: leading, trailing zero bits of a non-zero uint64, as an int (one instruction);
    - ``_byte(buf, i)``: the byte ``buf[i]`` of a uint8 array as an int, for 0 <= i < len(buf), the
      caller's check (no negative-index wrap-around nor bounds check per byte);
    - ``_load8(buf, i)``: the eight bytes ``buf[i:i + 8]`` as a little-endian uint64, i + 8 <= len(buf)
      (one unaligned load); ``_store8(buf, i, word)`` its store; ``_put(buf, i, byte)`` one byte's store
      (0 <= i < len(buf), the caller's check: ``out`` holds 26 bytes a number and a newline a row).
    """
    from llvmlite import ir
    from numba.core import types
    from numba.extending import intrinsic

    i64, i128 = ir.IntType(64), ir.IntType(128)

    @intrinsic
    def _mul128(typingctx, a, b):
        def codegen(context, builder, signature, args):
            product = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
            hi = builder.trunc(builder.lshr(product, ir.Constant(i128, 64)), i64)
            return context.make_tuple(builder, signature.return_type, [hi, builder.trunc(product, i64)])

        return types.UniTuple(types.uint64, 2)(types.uint64, types.uint64), codegen

    @intrinsic
    def _ctz(typingctx, x):
        def codegen(context, builder, signature, args):
            return builder.cttz(args[0], ir.Constant(ir.IntType(1), 0))

        return types.intp(types.uint64), codegen

    @intrinsic
    def _clz(typingctx, x):
        def codegen(context, builder, signature, args):
            return builder.ctlz(args[0], ir.Constant(ir.IntType(1), 0))

        return types.intp(types.uint64), codegen

    def _pointer(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.gep(array.data, [args[1]])

    @intrinsic
    def _byte(typingctx, buf, i):
        def codegen(context, builder, signature, args):
            return builder.zext(builder.load(_pointer(context, builder, signature, args)), i64)

        return types.intp(buf, types.intp), codegen

    @intrinsic
    def _load8(typingctx, buf, i):
        def codegen(context, builder, signature, args):
            pointer = builder.bitcast(_pointer(context, builder, signature, args), i64.as_pointer())
            return builder.load(pointer, align=1)

        return types.uint64(buf, types.intp), codegen

    @intrinsic
    def _store8(typingctx, buf, i, word):
        def codegen(context, builder, signature, args):
            pointer = builder.bitcast(_pointer(context, builder, signature, args), i64.as_pointer())
            builder.store(args[2], pointer, align=1)
            return context.get_dummy_value()

        return types.none(buf, types.intp, types.uint64), codegen

    @intrinsic
    def _put(typingctx, buf, i, value):
        def codegen(context, builder, signature, args):
            builder.store(builder.trunc(args[2], ir.IntType(8)), _pointer(context, builder, signature, args))
            return context.get_dummy_value()

        return types.none(buf, types.intp, types.intp), codegen

    return {"_mul128": _mul128, "_clz": _clz, "_ctz": _ctz, "_store8": _store8, "_put": _put, "_byte": _byte, "_load8": _load8}


def _parse8(word):
    """The value of eight ASCII digits packed little-endian in ``word`` (SWAR, as in fast_float)."""
    word = word - _ZEROS
    word = word * _U10 + (word >> np.uint64(8))
    word = (((word & _MASK_8) * _MUL_1) + (((word >> np.uint64(16)) & _MASK_8) * _MUL_2)) >> _U32
    return word & _M32


def _digits_in(word):
    """How many of the eight bytes of ``word`` (little-endian: the first byte lowest) are ASCII digits
    before the first that is not (SWAR: a byte's flag is exact up to the first non-digit, whose flag
    is set; carries run only towards later bytes)."""
    x = word ^ _ZEROS  # a digit's byte becomes 0..9
    flags = ((x + _SEVENTY_SIXES) | x) & _HIGH_BITS
    return 8 if flags == _U0 else _ctz(flags) >> 3


def _eisel_lemire(man, e10, p5_hi, p5_lo):
    """IEEE bits of man * 10^e10 correctly rounded (man > 0, uint64; p5_hi, p5_lo: 10^e10's 128-bit
    significand from the table), or 0 when undecided."""
    clz = _clz(man)
    man = man << np.uint64(clz)
    ret_exp2 = ((217706 * e10) >> 16) + 64 + 1023 - clz
    x_hi, x_lo = _mul128(man, p5_hi)
    if (x_hi & _U1FF) == _U1FF and x_lo + man < man:
        y_hi, y_lo = _mul128(man, p5_lo)
        merged_hi = x_hi
        merged_lo = x_lo + y_hi
        if merged_lo < x_lo:
            merged_hi += _U1
        if (merged_hi & _U1FF) == _U1FF and merged_lo + _U1 == _U0 and y_lo + man < man:
            return _U0
        x_hi = merged_hi
        x_lo = merged_lo
    msb = x_hi >> _U63
    mantissa = x_hi >> (msb + _U9)
    ret_exp2 -= 1 - int(msb)
    if x_lo == _U0 and (x_hi & _U1FF) == _U0 and (mantissa & _U3) == _U1:
        return _U0  # halfway: undecided
    mantissa += mantissa & _U1
    mantissa = mantissa >> _U1
    if (mantissa >> _U53) > _U0:
        mantissa = mantissa >> _U1
        ret_exp2 += 1
    if ret_exp2 <= 0 or ret_exp2 >= 0x7FF:
        return _U0  # subnormal or infinite: Python decides
    return (np.uint64(ret_exp2) << np.uint64(52)) | (mantissa & _MASK52)


def _parse(buf, n_columns, sep, out_f, out_u, row_lines, slow, exact_p10, p5_hi, p5_lo):
    """Parse the plain block ``buf`` (uint8) of rows of ``n_columns`` numbers separated by ``sep``
    (9 tab, 44 comma, 32 runs of spaces/tabs). Fills out_f (out_u its bits: the first ``capacity``
    slots the first column's values, the rest the other columns' rows), row_lines (1-based line of each
    row in the block) and slow (byte start, end of numbers left to Python, their slot in out_f). Returns (rows, slow count), rows = -1 when the block is unusual."""
    n = buf.shape[0]
    pos = 0
    line = 0
    rows = 0
    n_slow = 0
    capacity = out_f.shape[0] // n_columns
    while pos < n:
        line += 1
        # a blank line (spaces and tabs, then the newline or a carriage return and the newline) is skipped
        p = pos
        while p < n and (_byte(buf, p) == 32 or _byte(buf, p) == 9):
            p += 1
        if p < n and _byte(buf, p) == 13 and (p + 1 >= n or _byte(buf, p + 1) == 10):
            p += 1
        if p >= n or _byte(buf, p) == 10:
            pos = p + 1
            continue
        if rows >= capacity:
            return -1, 0, 0
        # the first cell's leading spaces (and tabs, unless tabs separate the cells)
        while pos < n and (_byte(buf, pos) == 32 or (_byte(buf, pos) == 9 and sep != 9)):
            pos += 1
        for col in range(n_columns):
            if col > 0:  # the separator, spaces around it
                if sep == 32:
                    if pos >= n or not (_byte(buf, pos) == 32 or _byte(buf, pos) == 9):
                        return -1, 0, 0
                    while pos < n and (_byte(buf, pos) == 32 or _byte(buf, pos) == 9):
                        pos += 1
                else:
                    while pos < n and (_byte(buf, pos) == 32 or (_byte(buf, pos) == 9 and sep != 9)):
                        pos += 1
                    if pos >= n or _byte(buf, pos) != sep:
                        return -1, 0, 0
                    pos += 1
                    while pos < n and (_byte(buf, pos) == 32 or (_byte(buf, pos) == 9 and sep != 9)):
                        pos += 1
            start = pos
            negative = False
            if pos < n and (_byte(buf, pos) == 43 or _byte(buf, pos) == 45):
                negative = _byte(buf, pos) == 45
                pos += 1
            man = _U0  # the digits, while they fit (below 10^19); leading zeros add nothing
            dropped = False  # a digit past what man holds
            scale = 0  # decimal exponent of man's last digit
            begin = pos
            while pos < n and 48 <= _byte(buf, pos) <= 57:  # the integer part (a few digits: one at a time)
                if man < _E18:
                    man = man * _U10 + np.uint64(_byte(buf, pos) - 48)
                else:
                    scale += 1
                    dropped = True
                pos += 1
            digits = pos - begin
            if pos < n and _byte(buf, pos) == 46:
                pos += 1
                begin = pos
                while pos + 8 <= n and man < _E11:  # the fraction: eight digits at a time, then one
                    word = _load8(buf, pos)
                    count = _digits_in(word)
                    if count == 8:
                        man = man * _E8 + _parse8(word)
                        scale -= 8
                        pos += 8
                        continue
                    if count > 0:  # the last few: shifted to the top, '0's below, as eight digits
                        man = man * _POW10_U[count] + _parse8((word << np.uint64(64 - 8 * count))
                                                              | (_ZEROS >> np.uint64(8 * count)))
                        scale -= count
                        pos += count
                    break
                while pos < n and 48 <= _byte(buf, pos) <= 57:
                    if man < _E18:
                        man = man * _U10 + np.uint64(_byte(buf, pos) - 48)
                        scale -= 1
                    else:
                        dropped = True
                    pos += 1
                digits += pos - begin
            if digits == 0:
                return -1, 0, 0
            exponent = 0
            if pos < n and (_byte(buf, pos) == 101 or _byte(buf, pos) == 69):
                pos += 1
                exp_negative = False
                if pos < n and (_byte(buf, pos) == 43 or _byte(buf, pos) == 45):
                    exp_negative = _byte(buf, pos) == 45
                    pos += 1
                if pos >= n or not (48 <= _byte(buf, pos) <= 57):
                    return -1, 0, 0
                while pos < n and 48 <= _byte(buf, pos) <= 57:
                    if exponent < 100000:
                        exponent = exponent * 10 + (_byte(buf, pos) - 48)
                    pos += 1
                if exp_negative:
                    exponent = -exponent
            slot = rows if col == 0 else capacity + rows * (n_columns - 1) + col - 1  # time, then the data rows
            e10 = scale + exponent
            bits = _U0
            if man == _U0:  # (a dropped digit needs a non-zero man before it)
                out_f[slot] = -0.0 if negative else 0.0
                continue
            if not dropped and man <= _MAX_FAST and -22 <= e10 <= 22:
                value = float(man)
                value = value * exact_p10[e10] if e10 >= 0 else value / exact_p10[-e10]
                out_f[slot] = -value if negative else value
                continue
            if not dropped:
                if _MIN_E10 <= e10 <= _MAX_E10:
                    bits = _eisel_lemire(man, e10, p5_hi[e10 - _MIN_E10], p5_lo[e10 - _MIN_E10])
            if bits != _U0:
                out_u[slot] = bits | _SIGN if negative else bits
            else:
                if n_slow >= slow.shape[0]:
                    return -1, 0, 0  # too many numbers for Python's float: the general reader
                slow[n_slow, 0] = start
                slow[n_slow, 1] = pos
                slow[n_slow, 2] = slot
                n_slow += 1
        # the end of the row: trailing spaces, tabs and separators, a carriage return, the newline
        while pos < n and (_byte(buf, pos) == 32 or _byte(buf, pos) == 9 or _byte(buf, pos) == sep):
            pos += 1
        if pos < n and _byte(buf, pos) == 13:
            pos += 1
        if pos < n and _byte(buf, pos) != 10:
            return -1, 0, 0
        pos += 1
        row_lines[rows] = line
        rows += 1
    return rows, n_slow, line


def _round_to_odd(g1, g0, cp):
    """Schubfach's rop: (g * cp) / 2^127 (g = g1 * 2^63 + g0) rounded to odd, an upper bound of the
    scaled boundary whose lowest bit says whether the division was exact."""
    x1, _ = _mul128(g0, cp)
    y1, y0 = _mul128(g1, cp)
    z = (y0 >> _U1) + x1
    return (y1 + (z >> _U63)) | (((z & _M63) + _M63) >> _U63)


def _schubfach(bits, g1_table, g0_table):
    """(digits, exponent) of the shortest decimal that reads back to the positive normal double of
    ``bits`` (digits * 10^exponent, the closest of the shortest, an even last digit on a tie: repr's
    text), by Giulietti's Schubfach; digits = 0 for a subnormal (not handled: the caller's fallback)."""
    t = bits & _MASK52
    bq = int((bits >> np.uint64(52)) & np.uint64(0x7FF))
    if bq == 0:
        return _U0, 0
    mq = 1075 - bq
    c = _HIDDEN | t
    if 0 < mq < 53:  # an integer below 2^53: its own digits
        f = c >> np.uint64(mq)
        if (f << np.uint64(mq)) == c:
            return f, 0
    q = -mq
    out = c & _U1
    cb = c << np.uint64(2)
    cbr = cb + np.uint64(2)
    if c != _HIDDEN:  # regular spacing of the neighbours
        cbl = cb - np.uint64(2)
        k = (q * 661971961083) >> 41
    else:  # a power of two: the neighbour below is twice as close
        cbl = cb - _U1
        k = (q * 661971961083 - 274743187321) >> 41
    h = np.uint64(q + ((-k * 913124641741) >> 38) + 2)
    g1 = g1_table[k - _MIN_K]
    g0 = g0_table[k - _MIN_K]
    vb = _round_to_odd(g1, g0, cb << h)
    vbl = _round_to_odd(g1, g0, cbl << h)
    vbr = _round_to_odd(g1, g0, cbr << h)
    s = vb >> np.uint64(2)
    if s >= np.uint64(100):  # one digit fewer, if exactly one of its two candidates is inside
        sp10 = (s // _U10) * _U10
        tp10 = sp10 + _U10
        upin = vbl + out <= (sp10 << np.uint64(2))
        wpin = (tp10 << np.uint64(2)) + out <= vbr
        if upin != wpin:
            return (sp10 if upin else tp10), k
    t1 = s + _U1
    uin = vbl + out <= (s << np.uint64(2))
    win = (t1 << np.uint64(2)) + out <= vbr
    if uin != win:
        return (s if uin else t1), k
    twice = (s + t1) << _U1  # both inside: the closer, the even one on a tie
    if vb < twice or (vb == twice and (s & _U1) == _U0):
        return s, k
    return t1, k


def _without_trailing_zeros(d, e):
    """(d, e) with d's trailing decimal zeros moved into the exponent (d > 0)."""
    while d % _E8 == _U0:
        d = d // _E8
        e += 8
    if d % _E4 == _U0:
        d = d // _E4
        e += 4
    if d % np.uint64(100) == _U0:
        d = d // np.uint64(100)
        e += 2
    if d % _U10 == _U0:
        d = d // _U10
        e += 1
    return d, e


def _decimal_length(d, pow10):
    """Number of decimal digits of d > 0 (at most 19)."""
    n = ((64 - _clz(d)) * 1233) >> 12  # floor(log10(2^bits)), one below or the count
    return n + 1 if d >= pow10[n] else n


def _eight_ascii(x):
    """The eight decimal digits of ``x`` < 10^8 (leading zeros included) as ASCII bytes packed
    little-endian in a uint64, the first digit lowest: two four-digit halves, then two-digit
    pairs, then digits, each split by a multiplication (exact for these ranges)."""
    merged = (x // _E4) | ((x % _E4) << _U32)
    high = ((merged * np.uint64(10486)) >> np.uint64(20)) & np.uint64(0x0000007F0000007F)
    merged = high | ((merged - high * np.uint64(100)) << np.uint64(16))
    high = ((merged * np.uint64(103)) >> np.uint64(10)) & np.uint64(0x000F000F000F000F)
    return (high | ((merged - high * _U10) << np.uint64(8))) + _ZEROS


def _copy_digits(out, pos, digits, first, count):
    """``digits[first:first + count]`` into ``out`` at ``pos``, eight bytes at a time; returns pos + count.
    It stores up to seven bytes past the copy, which the text written next overwrites (the writer goes
    on from the returned position) or which lie past the end of the text: ``digits`` holds 32 bytes
    (loads stay inside), ``out`` 8 bytes of slack at its end (stores too)."""
    done = 0
    while done < count:
        _store8(out, pos + done, _load8(digits, first + done))
        done += 8
    return pos + count


def _format(bits, out, g1_table, g0_table, pow10):
    """Rows of doubles (``bits``: their 2-D uint64 view) as tab-separated lines into ``out`` (uint8, at
    least 26 bytes per number), each Python's repr text; returns the number of bytes written, or -1
    at a subnormal number (below 2.2e-308: the caller writes the block with ``repr``).
    (One function body: the helpers it calls take scalars only, no array is handed over per number.)"""
    digits = np.empty(32, dtype=np.uint8)
    pos = 0
    n_rows, n_cols = bits.shape
    for i in range(n_rows):
        for j in range(n_cols):
            if j > 0:
                _put(out, pos, 9)
                pos += 1
            b = bits[i, j]
            if b & _SIGN:
                _put(out, pos, 45)
                pos += 1
                b = b & ~_SIGN
            if b == _U0:
                _put(out, pos, 48)
                _put(out, pos + 1, 46)
                _put(out, pos + 2, 48)
                pos += 3
                continue
            value, k = _schubfach(b, g1_table, g0_table)
            if value == _U0:
                return -1
            value, k = _without_trailing_zeros(value, k)
            length = _decimal_length(value, pow10)
            # the (at most 17) digits, right-aligned in 24 bytes: digit q at digits[first + q]
            _store8(digits, 0, _eight_ascii(value // _E16))
            _store8(digits, 8, _eight_ascii((value // _E8) % _E8))
            _store8(digits, 16, _eight_ascii(value % _E8))
            first = 24 - length
            decpt = length + k  # value = 0.d1d2... * 10^decpt
            x = decpt - 1
            if -4 <= x < 16:
                if decpt <= 0:
                    _put(out, pos, 48)
                    _put(out, pos + 1, 46)
                    pos += 2
                    for _ in range(-decpt):
                        _put(out, pos, 48)
                        pos += 1
                    pos = _copy_digits(out, pos, digits, first, length)
                elif decpt >= length:
                    pos = _copy_digits(out, pos, digits, first, length)
                    for _ in range(decpt - length):
                        _put(out, pos, 48)
                        pos += 1
                    _put(out, pos, 46)
                    _put(out, pos + 1, 48)
                    pos += 2
                else:
                    pos = _copy_digits(out, pos, digits, first, decpt)
                    _put(out, pos, 46)
                    pos = _copy_digits(out, pos + 1, digits, first + decpt, length - decpt)
                continue
            _put(out, pos, _byte(digits, first))
            pos += 1
            if length > 1:
                _put(out, pos, 46)
                pos = _copy_digits(out, pos + 1, digits, first + 1, length - 1)
            _put(out, pos, 101)
            pos += 1
            if x < 0:
                _put(out, pos, 45)
                x = -x
            else:
                _put(out, pos, 43)
            pos += 1
            if x >= 100:
                _put(out, pos, 48 + x // 100)
                pos += 1
            _put(out, pos, 48 + (x // 10) % 10)
            _put(out, pos + 1, 48 + x % 10)
            pos += 2
        _put(out, pos, 10)
        pos += 1
    return pos


# --------------------------------------------------------------------------- compiling and the Python entry points


def available() -> bool:
    """True when numba is installed and not turned off (``UNLOADER_NUMBA=0``): the same switch as
    every compiled kernel's (:func:`pipeline.control.compiled.available`)."""
    from pipeline.control.compiled import available as numba_available  # numpy only: no numba imported

    return numba_available()


#: Text of numbers from which a block pays for initialising numba's compiler in a process that has
#: not (~0.3 s, once; the kernels then load from numba's disk cache in a few ms): a 10,000-frame
#: trial's 600 Hz GRF file (36 MB) does, a normal trial's files (0.3 MB) do not.
COMPILED_FROM_BYTES = 8 << 20

_WARM = False


def warm() -> None:
    """Say that this process will read and write many storage files (a loop over trials): the
    compiled kernels are used from now on, whatever the size of a block."""
    global _WARM
    _WARM = True


def wanted(n_bytes: int) -> bool:
    """Whether to read or write ``n_bytes`` of numbers with the compiled kernels: when numba is
    :func:`available` and it pays — the kernels already loaded, numba's compiler already set up
    in this process (another stage's kernels), a block of :data:`COMPILED_FROM_BYTES` or more, or
    a process that said it is :func:`warm`. A one-off command on a normal trial (``unloader id``,
    ``unloader inspect``) thus does not pay numba's set-up for a few milliseconds of numbers."""
    pays = bool(_KERNELS) or _WARM or n_bytes >= COMPILED_FROM_BYTES or ("numba" in sys.modules and _numba_ready())
    return pays and available()  # (numba not even imported when it would not pay)


def _numba_ready() -> bool:
    """Has numba compiled or loaded a function in this process already (its compiler set up)?"""
    try:
        from numba.core.registry import cpu_target

        return "_toplevel_target_context" in vars(cpu_target)
    except Exception:  # another numba version: decide by size alone
        return False


def _compiled(name: str):
    kernel = _KERNELS.get(name)
    if kernel is not None:
        return kernel
    with _LOCK:
        if name not in _KERNELS:
            import numba

            jit = numba.njit(cache=True, nogil=True)
            inline = numba.njit(cache=True, nogil=True, inline="always")  # no call (nor array hand-over) per number
            g = globals()
            g.update(_intrinsics())
            for helper in ("_digits_in", "_parse8", "_eisel_lemire", "_round_to_odd", "_schubfach",
                           "_without_trailing_zeros", "_decimal_length", "_eight_ascii", "_copy_digits"):
                if not hasattr(g[helper], "py_func"):
                    g[helper] = inline(g[helper])

            _KERNELS["parse"] = jit(_parse)
            _KERNELS["format"] = jit(_format)
    return _KERNELS[name]


#: A block from which reading or writing it takes a second thread, where :func:`threads_for` allows one.
PARALLEL_FROM_BYTES = 4 << 20

#: Threads for every block whatever the rule (tests); None: :func:`threads_for` decides.
THREADS: int | None = None

def threads_for(n_bytes: int) -> int:
    """Threads to read or write ``n_bytes`` of numbers: two for a large block (:data:`PARALLEL_FROM_BYTES`,
    a 10,000-frame trial's 600 Hz GRF file is 30 MB) when a second core is idle
    (:func:`pipeline.threads.second_core_idle`, the RNEA's rule too), one otherwise. The numbers are
    the same either way (each row is read alone)."""
    if THREADS is not None:
        return THREADS
    from pipeline.threads import second_core_idle

    return 2 if n_bytes >= PARALLEL_FROM_BYTES and second_core_idle() else 1


def _in_two_threads(first, second):
    """(first(), second()), ``second`` in a second thread (the kernels release the GIL). A thread of
    its own per call (~0.1 ms, for blocks of megabytes): nothing shared that a fork could leave stale."""
    result = []

    def run():
        try:
            result.append((True, second()))
        except BaseException as exc:  # handed to the caller
            result.append((False, exc))

    worker = threading.Thread(target=run, name="unloader-text")
    worker.start()
    try:
        done = first()
    finally:
        worker.join()
    ok, value = result[0]
    if not ok:
        raise value
    return done, value


def _parse_part(buf, n_columns: int, sep: int, rows_hint: int | None = None):
    """The kernel on one block (or part of one, cut after a newline): (rows, slow count, lines, values,
    capacity, row lines, slow numbers); rows = -1 when the block is unusual.

    ``rows_hint``: the rows the block is expected to hold (a header's nRows), room for which is made
    first: the values then take what they need rather than room for the most rows the bytes could hold
    (a row of one digit and one separator per cell: ~8x more, which a large file gets as fresh pages
    from the system on every read). A block holding more rows than that is read again with that room."""
    most = buf.size // (2 * n_columns) + 2  # a row takes at least one digit and one separator per cell
    if rows_hint is not None and 0 <= rows_hint + 1 < most:
        part = _parse_part_with(buf, n_columns, sep, rows_hint + 1)
        if part[0] >= 0:
            return part
    return _parse_part_with(buf, n_columns, sep, most)


def _parse_part_with(buf, n_columns: int, sep: int, capacity: int):
    """:func:`_parse_part` with room for ``capacity`` rows (rows = -1 also when the block holds more)."""
    out = np.empty(capacity * n_columns)
    row_lines = np.empty(capacity, dtype=np.int64)
    slow = np.empty((min(capacity * n_columns, _MAX_SLOW), 3), dtype=np.int64)
    rows, n_slow, lines = _compiled("parse")(buf, n_columns, sep, out, out.view(np.uint64), row_lines, slow,
                                             _EXACT_P10, _P5_HI, _P5_LO)
    return rows, n_slow, lines, out, capacity, row_lines, slow


def parse_block(body, n_columns: int, separator: str | None, offset: int = 0, rows: int | None = None):
    """(first column (rows,), other columns (rows, n_columns - 1), 1-based line of each row within the
    block) of a plain block of numbers (``body[offset:]``, bytes), or None when the block is anything
    else (the general reader decides). Both arrays are C-contiguous, ready for a Table's time and data.
    ``rows``: how many rows the block should hold (its header's nRows; a wrong count costs a second
    pass, never a different result).

    ``separator``: the column line's, ``"\\t"``, ``","`` or None (runs of spaces). Values are the
    correctly rounded doubles of their text; a non-finite value (``1e999``) makes the block unusual.

    Example
    -------
    >>> time, data, lines = parse_block(b"0\\t1.5\\n\\n0.01\\t-2e-3\\n", 2, "\\t")
    >>> time.tolist(), data.tolist(), lines.tolist()
    ([0.0, 0.01], [[1.5], [-0.002]], [1, 3])
    >>> parse_block(b"0\\t1.5\\n0.01\\tnan\\n", 2, "\\t") is None
    True
    """
    buf = np.frombuffer(body, dtype=np.uint8, offset=offset)
    sep = {"\t": 9, ",": 44}.get(separator, 32)
    cut = -1
    if threads_for(buf.size) > 1:  # two halves, the second from the line after the middle
        cut = body.find(b"\n", offset + buf.size // 2) + 1 - offset
    if 0 < cut < buf.size:
        # each half's share of the rows, with a margin (rows differ in length)
        hints = (None, None) if rows is None else \
            tuple(int(rows * share * 1.05) + 64 for share in (cut / buf.size, 1.0 - cut / buf.size))
        parts = _in_two_threads(lambda: _parse_part(buf[:cut], n_columns, sep, hints[0]),
                                lambda: _parse_part(buf[cut:], n_columns, sep, hints[1]))
        starts = (offset, offset + cut)
    else:
        parts, starts = (_parse_part(buf, n_columns, sep, rows),), (offset,)
    if any(part[0] < 0 for part in parts):
        return None
    times, datas, lines, line_offset = [], [], [], 0
    for (rows, n_slow, n_lines, out, capacity, row_lines, slow), start in zip(parts, starts):
        for begin, end, slot in slow[:n_slow].tolist():
            out[slot] = float(body[start + begin: start + end])
        time = out[:rows]
        data = out[capacity: capacity + rows * (n_columns - 1)].reshape(rows, n_columns - 1)
        if n_slow and not (np.isfinite(time).all() and np.isfinite(data).all()):
            return None
        times.append(time)
        datas.append(data)
        lines.append(row_lines[:rows] + line_offset if line_offset else row_lines[:rows])
        line_offset += n_lines
    if len(parts) == 1:
        return times[0], datas[0], lines[0]
    return np.concatenate(times), np.concatenate(datas), np.concatenate(lines)


def format_block(values: np.ndarray) -> bytes:
    """Rows of finite doubles as text: tab-separated numbers, ``\\n`` after each row, each number
    Python's ``repr`` text (the shortest that reads back to the same double).

    Example
    -------
    >>> format_block(np.array([[0.0, 0.1, -2.5e-7], [1e16, 12.0, 123456.789]])).decode()
    '0.0\\t0.1\\t-2.5e-07\\n1e+16\\t12.0\\t123456.789\\n'
    """
    return b"".join(format_parts(values))


def format_parts(values: np.ndarray) -> list:
    """:func:`format_block`'s text in consecutive pieces (bytes-like: a file takes them as they are,
    without joining megabytes first)."""
    values = np.ascontiguousarray(values, dtype=float)
    if values.ndim != 2:
        raise ValueError("format_block needs a 2-D array")
    if threads_for(values.size * 18) > 1 and len(values) > 1:  # ~18 bytes a number; two halves of the rows
        half = len(values) // 2
        return list(_in_two_threads(lambda: _format_rows(values[:half]), lambda: _format_rows(values[half:])))
    return [_format_rows(values)]


def _format_rows(values: np.ndarray):
    """The text of C-contiguous rows of doubles: the kernel's (a uint8 array), or ``repr``'s (bytes)
    for rows holding a subnormal number, which the kernel leaves to Python."""
    out = np.empty(values.size * 26 + values.shape[0] + 1 + 8, dtype=np.uint8)  # + 8: _copy_digits' slack
    size = _compiled("format")(values.view(np.uint64), out, _G1, _G0, _POW10_U)
    if size < 0:
        row = "\t".join(["%r"] * values.shape[1])
        return ("\n".join([row] * len(values)) % tuple(values.ravel().tolist()) + "\n").encode("ascii")
    return out[:size]
