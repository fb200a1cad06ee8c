"""Vectorised fixed-decimal text for float matrices: the writers' number formatting.

A 60,000-frame task writes over ten million numbers; ``np.savetxt`` and per-row ``%``
formatting spend seconds on them. :func:`format_table` builds the text of a whole table with
array operations instead. For a column written with ``d`` decimals:

1. ``N = rint(|x| * 10**d)`` holds the digits. The product rounds once, so ``rint`` can only
   disagree with the exact decimal rounding Python does when the product lies within an ulp
   of a half. Those cells (rare for measured values, but all of them when values read with
   ``d + 1`` decimals are written with ``d``) are rounded from the exact product, the float
   product plus its error term (Dekker's two-product).
2. Every cell has a fixed-width field (16 or 32 bytes) in which its text is right-aligned:
   ``[sign][integer digits][.][decimals][separator]``. The integer part and the decimals
   are cut into groups of four digits, and each group's bytes come from a table of the
   10,000 four-digit strings already placed at that group's position in the field, so a
   field is the OR of a few table look-ups and a constant (point and separator).
3. The bytes in front of the first significant digit are ``'0'`` from the tables; for a
   negative value they are turned into ``'-'`` (one XOR with a pattern chosen by the number
   of digits), so whatever lies just before the text is the sign.
4. The fields are copied, last cell first, so that each ends where its text ends (a running
   sum of the text lengths): the unused leading bytes of a field land on the cells before
   it, which are written afterwards.

The text is byte for byte what ``f"{x:.{d}f}"`` gives, ``-0.0`` and negatives that round to
zero included (they keep their sign). NaN becomes the ``nan`` text asked for (an empty cell
by default); infinities become ``inf`` and ``-inf``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

__all__ = ["MAX_DIGITS", "format_table", "iter_table", "write_text"]

MAX_DIGITS = 16  # integer and decimal digits of one value together (exact below 2**53)
_ROWS_PER_CHUNK = 512
_QUAD_DIGITS = np.array([f"{i:04d}".encode() for i in range(10_000)], "S4").view(np.uint8)
_QUAD_DIGITS = _QUAD_DIGITS.reshape(10_000, 4)  # ASCII, most significant digit first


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
        needs more than :data:`MAX_DIGITS` digits at its number of decimals.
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
    # Cells of a block are either fields of their own layout, or, for blocks of single
    # digits (fill flags), one fixed-width piece of text per row. The last column ends
    # with the line break instead of the separator.
    layouts: list[_Layout] = []
    var_mats: list[np.ndarray] = []
    var_cols: list[int] = []
    digit_blocks: list[tuple[int, np.ndarray, str]] = []  # (cell column, values, end)
    n_cells = 0
    for b, (m, d) in enumerate(kept):
        last = b == len(kept) - 1
        if d == 0 and _single_digits(m):
            digit_blocks.append((n_cells, m, newline if last else sep))
            n_cells += 1
            continue
        parts = [(m[:, :-1], sep), (m[:, -1:], newline)] if last else [(m, sep)]
        for part, end in parts:
            if part.shape[1]:
                layouts.append(_Layout(part, d, end, nan))
                var_mats.append(part)
                var_cols += range(n_cells, n_cells + part.shape[1])
                n_cells += part.shape[1]
    n_words = max((lay.n_words for lay in layouts), default=2)
    var_index = np.array(var_cols, np.intp)
    for lo in range(0, n, _ROWS_PER_CHUNK):
        hi = min(lo + _ROWS_PER_CHUNK, n)
        fields = np.zeros((hi - lo, len(var_cols), n_words), np.uint64)
        var_lens = np.empty((hi - lo, len(var_cols)), np.intp)
        col = 0
        for lay, m in zip(layouts, var_mats, strict=True):
            shape = (hi - lo, m.shape[1])
            words, ln = lay.cells(m[lo:hi])
            cols = slice(col, col + m.shape[1])
            # fields narrower than the widest are widened on their leading side
            for i, w in enumerate(words, start=n_words - len(words)):
                fields[:, cols, i] = w.reshape(shape)
            var_lens[:, cols] = ln.reshape(shape)
            col += m.shape[1]
        lens = np.empty((hi - lo, n_cells), np.intp)
        lens[:, var_index] = var_lens
        texts = []
        for c, m, end in digit_blocks:
            text = _digit_text(m[lo:hi], sep, end)
            lens[:, c] = text.shape[1]
            texts.append((c, text))
        yield _place(lens, fields, var_index, texts)


def _round_exactly(a: np.ndarray, scale: float) -> np.ndarray:
    """``a * scale`` rounded to an integer as the exact product would be, ties to even.

    For the cells whose float product lies within an ulp of a half. The product's rounding
    error ``e`` comes exactly from Dekker's two-product (Veltkamp splits of both factors),
    so ``a * scale == p + e`` exactly and the side of the half it lies on is the sign of
    ``(p - h) + e``: ``p - h`` is exact (Sterbenz) and a rounded sum keeps the sign of the
    exact one.
    """
    p = a * scale
    a_hi, a_lo = _split(a)
    s_hi, s_lo = _split(np.array(scale))
    e = ((a_hi * s_hi - p) + a_hi * s_lo + a_lo * s_hi) + a_lo * s_lo
    low = np.floor(p)  # p is within an ulp of low + 0.5
    side = (p - (low + 0.5)) + e
    even_up = np.fmod(low, 2.0) == 1.0  # a tie goes to the even neighbour
    return low + ((side > 0) | ((side == 0) & even_up))


def _split(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Veltkamp split: ``v == hi + lo`` with 26-bit halves whose products are exact."""
    t = v * 134217729.0  # 2**27 + 1
    hi = t - (t - v)
    return hi, v - hi


