"""Vectorised parsing of comma-separated decimal text into a float64 matrix.

Motion-capture exports are tens of megabytes of short decimal numbers (``-276.862``,
``1.59028E-15``) with empty cells for missing samples. Converting them one cell at a time
in Python, or through ``np.loadtxt``, costs more than everything the pipeline does with the
numbers afterwards, so this module parses them with whole-array numpy operations:

1. find every separator (``,`` or tab, and ``\\n``); each cell is the bytes between two;
2. copy every cell, left-aligned, into an 8- or 16-byte word (a strided view of the buffer
   indexed by the cell starts), zero the bytes that belong to the next cells;
3. turn the digits of each word into an integer with a SWAR reduction (three multiply, shift
   and mask steps combine 8 decimal digits held in one 64-bit word), after moving the digits
   in front of the decimal point one byte up so that the point's byte is filled;
4. divide that exact integer by an exact power of ten, which rounds once: the result is the
   correctly rounded float64, identical to ``float(text)``.

Cells the fast path does not cover (exponents, more than 15 characters, ``nan``) take
slower but still vectorised or per-cell routes; a cell that is not a number raises
:class:`CellError` naming its row and column, which the readers turn into a
:class:`~kinematics.errors.KinematicsInputError` naming the file and the line.

The byte buffer handed to these functions must be readable 32 bytes past ``stop``
(see :func:`padded_buffer`), because every cell is read through a fixed-width window.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

__all__ = ["PAD", "CellError", "PaddedText", "RowLengthError", "parse_rows"]

PAD = 32  # bytes of readable padding the buffer needs after the text

_NL, _CR, _DOT, _MINUS, _PLUS = 10, 13, 46, 45, 43
_CHUNK = 1 << 19  # bytes of rows converted at a time (the work arrays stay in cache)

_U = np.uint64
_M1, _M2, _M3 = _U(0x00FF00FF00FF00FF), _U(0x0000FFFF0000FFFF), _U(0xFFFFFFFF)
_S8, _S16, _S32 = _U(8), _U(16), _U(32)
_T10, _T100, _T1E4, _T1E8 = _U(10), _U(100), _U(10_000), _U(100_000_000)


def _byte_masks() -> np.ndarray:
    """Shape (17, 2) uint64: row n keeps the first n bytes of a 16-byte window."""
    masks = np.zeros((17, 16), np.uint8)
    for n in range(17):
        masks[n, :n] = 0xFF
    return masks.view(np.uint64).copy()


_BYTEMASK = _byte_masks()
_POW10 = 10.0 ** np.arange(23)  # exact in float64 up to 1e22
_KEEP8 = np.append(_BYTEMASK[:9, 0], _BYTEMASK[8, 0])  # index 9 stands for "longer than 8"
_KEEP_LO, _KEEP_HI = _BYTEMASK[:, 0].copy(), _BYTEMASK[:, 1].copy()  # words of a 16-byte mask
_SIGNED_POW10 = np.concatenate([_POW10[:16], -_POW10[:16]])  # 10**k, then -10**k

_NUMBER = re.compile(rb"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*|\s*[+-]?(nan|inf)\s*", re.I)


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


@dataclass(frozen=True)
class PaddedText:
    """A file's bytes and the same bytes as a uint8 array with :data:`PAD` zero bytes after.

    Every cell is read through a fixed-width window, so the array must stay readable past
    the end of the text. Build it once per file with :meth:`of`.
    """

    data: bytes
    buf: np.ndarray

    @classmethod
    def of(cls, data: bytes) -> PaddedText:
        buf = np.zeros(len(data) + PAD, np.uint8)
        buf[: len(data)] = np.frombuffer(data, np.uint8)
        return cls(data, buf)

    def windows(self, width: int) -> np.ndarray:
        """Shape (n_bytes,) view whose item i holds bytes i..i+width-1 (width 8 or 16)."""
        n = self.buf.size - width + 1  # every window lies in the text and its padding
        return np.ndarray((n,), dtype=f"V{width}", buffer=self.buf, strides=(1,))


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
        A row with another number of cells.
    CellError
        A cell that is not a decimal number.
    """
    parts = [np.empty((0, n_cols))]
    win8, win16 = text.windows(8), text.windows(16)
    lo, row0 = start, 0
    while lo < stop:
        # chunks end on a line break so that no row straddles two of them
        hi = stop if stop - lo <= _CHUNK else text.data.find(b"\n", lo + _CHUNK, stop) + 1
        hi = hi or stop
        values = _parse_chunk(text.buf, win8, win16, lo, hi, n_cols, row0, sep[0])
        parts.append(values)
        lo, row0 = hi, row0 + values.shape[0]
    return np.concatenate(parts) if len(parts) > 2 else parts[-1]


