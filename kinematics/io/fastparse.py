"""Parsing of separated decimal text into a float64 matrix, by compiled loops over bytes.

Motion-capture exports are tens of megabytes of short decimal numbers (``-276.862``,
``1.59028E-15``) with empty cells for missing samples; converting them in Python, or with
``np.loadtxt``, costs more than everything the pipeline does with them afterwards. The
kernel here (:func:`kinematics.jit.kernel`) reads a cell ``[+-]digits[.digits]`` of at most
8 digits on each side from one or two 8-byte words (digits, point and end found by a few
additions and masks on the whole word), any other cell one byte at a time (spaces, sign,
digits and point, exponent, ``nan``, ``inf``). The digits make an exact integer ``m``, the
point and exponent a power of ten ``10**e``: when ``m <= 2**53`` and ``|e| <= 22`` both are
exact in float64, so ``m * 10**e`` (or ``m / 10**-e``) rounds once and gives the correctly
rounded value, the one ``float(text)`` gives. The rare numbers outside that go to
``float()``; a cell that is not a number raises :class:`CellError` (row, column), which the
readers turn into a :class:`~kinematics.errors.KinematicsInputError` naming file and line.
Texts of several megabytes are cut at line breaks into pieces of ``_CHUNK`` bytes that
threads parse into their rows of one array (the kernels release the GIL).

Why not pyarrow's CSV reader: it is slower here. On the 60,000-frame benchmark export
(55 MB, a Model Outputs and a Trajectories section, 1 % of the cells empty;
``benchmarks/bench_io.py``), ``pyarrow.csv.read_csv`` of the two sections' numeric rows,
every column float64 and empty cells null, took 1.8 to 3.2 times as long as
:func:`~kinematics.io.vicon_csv.read_vicon_csv` took to read the whole file, headers and
checks included (three runs on a loaded 2-core machine: 0.92-1.22 s against 0.33-0.69 s).
Parsing alone, section by section, pyarrow took 2.1 to 3.0 times as long as
:func:`parse_rows` (block sizes of 1 to 16 MB, two threads each; 2.6 times with one thread
each), and its columns would still have to be copied into the ``(n_rows, n_cols)`` matrix
the readers return (3.8 times in all). Staying within 10 % of this parser's speed is out of
reach, so the parser stays.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numba
import numpy as np

from kinematics.jit import READONLY_BYTES, kernel, typed_kernel
from kinematics.parallel import share_frames

__all__ = ["PAD", "CellError", "PaddedText", "RowLengthError", "digit_lines_end", "parse_rows"]

PAD = 32  # zero bytes after the text in PaddedText.buf

_NL, _CR = 10, 13
_CHUNK = 1 << 22  # bytes of rows one kernel call (one thread) parses
_DIGITS, _EXACT = 18, 2**53  # 18 digits fit in int64; integers up to 2**53 in float64
_POW10 = 10.0 ** np.arange(23)  # exact in float64 up to 1e22
_IPOW10 = np.array([10**k for k in range(9)], np.uint64)
_BYTES = [np.uint64(0x0101010101010101 * b) for b in (1, _NL, 0x7F, 0x80, 0xF)]
_ONES, _NL8, _LOW7, _HIGH, _LOW4 = _BYTES  # words with each byte set to one value
# added to the low 7 bits of bytes, set the high bit of those at least 0x30, 0x3A, 0x2E, 0x2F
_GE30, _GE3A, _GE2E, _GE2F = (np.uint64(0x0101010101010101 * (0x80 - b)) for b in b"0:./")
_EVERY2, _EVERY4 = np.uint64(0x00FF00FF00FF00FF), np.uint64(0x0000FFFF0000FFFF)
_BYTE_INDEX = np.uint64(0x0001020304050607)  # (1 << 8k) * this has k in its top byte
_BELOW = np.array([(1 << 8 * k) - 1 for k in range(9)], np.uint64)  # the low k bytes
_1, _7, _8, _56, _BYTE = (np.uint64(v) for v in (1, 7, 8, 56, 0xFF))
_OK, _SLOW, _BAD = 0, 1, 2  # what the kernel made of a cell
#: The text the kernels read (:func:`_byte_view`). The kernels that parse are typed, so they
#: are loaded with the library: a reader on another thread (the command line's) then never
#: waits for the compiler.
_BYTES_IN = READONLY_BYTES


class CellError(ValueError):
    """A cell that is not a number: 0-based ``row`` and ``column`` of the rows parsed."""

    def __init__(self, row: int, column: int, text: str) -> None:
        super().__init__(f"row {row}, column {column}: {text!r} is not a number")
        self.row, self.column, self.text = row, column, text


class RowLengthError(ValueError):
    """A row with another number of cells than expected: 0-based ``row``.

    ``cut`` is True when that row is the last of the text and has no line break, the mark
    of a file cut short.
    """

    def __init__(self, row: int, found: int, expected: int, cut: bool) -> None:
        super().__init__(f"row {row}: {found} cells, expected {expected}")
        self.row, self.found, self.expected, self.cut = row, found, expected, cut


class PaddedText:
    """A file's bytes, which the parser reads in place; build it with :meth:`of`.

    ``buf`` is the same bytes as a uint8 array followed by :data:`PAD` zero bytes, made on
    first use (the parser does not need it).
    """

    __slots__ = ("_buf", "data")

    def __init__(self, data: bytes, buf: np.ndarray | None = None) -> None:
        self.data, self._buf = data, buf

    @classmethod
    def of(cls, data: bytes) -> PaddedText:
        return cls(data)

    @property
    def buf(self) -> np.ndarray:
        if self._buf is None:
            self._buf = np.zeros(len(self.data) + PAD, np.uint8)
            self._buf[: len(self.data)] = np.frombuffer(self.data, np.uint8)
        return self._buf


def parse_rows(
    text: PaddedText, start: int, stop: int, n_cols: int, *, sep: bytes = b","
) -> np.ndarray:
    """Parse the separated rows of ``text.data[start:stop]``.

    Parameters
    ----------
    text : PaddedText
        The file.
    start, stop : int
        Byte range of the rows: ``start`` is the first byte of the first row, ``stop`` is
        just past the last row's line break (or the end of the text when it has none).
        A CR before a line break is part of the line break.
    n_cols : int
        Cells every row must have.
    sep : bytes
        The one-byte cell separator (``b","`` or ``b"\\t"``).

    Returns
    -------
    ndarray, shape (n_rows, n_cols)
        float64; NaN for empty cells.

    Raises
    ------
    RowLengthError
        A row with another number of cells (the first such row).
    CellError
        A cell that is not a decimal number (the first one, when all rows have ``n_cols``).
    """
    data = text.data
    if stop <= start:
        return np.empty((0, n_cols))
    x = _byte_view(data)
    # rows are read in place up to the last line break, which ends every loop of the kernels
    end = stop if data[stop - 1] == _NL else data.rfind(b"\n", start, stop) + 1 or start
    bounds = [start]
    while end - bounds[-1] > _CHUNK:  # pieces end on a line break: no row straddles two
        bounds.append(data.find(b"\n", bounds[-1] + _CHUNK, end) + 1)
    bounds.append(end)
    pieces = [(data, x, lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True) if hi > lo]
    rows = _map(lambda piece: int(_count_lines(x, piece[2], piece[3])), pieces)
    if end < stop:  # a last row without line break: parsed from a copy that has one
        tail = data[end:stop] + b"\n"
        pieces.append((tail, _byte_view(tail), 0, len(tail)))
        rows.append(1)
    row0 = np.cumsum([0, *rows]).tolist()
    out = np.empty((row0[-1], n_cols))
    flat = out.reshape(-1)

    # A loop, not a recursive call: a closure that calls itself is a reference cycle, which
    # would keep the text and the table alive until the cyclic collector ran.
    def parse(k: int) -> tuple[int, int, int, int, int, np.ndarray]:
        _, arr, lo, hi = pieces[k]
        room = 1024
        while True:
            slow = np.empty(3 * room, np.int64)
            *found, n_slow = _parse_piece(
                arr, lo, hi, n_cols, sep[0], flat[row0[k] * n_cols :], slow
            )
            if not (n_slow > room and found[0] < 0 and found[2] < 0):
                return (*found, slow[: 3 * n_slow].reshape(-1, 3))  # type: ignore[return-value]
            room = n_slow  # more cells left to float() than there was room for

    results = _map(parse, range(len(pieces)))
    for k, (row, found, *_) in enumerate(results):
        if row >= 0:
            raise RowLengthError(row0[k] + row, found, n_cols, end < stop and k == len(pieces) - 1)
    for k, (_, _, bad, at, cell_end, _) in enumerate(results):
        if bad >= 0:
            src = pieces[k][0]
            cell = src[at:cell_end]
            if cell.endswith(b"\r") and src[cell_end] == _NL:
                cell = cell[:-1]  # the CR of the line break
            bad += row0[k] * n_cols
            raise CellError(bad // n_cols, bad % n_cols, cell.decode("latin-1"))
    for k, (*_, slow) in enumerate(results):
        for i, at, cell_end in slow.tolist():  # only the rare cells the kernel leaves
            flat[row0[k] * n_cols + i] = float(pieces[k][0][at:cell_end])
    return out


def digit_lines_end(data: bytes, pos: int) -> int:
    """Offset just past the first line break at or after ``pos`` that a digit does not
    follow (where rows starting with a number stop); ``len(data)`` when there is none."""
    return int(_digit_lines_end(_byte_view(data), max(pos, 0)))


def _byte_view(data: bytes) -> np.ndarray:
    """The bytes as a read-only uint8 array (no copy): the one type the kernels are typed for,
    whatever buffer ``data`` is."""
    x = np.frombuffer(data, np.uint8)
    x.flags.writeable = False
    return x


def _map(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
    """``[fn(item) for item in items]``, the items shared between threads
    (:func:`kinematics.parallel.share_frames`, one item per range)."""
    out: list[Any] = [None] * len(items)

    def work(ranges: Iterator[tuple[int, int]]) -> None:
        for lo, hi in ranges:
            for i in range(lo, hi):
                out[i] = fn(items[i])

    share_frames(len(items), 1, work)
    return out


@kernel
def _load8(x: np.ndarray, p: int) -> np.uint64:
    """Bytes ``x[p:p + 8]`` as a little-endian word (one load once compiled)."""
    q = np.uint64(p)  # unsigned: no wrap-around of negative indices in the way
    w = np.uint64(0)
    for k in range(8):
        w |= np.uint64(x[q + np.uint64(k)]) << np.uint64(8 * k)
    return w


@kernel
def _zero_bytes(t: np.uint64) -> np.uint64:
    """0x80 in each byte of ``t`` that is zero, 0 in the others."""
    return ~(((t & _LOW7) + _LOW7) | t | _LOW7)


@kernel
def _first(v: np.uint64) -> int:
    """Index of the lowest byte of ``v`` (only 0x80 bits set) that is set; 0 for 0."""
    return int(np.int64(((v & (~v + _1)) >> _7) * _BYTE_INDEX >> _56))


@kernel
def _digits8(w: np.uint64, n: int) -> np.uint64:
    """Integer of the first ``n`` (0 to 8) ASCII digits of ``w``, in three multiplications."""
    w = w << np.uint64((64 - 8 * n) & 63)  # the digits to the top, zeros (leading) below
    w = ((w & _LOW4) * np.uint64(10 * 256 + 1)) >> _8
    w = ((w & _EVERY2) * np.uint64(100 * 65536 + 1)) >> np.uint64(16)
    w = ((w & _EVERY4) * np.uint64(10_000 * 2**32 + 1)) >> np.uint64(32)
    return w * np.uint64(n > 0)


@typed_kernel((_BYTES_IN, numba.int64, numba.int64))
def _count_lines(x: np.ndarray, lo: int, hi: int) -> int:
    n, i = 0, lo
    while i + 8 * 255 <= hi:  # a byte of ``acc`` counts up to 255 line breaks
        acc = np.uint64(0)
        for k in range(255):
            acc += _zero_bytes(_load8(x, i + 8 * k) ^ _NL8) >> _7
        n += int(np.int64((acc * _ONES) >> _56))  # the sum of its bytes
        i += 8 * 255
    for k in range(i, hi):
        n += x[k] == _NL
    return n


@typed_kernel((_BYTES_IN, numba.int64))
def _digit_lines_end(x: np.ndarray, i: int) -> int:
    while i + 8 <= x.size:
        words = 8 if i + 64 <= x.size else 1  # 64 bytes at a time, the last 8 by 8
        some = np.uint64(0)
        for k in range(words):
            some |= _zero_bytes(_load8(x, i + 8 * k) ^ _NL8)
        for k in range(words if some else 0):  # the line breaks among these bytes
            mask = _zero_bytes(_load8(x, i + 8 * k) ^ _NL8)
            while mask:
                j = i + 8 * k + _first(mask)
                if j + 1 == x.size or x[j + 1] < 48 or x[j + 1] > 57:
                    return j + 1
                mask &= mask - _1
        i += 8 * words
    for j in range(i, x.size):
        if x[j] == _NL and (j + 1 == x.size or x[j + 1] < 48 or x[j + 1] > 57):
            return j + 1
    return x.size


@kernel
def _cell(x: np.ndarray, i: int, sep: int) -> tuple[float, int, int]:
    """Read the cell starting at byte ``i``, one byte at a time: (value, end, status).

    The cell ends at the next separator or line break (there is one further on: the loops
    need no other bound); an empty cell, or a lone CR before the line break, is NaN.
    """
    c = x[i]
    if c == sep or c == _NL:
        return np.nan, i, _OK
    if c == _CR and x[i + 1] == _NL:
        return np.nan, i + 1, _OK
    while c == 32 or (c >= 9 and c <= 13 and c != _NL and c != sep):  # spaces before
        i += 1
        c = x[i]
    neg = c == 45
    i += neg or c == 43
    c = x[i]
    m, first, point = 0, i, -1
    while True:  # the digits and the point (a second point ends the loop)
        if c >= 48 and c <= 57:
            m = m * 10 + (c - 48)
        elif c == 46 and point < 0:
            point = i
        else:
            break
        i += 1
        c = x[i]
    n_dig = i - first - (point >= 0)
    scale = 0 if point < 0 else point + 1 - i
    value, status = 0.0, _OK
    if n_dig == 0:  # nan or inf, else not a number
        c1 = x[i + 1] | 32 if c != _NL and c != sep else 0
        c2 = x[i + 2] | 32 if c1 == 97 or c1 == 110 else 0  # "a", "n": i + 2 is in x
        if i == first and (c | 32, c1, c2) == (110, 97, 110):
            value = np.nan
        elif i == first and (c | 32, c1, c2) == (105, 110, 102):
            value = np.inf
        else:
            status = _BAD
        i += 3 * (status == _OK)
        c = x[i]
    elif c == 69 or c == 101:  # the exponent
        i += 1
        exp_neg = x[i] == 45
        i += exp_neg or x[i] == 43
        exp, exp_first = 0, i
        while x[i] >= 48 and x[i] <= 57:
            exp = exp * 10 + (x[i] - 48) if exp < 100_000 else exp
            i += 1
        c = x[i]
        status = _BAD if i == exp_first else status
        scale += -exp if exp_neg else exp
    while c == 32 or (c >= 9 and c <= 13 and c != _NL and c != sep):  # spaces after
        i += 1
        c = x[i]
    if status == _BAD or (c != sep and c != _NL):
        while x[i] != sep and x[i] != _NL:
            i += 1
        return np.nan, i, _BAD
    if n_dig > _DIGITS or (m != 0 and (m > _EXACT or scale > 22 or scale < -22)):
        return np.nan, i, _SLOW  # n_dig > 18: the mantissa may have left int64
    if n_dig and m != 0:
        value = m * _POW10[scale] if scale >= 0 else m / _POW10[-scale]
    return -value if neg else value, i, status


@typed_kernel(
    (_BYTES_IN, numba.int64, numba.int64, numba.int64, numba.int64, numba.float64[::1],
     numba.int64[::1])
)  # fmt: skip
def _parse_piece(
    x: np.ndarray, lo: int, hi: int, n_cols: int, sep: int, out: np.ndarray, slow: np.ndarray
) -> tuple[int, int, int, int, int, int]:
    """Parse the rows of ``x[lo:hi]`` (``x[hi - 1]`` a line break) into ``out``, flat.

    Returns ``(row, found, bad, at, end, n_slow)``: the first row with another number of
    cells and that number (-1, 0 when none: then all rows are parsed); the index of the
    first cell that is not a number and its bytes (-1 when none); how many cells are left
    to float(), whose (index, first byte, end) fill ``slow`` as far as it goes.
    """
    bad, bad_at, bad_end = -1, 0, 0
    k, col, row, at, n_slow = 0, 0, 0, lo, 0
    while True:
        # [+-]digits[.digits], up to 8 digits each side, from one or two 8-byte words
        value, fast = np.nan, False
        if at + 18 <= x.size:
            wa, wb = _load8(x, at), _load8(x, at + 8)  # the sign does not delay the loads
            neg = (wa & _BYTE) == 45
            signed = neg or (wa & _BYTE) == 43
            p = at + signed
            w0 = ((wa >> _8) | (wb << _56)) if signed else wa
            w1, dot1 = np.uint64(0), np.uint64(0)
            low = w0 & _LOW7
            dot0 = (low + _GE2E) & ~(low + _GE2F) & ~w0 & _HIGH  # 0x2E
            stop = ~(((low + _GE30) & ~(low + _GE3A) & ~w0) | dot0) & _HIGH  # not 0x30-0x39
            size = _first(stop)
            if stop:
                dot0 &= _BELOW[size]
            else:  # more than 8 bytes: the next word too
                w1 = ((wb >> _8) | (np.uint64(x[at + 16]) << _56)) if signed else wb
                low = w1 & _LOW7
                dot1 = (low + _GE2E) & ~(low + _GE2F) & ~w1 & _HIGH
                stop = ~(((low + _GE30) & ~(low + _GE3A) & ~w1) | dot1) & _HIGH
                size = 8 + _first(stop) if stop else 16
                dot1 &= _BELOW[size - 8]
            end = p + size
            term = x[end]
            if term == _CR and x[end + 1] == _NL:  # the CR of the line break
                term, end = _NL, end + 1
            points = (dot0 & (dot0 - _1)) | (dot1 & (dot1 - _1)) | (dot0 and dot1)
            if stop and (term == sep or term == _NL) and not points:
                point = _first(dot0) if dot0 else (8 + _first(dot1) if dot1 else size)
                n_frac = size - point - 1 if point < size else 0
                if point <= 8 and n_frac <= 8 and point + n_frac > 0:
                    if size <= 8 and point < size:  # the point squeezed out: one word
                        w0 = ((w0 & _BELOW[point]) << _8) | (w0 & ~_BELOW[point + 1])
                        m = _digits8(w0 >> _8, size - 1)
                    else:
                        m = _digits8(w0, point) * _IPOW10[n_frac]
                        m += _digits8(_load8(x, p + point + 1), n_frac)
                    value = np.float64(m) / _POW10[n_frac]  # exact / exact: one rounding
                    value, fast = -value if neg else value, True
        if not fast:
            value, end, status = _cell(x, at, sep)
            if status == _SLOW:
                if 3 * n_slow + 3 <= slow.size:
                    slow[3 * n_slow], slow[3 * n_slow + 1], slow[3 * n_slow + 2] = k, at, end
                n_slow += 1
            elif status == _BAD and bad < 0:
                bad, bad_at, bad_end = k, at, end
        out[k] = value
        k += 1
        at = end + 1
        if x[end] == sep:
            col += 1
            if col == n_cols:  # one cell too many: count the rest of the row
                found = col + 1
                while x[at] != _NL:
                    found += x[at] == sep
                    at += 1
                return row, found, bad, bad_at, bad_end, n_slow
        elif col != n_cols - 1:
            return row, col + 1, bad, bad_at, bad_end, n_slow
        else:
            row, col = row + 1, 0
            if at >= hi:
                return -1, 0, bad, bad_at, bad_end, n_slow