def _single_digits(m: np.ndarray) -> bool:
    """True when every value is one of the integers 0..9 (fill flags, say)."""
    return bool(np.all((m >= 0) & (m <= 9) & (m == np.floor(m)) & ~np.signbit(m)))


def _digit_text(m: np.ndarray, sep: str, end: str) -> np.ndarray:
    """Shape (n, 2k - 1 + len(end)) uint8: the rows ``d,d,...,d<end>`` of single digits."""
    n, k = m.shape
    text = np.empty((n, 2 * k - 1 + len(end)), np.uint8)
    text[:, 0 : 2 * k - 1 : 2] = m.astype(np.uint8) + ord("0")
    text[:, 1 : 2 * k - 1 : 2] = ord(sep)
    text[:, 2 * k - 1 :] = np.frombuffer(end.encode("ascii"), np.uint8)
    return text


def write_text(path: str | os.PathLike[str], header: str, rows: Iterator[memoryview]) -> Path:
    """Write ``header`` (UTF-8) then the pieces of :func:`iter_table` to ``path``."""
    out = Path(path)
    with out.open("wb") as fh:
        fh.write(header.encode("utf-8"))
        for piece in rows:
            fh.write(piece)
    return out


def _as_matrix(values: np.ndarray) -> np.ndarray:
    m = np.asarray(values, dtype=np.float64)
    if m.ndim == 1:
        m = m[:, None]
    if m.ndim != 2:
        raise ValueError(f"a block must be 1-D or 2-D, found shape {m.shape}")
    return m


def _text_words(chars: dict[int, int], n_words: int) -> np.ndarray:
    """Field of ``n_words`` 64-bit words holding ``chars`` (byte position -> character)."""
    b = np.zeros(8 * n_words, np.uint8)
    for pos, ch in chars.items():
        b[pos] = ch
    return b.view(np.uint64)


def _right_aligned(text: str, stop: int) -> dict[int, int]:
    """Byte positions of ``text`` ending just before byte ``stop``."""
    return {stop - len(text) + i: ord(c) for i, c in enumerate(text)}


def _group_table(positions: list[int], n_words: int) -> np.ndarray:
    """Shape (10**len(positions), n_words): the digits of each number at ``positions``.

    ``positions`` are the field bytes of the digits, least significant first.
    """
    n_digits = len(positions)
    table = np.zeros((10**n_digits, 8 * n_words), np.uint8)
    digits = _QUAD_DIGITS[: 10**n_digits, 4 - n_digits :]  # most significant first
    table[:, positions[::-1]] = digits
    return table.view(np.uint64)