def _parse_chunk(
    buf: np.ndarray,
    win8: np.ndarray,
    win16: np.ndarray,
    lo: int,
    hi: int,
    n_cols: int,
    row0: int,
    sep: int,
) -> np.ndarray:
    x = buf[lo:hi]
    is_nl = x == _NL
    seps = np.flatnonzero((x == sep) | is_nl)
    cut = x[-1] != _NL
    if cut:  # the text ends without a line break: its end closes the last cell
        seps = np.append(seps, hi - lo)
    n_rows = int(np.count_nonzero(is_nl)) + int(cut)
    row_ends = seps[n_cols - 1 :: n_cols]
    at_nl = x.take(row_ends, mode="clip") == _NL
    if cut:
        at_nl[-1] = row_ends[-1] == hi - lo
    if seps.size != n_rows * n_cols or row_ends.size != n_rows or not at_nl.all():
        _raise_row_length(x, seps, n_cols, row0, bool(cut))
    starts = np.empty_like(seps)
    starts[0] = 0
    np.add(seps[:-1], 1, out=starts[1:])
    lens = seps - starts
    # CRLF: the CR belongs to the line break, not to the last cell of the row
    last = lens[n_cols - 1 :: n_cols]
    last -= (x.take(row_ends - 1, mode="clip") == _CR) & (last > 0)
    starts += lo
    values = _convert(buf, win8, win16, starts, lens)
    bad = np.flatnonzero(np.isnan(values) & (lens > 0))
    for i in bad:  # only the rare cells no vectorised route covers (or not numbers at all)
        cell = buf[starts[i] : starts[i] + lens[i]].tobytes()
        if not _NUMBER.fullmatch(cell):
            raise CellError(row0 + int(i) // n_cols, int(i) % n_cols, cell.decode("latin-1"))
        values[i] = float(cell)
    return values.reshape(n_rows, n_cols)


def _raise_row_length(x: np.ndarray, seps: np.ndarray, n_cols: int, row0: int, cut: bool) -> None:
    """Find the first row with another number of cells and raise for it."""
    newlines = np.flatnonzero(x == _NL)
    if cut:
        newlines = np.append(newlines, x.size)
    counts = np.diff(np.searchsorted(seps, newlines), prepend=-1)
    row = int(np.flatnonzero(counts != n_cols)[0])
    raise RowLengthError(row0 + row, int(counts[row]), n_cols, cut and row == counts.size - 1)


def _convert(
    buf: np.ndarray, win8: np.ndarray, win16: np.ndarray, starts: np.ndarray, lens: np.ndarray
) -> np.ndarray:
    """float64 of cells; NaN for empty cells and for cells left to the per-cell route."""
    if np.count_nonzero(lens > 8) > lens.size // 4:  # mostly long cells: all the 16-byte way
        mant, k, ok = _digits16(buf, win8, starts, lens)
        values = mant / _SIGNED_POW10.take(k, mode="clip")
    else:
        mant, k, ok = _digits8(buf, win8, starts, lens)
        values = mant / _SIGNED_POW10.take(k, mode="clip")  # exact / exact: one rounding
        long = np.flatnonzero(~ok & (lens >= 8))
        if long.size:
            mant, k, ok_long = _digits16(buf, win8, starts[long], lens[long])
            values[long] = mant / _SIGNED_POW10.take(k, mode="clip")
            ok[long] = ok_long
    if ok.all():
        return values
    values[~ok] = np.nan
    rest = np.flatnonzero(~ok & (lens > 0))
    if rest.size:  # exponents: split each cell at its E and convert both halves
        values[rest] = _convert_exponents(buf, win8, win16, starts[rest], lens[rest])
    return values


def _scale(mant: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``mant * 10**scale`` for ``|scale| <= 22``, where powers of ten are exact: one rounding."""
    p = _POW10.take(np.abs(scale))
    return np.where(scale >= 0, mant * p, mant / p)


def _swar8(x: np.ndarray) -> np.ndarray:
    """Digit values 0..9 in the 8 bytes of ``x`` (first byte most significant) -> integer."""
    x = (x * _T10 + (x >> _S8)) & _M1
    x = (x * _T100 + (x >> _S16)) & _M2
    return (x * _T1E4 + (x >> _S32)) & _M3


def _first_byte(words: np.ndarray) -> np.ndarray:
    """Index (uint8) of the one set byte of each 64-bit word holding a single 0x01 byte.

    ``word - 1`` sets the bits under that byte, eight per byte before it; a zero word
    gives 8.
    """
    return np.bitwise_count(words - _U(1)) >> np.uint8(3)


def _digits8(buf: np.ndarray, win8: np.ndarray, starts: np.ndarray, lens: np.ndarray):  # type: ignore[no-untyped-def]
    """Cells of at most 8 bytes after their sign as ``mant / _SIGNED_POW10[k]``: (mant, k, ok).

    ``mant`` is the exact integer of the digits (float64), ``k`` (uint8) indexes the
    signed exact power of ten to divide by, ``ok`` is False for cells that are empty,
    longer or not a plain decimal number.
    """
    first = buf.take(starts)
    neg = first == _MINUS
    signed = neg | (first == _PLUS)
    # the window starts after the sign: "-1046.47" and "-0.123456" fit in 8 bytes
    win = win8[starts + signed].view(np.uint8).reshape(-1, 8)
    n = np.minimum(lens - signed, 9).astype(np.uint8)
    keep = _KEEP8.take(n)
    d = win - np.uint8(48)
    isdig = d < 10
    digits = (d * isdig).view(np.uint64)[:, 0] & keep
    n_dig = np.bitwise_count(isdig.view(np.uint64)[:, 0] & keep)
    dots = (win == _DOT).view(np.uint64)[:, 0] & keep
    n_dot = np.bitwise_count(dots)
    ok = (n_dig + n_dot == n) & (n_dot <= 1) & (n_dig > 0)
    # without a point, place one after the last byte (8-digit integers go the long way)
    point = np.minimum(_first_byte(dots), n)
    ok &= point < 8
    below = _KEEP8.take(point)
    # move the digits in front of the point one byte up, into the point's byte
    packed = ((digits & below) << _S8) | (digits & ~below)
    mant = _swar8(packed).astype(np.float64)
    return mant, (np.uint8(7) - point) + np.uint8(16) * neg, ok


def _digits16(buf: np.ndarray, win8: np.ndarray, starts: np.ndarray, lens: np.ndarray):  # type: ignore[no-untyped-def]
    """Cells of up to 15 bytes after their sign, as :func:`_digits8`: (mant, k, ok).

    The same steps on two 64-bit words (bytes 0-7 and 8-15, each its own flat array): the
    digits in front of the point move one byte up across the pair, then each word is
    reduced and the two results joined.
    """
    first = buf.take(starts)
    neg = first == _MINUS
    signed = neg | (first == _PLUS)
    at = starts + signed
    n = np.minimum(lens - signed, 16).astype(np.uint8)
    words = []
    for half, keep in ((win8[at], _KEEP_LO.take(n)), (win8[at + 8], _KEEP_HI.take(n))):
        b = half.view(np.uint8).reshape(-1, 8)
        d = b - np.uint8(48)
        isdig = d < 10
        words.append(
            (
                (d * isdig).view(np.uint64)[:, 0] & keep,
                isdig.view(np.uint64)[:, 0] & keep,
                (b == _DOT).view(np.uint64)[:, 0] & keep,
            )
        )
    (lo, lo_dig, lo_dot), (hi, hi_dig, hi_dot) = words
    n_dig = np.bitwise_count(lo_dig) + np.bitwise_count(hi_dig)
    n_dot = np.bitwise_count(lo_dot) + np.bitwise_count(hi_dot)
    ok = (n_dig + n_dot == n) & (n_dot <= 1) & (n_dig > 0) & (n <= 15)
    first_dot = np.where(lo_dot != 0, _first_byte(lo_dot), np.uint8(8) + _first_byte(hi_dot))
    point = np.minimum(first_dot, n)  # without a point: one after the last byte
    below_lo, below_hi = _KEEP_LO.take(point), _KEEP_HI.take(point)
    carry = (lo >> _U(56)) * (point >= 8)  # byte 7 moves into byte 8
    lo = ((lo & below_lo) << _S8) | (lo & ~below_lo)
    hi = ((hi & below_hi) << _S8) | carry | (hi & ~below_hi)
    mant = (_swar8(lo) * _T1E8 + _swar8(hi)).astype(np.float64)
    return mant, (np.uint8(15) - point) + np.uint8(16) * neg, ok


def _convert_exponents(
    buf: np.ndarray, win8: np.ndarray, win16: np.ndarray, starts: np.ndarray, lens: np.ndarray
) -> np.ndarray:
    """Cells holding ``mantissa E exponent``; NaN for cells that do not."""
    width = int(min(lens.max(), 16))
    win = win16[starts].view(np.uint8).reshape(-1, 16)[:, :width]
    is_e = ((win | np.uint8(32)) == ord("e")) & (np.arange(width) < lens[:, None])
    has_e = is_e.any(axis=1) & (lens <= 16)
    e_at = np.argmax(is_e, axis=1)
    out = np.full(lens.size, np.nan)
    sel = np.flatnonzero(has_e & (e_at > 0) & (e_at < lens - 1))
    if not sel.size:
        return out
    m_start, m_len = starts[sel], e_at[sel]
    x_start, x_len = m_start + m_len + 1, lens[sel] - m_len - 1
    mant, m_scale, m_ok = _digits_any(buf, win8, m_start, m_len)
    xm, x_scale, x_ok = _digits_any(buf, win8, x_start, x_len)
    cols = np.arange(width)
    point_after_e = ((win[sel] == _DOT) & (cols > m_len[:, None]) & (cols < lens[sel, None])).any(1)
    x_value = _scale(xm, x_scale)
    x_ok &= ~point_after_e & (np.abs(x_value) < 400)  # an integer exponent
    exponent = np.where(x_ok, x_value, 0).astype(np.int64)
    total = m_scale + exponent
    # beyond 1e22 powers of ten are inexact: leave those cells to float()
    good = m_ok & x_ok & (np.abs(total) <= 22)
    out[sel[good]] = _scale(mant[good], total[good])
    return out


def _digits_any(buf: np.ndarray, win8: np.ndarray, starts: np.ndarray, lens: np.ndarray):  # type: ignore[no-untyped-def]
    """Cells of up to 15 bytes as ``mant * 10**scale`` (mant signed): (mant, scale, ok)."""
    mant, k, ok = _digits16(buf, win8, starts, lens)
    k = np.minimum(k, 31).astype(np.int64)
    return np.where(k >= 16, -mant, mant), -(k % 16), ok
