"""OpenSim motion (.mot) files: writing, and reading back.

Layout::

    NAME
    version=1
    nRows=600
    nColumns=31
    inDegrees=yes
    endheader
    time	cmc1_flexion	...
    0.000000	12.345678	...

``nColumns`` counts the time column. Values are tab-separated with a fixed number of
decimals: 6 for the time, 4 for the angles by default (a ten-thousandth of a degree, far
below what optical motion capture resolves).

Missing angles (NaN) are written as ``NaN``. We checked what OpenSim 4.6 makes of the
candidates: ``TimeSeriesTable`` (the table API behind the 4.x tools, Moco and scripting)
reads ``NaN``, ``nan`` and empty cells as NaN; ``Storage`` (the motion loader of the GUI and
of the older tools) reads no form of NaN: on ``NaN`` or ``nan`` it stops at that row, on an
empty cell it shifts the following values into the wrong columns. ``NaN`` is therefore the
only choice that never puts a value in the wrong place, and the one ``TimeSeriesTable``
reads exactly. A file meant for the GUI must not hold NaN: cut or bridge those frames
before (the angles CSV keeps the same NaN, as empty cells, with the fill flags).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kinematics.errors import KinematicsInputError
from kinematics.io import fastparse
from kinematics.io._common import PathLike, decode_line, read_bytes
from kinematics.io.fastfmt import iter_table, write_text

__all__ = ["parse_mot", "read_mot", "write_mot"]


def write_mot(
    path: PathLike,
    time: np.ndarray,
    columns: Sequence[str],
    values: np.ndarray,
    *,
    name: str = "motion",
    decimals: int | Sequence[int] = 4,
    nan: str = "NaN",
) -> Path:
    """Write an OpenSim motion file, angles in degrees.

    Parameters
    ----------
    path : str or path-like
        Output file.
    time : ndarray, shape (n_frames,)
        Seconds.
    columns : sequence of str
        Column names, without ``time``.
    values : ndarray, shape (n_frames, n_columns)
        Degrees; NaN where missing (see the module notes).
    name : str
        First line of the file.
    decimals : int or sequence of int
        Decimals of the values, one number for all or one per column (the time has 6).
    nan : str
        Text of a missing value.

    Returns
    -------
    Path
        The file written.
    """
    out = Path(path)
    time = np.asarray(time, np.float64)
    values = np.asarray(values, np.float64)
    if values.ndim != 2 or values.shape != (time.shape[0], len(columns)):
        raise KinematicsInputError(
            f"{out.name}: values of shape {values.shape} do not match {time.shape[0]} times "
            f"and {len(columns)} columns"
        )
    header = "\n".join(
        [
            name,
            "version=1",
            f"nRows={time.shape[0]}",
            f"nColumns={len(columns) + 1}",
            "inDegrees=yes",
            "endheader",
            "\t".join(["time", *columns]),
            "",
        ]
    )
    places = [decimals] * len(columns) if isinstance(decimals, int) else list(decimals)
    if len(places) != len(columns):
        raise KinematicsInputError(
            f"{out.name}: {len(places)} decimals given for {len(columns)} columns"
        )
    # Consecutive columns with the same decimals make one block of the formatter.
    blocks: list[tuple[np.ndarray, int]] = [(time, 6)]
    start = 0
    for i in range(1, len(places) + 1):
        if i == len(places) or places[i] != places[start]:
            blocks.append((values[:, start:i], places[start]))
            start = i
    rows = iter_table(blocks, sep="\t", nan=nan)
    return write_text(out, header, rows)


def read_mot(path: PathLike) -> tuple[list[str], np.ndarray]:
    """Read an OpenSim motion or storage file (.mot, .sto).

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    columns : list of str
        Column names, ``time`` first.
    values : ndarray, shape (n_rows, n_columns)
        float64; NaN for ``nan``/``NaN`` or empty cells.

    Raises
    ------
    KinematicsInputError
        No ``endheader`` line, or rows that do not match the column names.
    """
    source = Path(path).name
    return parse_mot(read_bytes(path, source), source)


def parse_mot(data: bytes, source: str) -> tuple[list[str], np.ndarray]:
    """:func:`read_mot` on the file's bytes; ``source`` names it in messages."""
    marker = data.find(b"endheader")
    if marker < 0:
        raise KinematicsInputError(f"{source}, line 1: expected an 'endheader' line, found none")
    pos = data.find(b"\n", marker) + 1
    while pos and data[pos : data.find(b"\n", pos) + 1].strip() == b"":
        pos = data.find(b"\n", pos) + 1
    if pos <= 0:
        raise KinematicsInputError(f"{source}: expected the column names after 'endheader'")
    end = data.find(b"\n", pos)
    end = len(data) if end < 0 else end
    columns = [c.strip() for c in decode_line(data[pos:end].rstrip(b"\r")).split("\t")]
    start = min(end + 1, len(data))
    last = len(data.rstrip())
    stop = len(data) if last == len(data) else (data.find(b"\n", last) + 1 or len(data))
    try:
        values = fastparse.parse_rows(
            fastparse.PaddedText.of(data), start, max(stop, start), len(columns), sep=b"\t"
        )
    except fastparse.RowLengthError as exc:
        line = data.count(b"\n", 0, start) + 1 + exc.row
        raise KinematicsInputError(
            f"{source}, line {line}: expected {exc.expected} cells, found {exc.found}"
        ) from None
    except fastparse.CellError as exc:
        line = data.count(b"\n", 0, start) + 1 + exc.row
        raise KinematicsInputError(
            f"{source}, line {line}: column {columns[exc.column]!r}: expected a number, "
            f"found {exc.text!r}"
        ) from None
    return columns, values