class _Layout:
    """Where the bytes of one column block sit in its fields, and the look-up tables.

    Tables are kept per 64-bit word of the field (``None`` where a table has no byte in
    that word), so that every step works on flat arrays of one word per cell.
    """

    def __init__(self, m: np.ndarray, decimals: int, end: str, nan: str) -> None:
        if decimals < 0:
            raise ValueError(f"decimals must be 0 or more, found {decimals}")
        finite = np.isfinite(m)
        top = float(np.abs(m, where=finite, out=np.zeros_like(m)).max(initial=0.0))
        self.scale = 10.0**decimals
        top_scaled = np.rint(top * self.scale) + 1  # + 1: room for a rounding carry
        n_int = max(len(f"{top_scaled:.0f}") - decimals, 1)
        if n_int + decimals > MAX_DIGITS or top_scaled >= 2.0**53:
            raise ValueError(
                f"cannot write {top!r} with {decimals} decimals: more than {MAX_DIGITS} digits"
            )
        # rint can be off only where |y - rint(y)| is within an ulp of a half
        self.slack = 0.5 - 4.5e-16 * top * self.scale
        self.d, self.n_int, self.top = decimals, n_int, top
        self.signed_int: list[np.ndarray | None] | None = None
        point = 1 if decimals else 0
        self.tail = point + decimals + len(end)  # bytes after the integer digits
        size = 1 + n_int + self.tail
        special = max(len(nan), 4) + len(end)  # "-inf" or the NaN text, and the end
        self.n_words = 2 if max(size, special) <= 16 else 4
        w = 8 * self.n_words
        units = w - self.tail - 1  # byte of the units digit
        int_pos = [units - j for j in range(n_int)]  # least significant first
        frac_pos = [w - len(end) - 1 - j for j in range(decimals)]
        if n_int <= 4:
            self._signed_int_table(int_pos, units)
        else:
            self._grouped_int_tables(int_pos, units)
        self.frac_tables = [self._split(frac_pos[j : j + 4]) for j in range(0, decimals, 4)]
        ends = {w - len(end) + i: ord(c) for i, c in enumerate(end)}
        chars = ends | ({units + 1: ord(".")} if decimals else {})
        self.const = _text_words(chars, self.n_words)
        self.specials = [
            (
                _text_words(_right_aligned(text, w - len(end)) | ends, self.n_words),
                len(text) + len(end),
            )
            for text in (nan, "inf", "-inf")
        ]

    def _signed_int_table(self, int_pos: list[int], units: int) -> None:
        """One look-up for integer parts of up to 4 digits: digits, sign and text length.

        Row ``g`` (positive) or ``10**n_int + g`` (negative) of the table holds the digits
        of ``g`` with, for negative values, '-' in front of the first significant digit.
        """
        n_int = len(int_pos)
        count = 10**n_int
        table = np.zeros((2 * count, 8 * self.n_words), np.uint8)
        table[:count, int_pos[::-1]] = _QUAD_DIGITS[:count, 4 - n_int :]
        n_dig = np.array([len(str(g)) for g in range(count)])
        table[count:] = table[:count]
        for k in range(1, n_int + 1):  # negative rows: '-' over the bytes before the digits
            rows = count + np.flatnonzero(n_dig == k)
            table[rows, units - n_int : units - k + 1] = ord("-")
        self.signed_int = [
            np.ascontiguousarray(c) if c.any() else None for c in table.view(np.uint64).T
        ]
        self.signed_len = np.concatenate([n_dig, n_dig + 1]).astype(np.intp) + self.tail

    def _grouped_int_tables(self, int_pos: list[int], units: int) -> None:
        """Integer parts of 5 digits or more: digit groups, then a sign pattern."""
        n_int = len(int_pos)
        self.int_tables = [self._split(int_pos[j : j + 4]) for j in range(0, n_int, 4)]
        # row k + (n_int + 1) * negative: for k integer digits, turns the '0's in front of
        # the first digit, and the empty byte before them, into '-'
        flip = np.zeros((2 * (n_int + 1), 8 * self.n_words), np.uint8)
        for k in range(1, n_int + 1):
            flip[n_int + 1 + k, units - n_int + 1 : units - k + 1] = ord("0") ^ ord("-")
            flip[n_int + 1 + k, units - n_int] = ord("-")
        self.flip = [np.ascontiguousarray(col) for col in flip.view(np.uint64).T]
        self.thresholds = 10.0 ** np.arange(self.d + 1, self.d + n_int)

    def _split(self, positions: list[int]) -> list[np.ndarray | None]:
        table = _group_table(positions, self.n_words)
        return [np.ascontiguousarray(col) if col.any() else None for col in table.T]

    @staticmethod
    def _put_digits(words: list[np.ndarray], tables: list, value: np.ndarray) -> None:  # type: ignore[type-arg]
        """OR the digit groups of ``value`` (float64 integers) into the field words."""
        for j, table in enumerate(tables):
            if j + 1 < len(tables):
                high = np.floor(value / 10_000.0)
                group, value = value - high * 10_000.0, high
            else:
                group = value
            idx = group.astype(np.intp)
            for word, col in zip(words, table, strict=True):
                if col is not None:
                    word |= col.take(idx)

    def cells(self, m: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """Field words (n_words arrays of shape (n*k,)) and text lengths, shape (n*k,)."""
        x = m.ravel()
        with np.errstate(invalid="ignore", over="ignore"):
            all_finite = bool(np.isfinite(x.sum()))  # one reduction: NaN/inf (or overflow) show
        # non-finite cells get the digits of the largest value (valid look-ups), and their
        # own text at the end
        y = np.abs(x) if all_finite else np.fmin(np.abs(x), self.top)
        y *= self.scale
        scaled = np.rint(y)
        if self.d:
            y -= scaled
            near = np.abs(y, out=y) >= self.slack
            if near.any():
                cells = np.flatnonzero(near & np.isfinite(x))
                scaled[cells] = _round_exactly(np.abs(x[cells]), self.scale)
            whole = np.floor(scaled / self.scale)  # exact: see the module notes
            frac = scaled - whole * self.scale
        else:
            whole = frac = scaled
        neg = np.signbit(x)
        if self.signed_int is not None:  # up to 4 integer digits: one look-up does it all
            idx = whole.astype(np.intp)
            idx += (10**self.n_int) * neg
            words = [
                col.take(idx) | c if col is not None else np.full(x.shape, c)
                for col, c in zip(self.signed_int, self.const, strict=True)
            ]
            lens = self.signed_len.take(idx)
        else:
            words = [np.full(x.shape, c) for c in self.const]
            self._put_digits(words, self.int_tables, whole)
            n_int = np.ones(x.shape, np.intp)
            for t in self.thresholds:
                n_int += scaled >= t
            idx = n_int + (self.n_int + 1) * neg
            for word, col in zip(words, self.flip, strict=True):
                word ^= col.take(idx)
            lens = n_int + neg + self.tail
        self._put_digits(words, self.frac_tables, frac)
        if not all_finite:  # NaN and infinities: their text instead of digits
            bad = np.flatnonzero(~np.isfinite(x))
            is_nan = np.isnan(x[bad])
            kinds = (is_nan, ~is_nan & (x[bad] > 0), ~is_nan & (x[bad] < 0))
            for (pattern, length), kind in zip(self.specials, kinds, strict=True):
                cells = bad[kind]
                for word, c in zip(words, pattern, strict=True):
                    word[cells] = c
                lens[cells] = length
        return words, lens


def _place(
    lens: np.ndarray,
    fields: np.ndarray,
    var_index: np.ndarray,
    texts: list[tuple[int, np.ndarray]],
) -> memoryview:
    """Lay the cells of some rows end to end.

    ``lens`` (n, n_cells) are the text lengths of every cell in row order; ``fields``
    (n, len(var_index), words) the right-aligned fields of the cells at columns
    ``var_index``; ``texts`` the exact texts (n, width) of the other columns.
    """
    width = 8 * fields.shape[-1]
    ends = np.cumsum(lens.ravel()).reshape(lens.shape) + width  # room for leading bytes
    out = np.zeros(int(ends[-1, -1]) + 1, np.uint8)
    if var_index.size:
        view = np.ndarray((out.size - width + 1,), dtype=f"V{width}", buffer=out, strides=(1,))
        at = ends if var_index.size == lens.shape[1] else ends[:, var_index]
        # last cell first: each field is written before the fields of the cells in front
        # of it, which cover its unused leading bytes
        view[at.ravel()[::-1] - width] = (
            fields.reshape(-1, fields.shape[-1]).view(f"V{width}").ravel()[::-1]
        )
    for c, text in texts:  # exact texts, written last over the leading bytes that reach them
        size = text.shape[1]
        view = np.ndarray((out.size - size + 1,), dtype=f"V{size}", buffer=out, strides=(1,))
        view[ends[:, c] - size] = text.view(f"V{size}").ravel()
    return out[width:-1].data  # a memoryview: no copy
