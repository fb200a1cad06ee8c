"""Fixed-decimal text for tables of numbers: the writers' number formatting.

A 60,000-frame task writes over ten million numbers; ``np.savetxt`` and per-row ``%``
formatting spend seconds on them. In :func:`iter_table` a compiled loop
(:func:`_format_rows`) writes the text of a few thousand rows at a time into a preallocated
byte buffer, reading every value where it lies in its block: no table of all the values is
built. (Blocks stored column by column are first copied to row order, a piece at a time.)
The addresses the kernel reads at, and their lifetime, are :mod:`kinematics.io.rawmem`'s.
For a value ``x`` written with ``d`` decimals:

1. ``N = rint(|x| * 10**d)`` holds the digits. The product rounds once, so ``rint`` can only
   disagree with the exact decimal rounding Python does when the product lies within an ulp
   of a half. Those cells (rare for measured values, but all of them when values read with
   ``d + 1`` decimals are written with ``d``) are rounded from the exact product, the float
   product plus its error term (Dekker's two-product, :func:`_round_exactly`).
2. ``N`` is cut into its integer part and its ``d`` decimals. Up to 7 integer digits and 6
   decimals (nearly every cell), the text is two 8-byte words built from tables of the
   10,000 four-digit strings: sign and integer digits, then point, decimals and separator.
   Each word is stored at once; its bytes past the text are overwritten by the next word.
   Longer numbers are written two digits at a time from the end of their text.

The text is byte for byte what ``f"{x:.{d}f}"`` gives, ``-0.0`` and negatives that round to
zero included (they keep their sign). NaN becomes the ``nan`` text asked for (an empty cell
by default); infinities become ``inf`` and ``-inf``. Values of any real dtype are written as
their float64 value (exact for float32, bool and integers below 2**53); the kernel reads
float64 and bool blocks (fill flags: one digit each) in place and others converted.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import numba
import numpy as np

from kinematics.io.rawmem import KINDS, BlockTable, load_byte, load_float, store_word
from kinematics.jit import READONLY_BYTES, kernel, typed_kernel

__all__ = ["MAX_DIGITS", "format_table", "iter_table", "write_text"]

MAX_DIGITS = 16  # integer and decimal digits of one value together (exact below 2**53)
_CELL_BYTES = 1 + MAX_DIGITS + 1  # sign, digits and point: the longest text of a value
_PIECE_BYTES = 1 << 22  # text buffer of one piece: rows are cut to fit, at most _PIECE_ROWS
_PIECE_ROWS = 4096
_LIMIT = 2.0**53 - 1.0  # scaled values from here on need more than MAX_DIGITS digits
_POW10 = np.array([10**k for k in range(MAX_DIGITS + 1)], np.int64)
_SCALES = _POW10.astype(np.float64)  # exact
_PAIRS = np.frombuffer(b"".join(b"%02d" % i for i in range(100)), np.uint8)  # "00" .. "99"
# As words, the first character in the low byte: "0000" .. "9999", and "0" .. "9999"
_QUADS = np.frombuffer(b"".join(b"%04d" % i for i in range(10_000)), "<u4").astype(np.uint32)
_LENGTHS = np.array([len(str(i)) for i in range(10_000)], np.uint8)
_INTEGERS = (_QUADS >> (32 - 8 * _LENGTHS.astype(np.uint32))).astype(np.uint32)
#: Scaled values below these are written as two words (by little-endian machines only)
_SHORT = np.array([10.0 ** (7 + d) if d <= 6 and sys.byteorder == "little" else 0.0
                   for d in range(MAX_DIGITS)])  # fmt: skip
_U1, _U2, _U3, _U8, _U32, _U64 = (np.uint64(v) for v in (1, 2, 3, 8, 32, 64))
_MINUS, _POINT = np.uint64(ord("-")), np.uint64(ord("."))


def format_table(
    blocks: Sequence[tuple[np.ndarray, int]],
    *,
    sep: str = ",",
    newline: str = "\n",
    nan: str = "",
) -> bytes:
    """Text of a table: :func:`iter_table` joined."""
    return b"".join(iter_table(blocks, sep=sep, newline=newline, nan=nan))


def iter_table(
    blocks: Sequence[tuple[np.ndarray, int]],
    *,
    sep: str = ",",
    newline: str = "\n",
    nan: str = "",
) -> Iterator[memoryview]:
    """Text of a table whose columns come in blocks that share a number of decimals.

    The text comes in pieces of a few thousand rows, to write to a file one after the other
    (no copy of the whole text is made).

    Parameters
    ----------
    blocks : sequence of (ndarray, int)
        ``(values, decimals)`` pairs, left to right. ``values`` has shape (n_rows,) or
        (n_rows, n_cols), any real dtype; ``decimals`` is 0 (integers, no point) or more.
        The arrays must not change while the pieces are taken.
    sep : str
        One-character cell separator.
    newline : str
        Row terminator (``"\\n"`` or ``"\\r\\n"``), written after every row.
    nan : str
        Text of a NaN cell (at most 8 characters).

    Yields
    ------
    memoryview
        ASCII text of consecutive rows, one line per row.

    Raises
    ------
    ValueError
        Blocks of unequal lengths, a bad separator, newline or NaN text, or a value that
        needs more than :data:`MAX_DIGITS` digits at its number of decimals (raised when
        the piece holding it is reached).
    """
    if len(sep) != 1 or newline not in ("\n", "\r\n") or len(nan) > 8:
        raise ValueError(f"bad separator {sep!r}, newline {newline!r} or nan text {nan!r}")
    mats = [_as_matrix(v) for v, _ in blocks]
    lengths = {m.shape[0] for m in mats}
    if len(lengths) > 1:
        raise ValueError(f"blocks have different numbers of rows: {sorted(lengths)}")
    n = lengths.pop() if lengths else 0
    kept = [(m, int(d)) for m, (_, d) in zip(mats, blocks, strict=True) if m.shape[1]]
    if not kept or not n:
        return
    for _, d in kept:
        if d < 0:
            raise ValueError(f"decimals must be 0 or more, found {d}")
        if d >= MAX_DIGITS:
            raise ValueError(
                f"cannot write values with {d} decimals: more than {MAX_DIGITS} digits"
            )
    mats = [m for m, _ in kept]
    # Kept referenced in this frame while the kernel reads at its addresses (rawmem's contract)
    table = BlockTable(mats, [d for _, d in kept])
    row_bytes = sum(m.shape[1] for m in mats) * (max(_CELL_BYTES, len(nan)) + 1) + len(newline)
    rows = max(1, min(_PIECE_ROWS, _PIECE_BYTES // row_bytes))
    texts = (sep.encode("ascii"), newline.encode("ascii"), nan.encode("ascii"))
    sep_b, newline_b, nan_b = (np.frombuffer(t, np.uint8) for t in texts)
    # Blocks stored column by column go through a row-major buffer: read a row at a time,
    # their columns would each hold a cache line the processor cannot keep or prefetch.
    staged = [(b, m, np.empty((rows, m.shape[1]), m.dtype)) for b, m in enumerate(mats)
              if m.shape[1] > 1 and abs(m.strides[0]) < abs(m.strides[1])]  # fmt: skip
    fault = np.zeros(3, np.int64)
    for lo in range(0, n, rows):
        hi = min(lo + rows, n)
        for b, m, buf in staged:  # row lo of the block is now row 0 of its buffer
            np.copyto(buf[: hi - lo], m[lo:hi])
            table.stage(b, buf, lo)
        out = np.empty((hi - lo) * row_bytes + 8, np.uint8)  # + 8: a word stored at the end
        size = _format_rows(table.layout, lo, hi, sep_b[0], newline_b, nan_b, out, fault)
        if size < 0:
            row, block, col = fault
            raise ValueError(
                f"cannot write {float(mats[block][row, col])!r} with {kept[block][1]} "
                f"decimals: more than {MAX_DIGITS} digits"
            )
        yield out[:size].data  # a memoryview: no copy


def write_text(path: str | os.PathLike[str], header: str, rows: Iterator[memoryview]) -> Path:
    """Write ``header`` (UTF-8) then the pieces of :func:`iter_table` to ``path``."""
    out = Path(path)
    with out.open("wb") as fh:
        fh.write(header.encode("utf-8"))
        for piece in rows:
            fh.write(piece)
    return out


def _as_matrix(values: np.ndarray) -> np.ndarray:
    """``values`` as a 2-D array of a dtype the kernel reads (float64 or bool)."""
    m = np.asarray(values)
    if m.dtype not in KINDS:
        m = m.astype(np.float64) if m.dtype.kind in "biuf" else np.asarray(values, np.float64)
    if m.ndim == 1:
        m = m[:, None]
    if m.ndim != 2:
        raise ValueError(f"a block must be 1-D or 2-D, found shape {m.shape}")
    return m


@kernel
def _round_exactly(a, scale):  # type: ignore[no-untyped-def]
    """``a * scale`` (``a >= 0``) rounded to an integer as the exact product is, ties to even.

    For the cells whose float product ``p`` lies within an ulp of a half. The product's
    rounding error ``e`` comes exactly from Dekker's two-product (Veltkamp splits of both
    factors into 26-bit halves, whose products are exact), so ``a * scale == p + e``
    exactly. Below 2**52 the side of the half ``h`` next to ``p`` is the sign of
    ``(p - h) + e``: ``p - h`` is exact (Sterbenz) and a rounded sum keeps the sign of the
    exact one. From 2**52 on ``p`` is an integer and ``|e| <= 1/2``: ``p`` is the rounded
    product, a tie having gone to the even integer, as Python rounds it.
    """
    p = a * scale
    if p >= 4503599627370496.0:  # 2**52
        return p
    t = a * 134217729.0  # 2**27 + 1
    a_hi = t - (t - a)
    a_lo = a - a_hi
    t = scale * 134217729.0
    s_hi = t - (t - scale)
    s_lo = scale - s_hi
    e = ((a_hi * s_hi - p) + a_hi * s_lo + a_lo * s_hi) + a_lo * s_lo
    low = math.floor(p)
    side = (p - (low + 0.5)) + e
    if side > 0.0 or (side == 0.0 and low % 2.0 == 1.0):
        return low + 1.0
    return low


_TEXT = READONLY_BYTES  # np.frombuffer of bytes


# Typed, so loaded with the library rather than by the first writer, while the others wait
# for it; iter_table passes arguments of these types.
@typed_kernel(
    numba.int64(
        numba.int64[:, ::1], numba.int64, numba.int64, numba.uint8, _TEXT, _TEXT,
        numba.uint8[::1], numba.int64[::1],
    )
)  # fmt: skip
def _format_rows(layout, lo, hi, sep, newline, nan, out, fault):  # type: ignore[no-untyped-def]
    """Write rows ``lo:hi`` of the blocks of ``layout`` (a :class:`BlockTable`'s) into ``out``.

    ``sep`` is the separator byte, ``newline`` and ``nan`` the bytes of the row terminator
    and of a NaN cell; ``out`` holds ``8 + (hi - lo) * (n_cols * (max(18, len(nan)) + 1) +
    len(newline))`` bytes or more. Returns the number of bytes written, or -1 for a value
    that needs more than 16 digits, whose row, block and column go to ``fault``. Positions
    in ``out`` are unsigned: numba checks a signed index for negative values at every byte.
    """
    sep_word = np.uint64(sep)
    q = np.uint64(0)
    for i in range(lo, hi):
        for b in range(layout.shape[0]):
            at = layout[b, 0] + i * layout[b, 1]
            step, kind, d = layout[b, 2], layout[b, 4], layout[b, 5]
            for c in range(layout[b, 3]):
                if kind == 1:  # bool: a fill flag, say
                    flag = load_byte(at) != 0
                    at += step
                    if d == 0:
                        out[q], out[q + _U1] = 48 + flag, sep
                        q += _U2
                        continue
                    x = np.float64(flag)
                else:
                    x = load_float(at)
                    at += step
                a = abs(x)
                neg = math.copysign(1.0, x) < 0.0
                if not a < math.inf:  # NaN or an infinity
                    if x != x:
                        for byte in nan:
                            out[q] = byte
                            q += _U1
                    else:
                        out[q] = 45  # '-', kept for -inf only
                        q += np.uint64(neg)
                        out[q], out[q + _U1], out[q + _U2] = 105, 110, 102  # 'inf'
                        q += _U3
                    out[q] = sep
                    q += _U1
                    continue
                y = a * _SCALES[d]
                r = np.rint(y)
                if not abs(y - r) < 0.5 - 4.5e-16 * y:  # near a half (see the notes), or large
                    if not r < _LIMIT:
                        fault[0], fault[1], fault[2] = i, b, c
                        return -1
                    r = _round_exactly(a, _SCALES[d])
                whole = np.int64(r)
                frac = np.int64(0)
                if d:  # floor(a) * 10**d <= r <= (floor(a) + 1) * 10**d: rounding is monotone
                    whole = np.int64(a)
                    frac = np.int64(r) - whole * _POW10[d]
                    if frac == _POW10[d]:
                        whole += 1
                        frac = 0
                if r < _SHORT[d]:  # two words: [sign] integer digits, then .decimals<sep>
                    if whole < 10000:
                        k = np.uint64(_LENGTHS[np.uint64(whole)])
                        word = np.uint64(_INTEGERS[np.uint64(whole)])
                    else:
                        k = np.uint64(5 + (whole >= 100_000) + (whole >= 1_000_000))
                        word = np.uint64(_QUADS[np.uint64(whole // 10000)])
                        word |= np.uint64(_QUADS[np.uint64(whole % 10000)]) << _U32
                        word >>= _U64 - _U8 * k  # the leading zeros out
                    sign = np.uint64(neg)
                    store_word(out, q, (word << (_U8 * sign)) | (sign * _MINUS))
                    q += sign + k
                    if d == 0:
                        out[q] = sep
                        q += _U1
                        continue
                    ud = np.uint64(d)
                    if d <= 4:
                        digits = np.uint64(_QUADS[np.uint64(frac)]) >> (_U32 - _U8 * ud)
                    else:
                        digits = np.uint64(_QUADS[np.uint64(frac // 10000)])
                        digits |= np.uint64(_QUADS[np.uint64(frac % 10000)]) << _U32
                        digits >>= _U64 - _U8 * ud
                    store_word(out, q, _POINT | (digits << _U8) | (sep_word << (_U8 * ud + _U8)))
                    q += ud + _U2
                    continue
                p = np.int64(q)  # longer numbers: from the separator backwards
                out[p] = 45  # '-', overwritten by the first digit when the value is positive
                n_int = 1
                while whole >= _POW10[n_int]:  # whole < 2**53 < 10**16
                    n_int += 1
                end = p + neg + n_int + (d + 1 if d else 0)
                out[end] = sep
                p = end
                if d:
                    m = d
                    while m >= 2:
                        t = 2 * (frac % 100)
                        frac //= 100
                        out[p - 2], out[p - 1] = _PAIRS[t], _PAIRS[t + 1]
                        p -= 2
                        m -= 2
                    if m:
                        p -= 1
                        out[p] = 48 + frac
                    p -= 1
                    out[p] = 46  # '.'
                while whole >= 100:
                    t = 2 * (whole % 100)
                    whole //= 100
                    out[p - 2], out[p - 1] = _PAIRS[t], _PAIRS[t + 1]
                    p -= 2
                if whole >= 10:
                    out[p - 2], out[p - 1] = _PAIRS[2 * whole], _PAIRS[2 * whole + 1]
                else:
                    out[p - 1] = 48 + whole
                q = np.uint64(end + 1)
        q -= _U1  # the line break replaces the last separator
        for byte in newline:
            out[q] = byte
            q += _U1
    return np.int64(q)
