"""A trial's angle time series as JSON or CSV text, built with array operations.

A 10-minute trial at 100 Hz is 60,000 frames of some thirty angles: about two million
numbers. Converting them one by one (``json.dumps`` of Python floats) takes seconds, so the
numbers are formatted by :func:`kinematics.io.fastfmt.format_table` (the writers' compiled
fixed-decimal text) and the fill flags by a vectorised lookup, and the JSON is assembled
around them.

JSON::

    {"result": id, "trial": id, "run": id, "rate_hz": 100.0, "first_frame": 1,
     "n_frames": n, "frames": [1, 2, ...], "time": [0.0, 0.01, ...],
     "quality_flag": [0, 0, 2, ...],
     "angles": {"mcp2_flexion": {"values": [12.3456, null, ...],
                                 "filled": [false, true, ...]}, ...}}

``values`` are degrees with 4 decimals, ``null`` for a missing sample; ``filled`` is true
where the sample uses a gap-filled marker; ``time`` is seconds from the first frame (6
decimals); ``quality_flag`` is each frame's quality flag (0: nothing found; else the sum of
1 segment length, 2 marker exchange, 4 ghost or jumping marker, 8 angle beyond its
physiological range; docs/quality.md). CSV is the library's angle table layout:
``frame,time,<angle>...,<angle>_filled...,quality_flag``, an empty cell for a missing sample,
flags 1 or 0.
"""

from __future__ import annotations

import json

import numpy as np

from kinematics.io.fastfmt import format_table, iter_table
from ujiweb.processing.formats import AngleData

ANGLE_DECIMALS = 4
TIME_DECIMALS = 6
WIDTH = 64  # cells per formatted line, see _rows


def _rows(matrix: np.ndarray, decimals: int, nan: str = "null") -> list[bytes]:
    """Each row of ``matrix`` (r, n) as comma-separated text, without its line break.

    The formatter is fastest on tables of a few dozen columns, not on r rows of n cells: each
    row is cut into lines of ``WIDTH`` cells (the last padded with NaN), the whole is
    formatted at once, and the lines of one row are joined again by turning their line
    breaks into commas and cutting the padding's text off the end.
    """
    r, n = matrix.shape
    if n == 0:
        return [b""] * r
    width = min(WIDTH, n)
    lines = -(-n // width)
    pad = lines * width - n
    if pad:
        if not np.issubdtype(matrix.dtype, np.floating):
            matrix = matrix.astype(np.float64)  # frame numbers: exact, and NaN can pad
        matrix = np.concatenate([matrix, np.full((r, pad), np.nan, matrix.dtype)], axis=1)
    text = format_table([(matrix.reshape(r * lines, width), decimals)], sep=",", nan=nan)
    breaks = np.flatnonzero(np.frombuffer(text, np.uint8) == ord("\n"))
    ends = breaks[lines - 1 :: lines]
    starts = np.concatenate([[0], ends[:-1] + 1])
    joined = text.replace(b"\n", b",")
    cut = pad * (len(nan) + 1) + 1  # the padding cells and the last comma
    return [joined[s : e + 1 - cut] for s, e in zip(starts, ends, strict=True)]


def _flags(filled: np.ndarray) -> list[bytes]:
    """Each row of the bool matrix ``filled`` (r, n) as JSON booleans.

    Every flag takes six bytes, ``" true,"`` or ``"false,"`` (JSON allows the space), so a
    row is one lookup and one copy; the last comma is cut.
    """
    words = np.where(filled, np.bytes_(b" true,"), np.bytes_(b"false,")).astype("S6")
    return [row.tobytes()[:-1] for row in words]


def angles_json(columns: AngleData, meta: dict) -> bytes:
    """The JSON text of ``columns``; ``meta`` (JSON-ready) comes first in the object."""
    n = columns.frames.shape[0]
    values = np.ascontiguousarray(columns.values.T)
    head = json.dumps(
        {**meta, "rate_hz": columns.rate_hz, "first_frame": columns.first_frame, "n_frames": n}
    )
    parts = [head[:-1].encode(), b',"frames":[']
    parts += [_rows(columns.frames[np.newaxis, :], 0)[0], b'],"time":[']
    parts += [_rows(columns.time[np.newaxis, :], TIME_DECIMALS)[0], b'],"quality_flag":[']
    parts += [_rows(_quality(columns)[np.newaxis, :], 0)[0], b'],"angles":{']
    value_rows = _rows(values, ANGLE_DECIMALS)
    flag_rows = _flags(np.asarray(columns.filled, dtype=bool).T)
    for i, name in enumerate(columns.names):
        if i:
            parts.append(b",")
        parts += [
            json.dumps(name).encode(),
            b':{"values":[',
            value_rows[i],
            b'],"filled":[',
            flag_rows[i],
            b"]}",
        ]
    parts.append(b"}}")
    return b"".join(parts)


def angles_csv(columns: AngleData) -> bytes:
    """The CSV text of ``columns`` (the library's angle table layout)."""
    header = ",".join(
        ["frame", "time", *columns.names, *(f"{a}_filled" for a in columns.names), "quality_flag"]
    )
    rows = iter_table(
        [
            (columns.frames, 0),
            (columns.time, TIME_DECIMALS),
            (columns.values, ANGLE_DECIMALS),
            (np.asarray(columns.filled, np.float64), 0),
            (_quality(columns), 0),
        ],
        sep=",",
    )
    return header.encode() + b"\n" + b"".join(rows)


def _quality(columns: AngleData) -> np.ndarray:
    n = columns.frames.shape[0]
    flags = columns.quality_flags
    return np.zeros(n, dtype=np.int32) if flags is None else np.asarray(flags, dtype=np.int32)
