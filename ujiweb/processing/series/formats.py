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

Arrow IPC (file format) and Parquet, for programs: the CSV's columns, typed (``frame`` int32,
``time`` and each angle float64, each ``<angle>_filled`` bool, ``quality_flag`` uint8), a
missing sample as null. The numbers are those the text prints: angles rounded to 4 decimals
and times to 6 as :func:`kinematics.precision.round_values` does, so that a program reading
the binary form and one parsing the text get the same float64 values. The schema's metadata
holds the units and the sign convention's reference (``/api/v1/angles/``).

A result's whole series is built once per form and kept (:mod:`.services`); :data:`VERSION`
names the bytes this code writes.
"""

from __future__ import annotations

import io
import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from kinematics.io.fastfmt import format_table, iter_table
from kinematics.precision import round_values
from ujiweb.processing.formats import AngleData
from ujiweb.processing.models import SeriesForm

#: The version of the bytes every form below writes, kept with each stored file: raise it
#: whenever a form's bytes change, so that files built by earlier code are built again.
VERSION = 1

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


#: What the binary forms' schema metadata says of each column kind.
UNITS = {
    "frame": "frame number as in the task file",
    "time": "seconds from the first frame",
    "angles": "degrees; the sign of each angle: /api/v1/angles/",
    "filled": "true where the sample uses a gap-filled marker",
    "quality_flag": "per-frame sum of 1 segment length, 2 marker exchange, "
    "4 ghost or jumping marker, 8 angle beyond its physiological range",
}


def angles_table(columns: AngleData, meta: dict) -> pa.Table:
    """The CSV's columns as an Arrow table (see the module docstring); ``meta`` (JSON-ready)
    goes into the schema's metadata with the units."""
    values = columns.values
    if columns.format_version < 2:
        values = round_values(values)  # stored as float32, before the values were rounded
    rows = np.ascontiguousarray(values.T, dtype=np.float64)
    filled = np.ascontiguousarray(np.asarray(columns.filled, dtype=bool).T)
    arrays: list[pa.Array] = [
        pa.array(np.asarray(columns.frames, dtype=np.int32)),
        pa.array(round_values(columns.time, TIME_DECIMALS)),
    ]
    names = ["frame", "time"]
    for name, column in zip(columns.names, rows, strict=True):
        arrays.append(pa.array(column, mask=np.isnan(column)))
        names.append(name)
    for name, flags in zip(columns.names, filled, strict=True):
        arrays.append(pa.array(flags))
        names.append(f"{name}_filled")
    arrays.append(pa.array(_quality(columns).astype(np.uint8)))
    names.append("quality_flag")
    info = {
        **meta,
        "rate_hz": columns.rate_hz,
        "first_frame": columns.first_frame,
        "units": UNITS,
    }
    return pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(
        {"ujihand": json.dumps(info)}
    )


def angles_arrow(columns: AngleData, meta: dict) -> bytes:
    """Arrow IPC file of :func:`angles_table` (``pyarrow.ipc.open_file``,
    ``pandas.read_feather``); uncompressed: the numbers are copied, not encoded."""
    sink = pa.BufferOutputStream()
    table = angles_table(columns, meta)
    with pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue().to_pybytes()


def angles_parquet(columns: AngleData, meta: dict) -> bytes:
    """Parquet file of :func:`angles_table` (``pandas.read_parquet``).

    Plain encoding, no compression and no column statistics: angles at 4 decimals are
    nearly all distinct, so dictionary encoding (pyarrow's default) costs five times the
    write for nothing, and compression saves little on float64 samples.
    """
    out = io.BytesIO()
    pq.write_table(
        angles_table(columns, meta),
        out,
        compression="none",
        use_dictionary=False,
        write_statistics=False,
    )
    return out.getvalue()


#: Media type of each form, and whether it is text (then also kept gzipped).
MEDIA_TYPES = {
    SeriesForm.JSON: "application/json",
    SeriesForm.CSV: "text/csv",
    SeriesForm.ARROW: "application/vnd.apache.arrow.file",
    SeriesForm.PARQUET: "application/vnd.apache.parquet",
}
GZIPPED = {SeriesForm.JSON: SeriesForm.JSON_GZIP, SeriesForm.CSV: SeriesForm.CSV_GZIP}


def build(form: SeriesForm, columns: AngleData, meta: dict) -> bytes:
    """The bytes of ``columns`` in ``form`` (one of :data:`MEDIA_TYPES`)."""
    if form == SeriesForm.JSON:
        return angles_json(columns, meta)
    if form == SeriesForm.CSV:
        return angles_csv(columns)
    if form == SeriesForm.ARROW:
        return angles_arrow(columns, meta)
    if form == SeriesForm.PARQUET:
        return angles_parquet(columns, meta)
    raise ValueError(f"series form {form!r}: expected one of {', '.join(MEDIA_TYPES)}")
