"""The summaries' record batches read from the results' packed summaries.

The same batches as ``batches.batches(batches.summary_spec(f), trials)`` (same rows, order
and values; the tests hold them to it), without the database printing any number: for each
block of trials, one row per trial result (:class:`~ujiweb.processing.models.SummaryColumns`:
its rows' angle names and their numbers as packed records, read in binary), which numpy
reads as they are (:mod:`ujiweb.processing.summary_columns`). The angle names of a result
are one JSON text, the same for most results: each distinct text is read once, and each
row's angle and group are then a number into the names seen so far, which the angle and
group filters test and Arrow's ``take`` turns back into text. ``rom_robust`` is computed as
the database computes it (``p97_5 - p2_5``, float64). Results whose summaries are not packed
yet are packed first (:func:`ujiweb.processing.summary_columns.fill`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence

import numpy as np
import pyarrow as pa
from django.db import connection

from ujiweb.cohort import columns as cols
from ujiweb.cohort import csv_text, exports
from ujiweb.cohort.ahead import prefetched
from ujiweb.cohort.batches import N_FRAMES, TRIALS_PER_BATCH, fetch_binary, one_chunk
from ujiweb.cohort.filters import Filters
from ujiweb.cohort.rows import UNITS
from ujiweb.processing import summary_columns as packed
from ujiweb.processing.models import SummaryColumns

#: The packed field of each number column of ``columns.SUMMARY`` (``rom_robust`` is not).
_FLOATS = {
    "minimum": "minimum",
    "maximum": "maximum",
    "mean": "mean",
    "sd": "sd",
    "rom": "range_of_motion",
    "p2_5": "p2_5",
    "p97_5": "p97_5",
}
_TABLE = SummaryColumns._meta.db_table
#: Trials per batch (a Parquet row group): about 30,000 rows; at most three batches are held
#: (one written, one made, one read). Larger row groups cost the writer less per row.
PER_BATCH = 2 * TRIALS_PER_BATCH


class _Names:
    """The (angle, group) pairs of the results read so far, each a number (its code), and
    which of them the filters keep."""

    def __init__(self, f: Filters):
        self.angles, self.groups = set(f.angle), set(f.group)
        self.code: dict[tuple[str, str], int] = {}
        self.kept: list[bool] = []
        self.layouts: dict[str | bytes, np.ndarray] = {}

    def codes(self, angles: str | bytes) -> np.ndarray:
        """The code of each row of a result whose ``SummaryColumns.angles`` is ``angles``."""
        found = self.layouts.get(angles)
        if found is None:
            found = np.array([self._code(a, g) for a, g in json.loads(angles)], np.int64)
            self.layouts[angles] = found
        return found

    def _code(self, angle: str, group: str) -> int:
        key = (angle, group)
        if key not in self.code:
            self.code[key] = len(self.code)
            self.kept.append(
                (not self.angles or angle in self.angles)
                and (not self.groups or group in self.groups)
            )
        return self.code[key]

    def texts(self, which: int) -> pa.Array:
        """The angle (0) or group (1) of each code; an empty text is a missing value, as in
        the CSV."""
        return pa.array([key[which] or None for key in self.code], pa.string())


def _fetch_sql(n: int) -> tuple[str, str]:
    """SQL of the packed summaries of the results of one block: on PostgreSQL (one array
    parameter), elsewhere (``n`` placeholders)."""
    select = f'SELECT trial_result_id, %s, "values" FROM {_TABLE} WHERE layout = {packed.LAYOUT}'
    pg = select % "convert_to(angles, 'UTF8')" + " AND trial_result_id = ANY(%s)"
    other = select % "angles" + f" AND trial_result_id IN ({', '.join(['%s'] * n)})"
    return pg, other


def _packed_blocks(ids: list[list[int]]) -> Iterator[dict[int, tuple]]:
    """Result id -> (angles, values) of each block of ``ids``; on PostgreSQL read in binary,
    the next block while this thread works on the last."""
    if connection.vendor != "postgresql":
        for block in ids:
            with connection.cursor() as cursor:
                cursor.execute(_fetch_sql(len(block))[1], block)
                yield {rid: (a, bytes(v)) for rid, a, v in cursor.fetchall()}
        return
    connection.ensure_connection()
    raw = connection.connection
    sql = _fetch_sql(0)[0]

    def fetch(block: list[int]) -> dict[int, tuple]:
        return {rid: (a, v) for rid, a, v in fetch_binary(raw, sql, [block])}

    yield from prefetched(fetch, ids)


def _rows(
    block: pa.Table, found: dict[int, tuple], names: _Names
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The rows of the trials of ``block`` from their packed summaries ``found`` (a result
    missing there, deleted meanwhile, has no row) that the filters keep: each row's trial
    (its index in ``block``), its (angle, group) code and its packed record, in the export's
    order; None when no row is kept."""
    parts, codes, counts = [], [], []
    for rid in block.column("t_rid").to_pylist():
        got = found.get(rid)
        if got is None:
            counts.append(0)
            continue
        code = names.codes(got[0])
        parts.append(got[1])
        codes.append(code)
        counts.append(len(code))
    if not parts:
        return None
    code = np.concatenate(codes)
    records = packed.unpack(b"".join(parts))
    place = np.repeat(np.arange(block.num_rows), counts)
    kept = np.asarray(names.kept, bool)[code]
    if not kept.all():
        keep = np.flatnonzero(kept)
        if keep.size == 0:
            return None
        records, place, code = records[keep], place[keep], code[keep]
    return place, code, records


def _summary_arrays(
    block: pa.Table, rows: tuple[np.ndarray, np.ndarray, np.ndarray], names: _Names
) -> dict[str, pa.Array]:
    """The ``columns.SUMMARY`` arrays of ``rows`` (:func:`_rows` of ``block``)."""
    place, code, records = rows
    by_code, n = pa.array(code, pa.int64()), len(code)
    arrays = {
        "angle": names.texts(0).take(by_code),
        "group": names.texts(1).take(by_code),
        "units": pa.repeat(pa.scalar(UNITS), n),
        "n_frames": block.column(N_FRAMES).take(pa.array(place, pa.int64())),
    }
    for name in packed.COUNTS:
        arrays[name] = pa.array(np.ascontiguousarray(records[name]), pa.int64())
    for name, field in _FLOATS.items():
        arrays[name] = _floats(records[field], packed.missing_mask(records, field))
    low, high = records["p2_5"], records["p97_5"]
    either = packed.missing_mask(records, "p2_5") | packed.missing_mask(records, "p97_5")
    arrays["rom_robust"] = _floats(high - low, either)
    return arrays


def _batch(
    block: pa.Table, found: dict[int, tuple], names: _Names, schema: pa.Schema
) -> pa.RecordBatch | None:
    """The record batch of the trials of ``block`` from their packed summaries ``found``;
    None when no row is kept."""
    rows = _rows(block, found, names)
    if rows is None:
        return None
    index = pa.array(rows[0], pa.int64())
    arrays = {c.name: block.column(c.name).take(index) for c in cols.TRIAL}
    arrays.update(_summary_arrays(block, rows, names))
    return pa.RecordBatch.from_arrays([one_chunk(arrays[f.name]) for f in schema], schema=schema)


def _floats(values: np.ndarray, missing: np.ndarray) -> pa.Array:
    return pa.array(np.ascontiguousarray(values), pa.float64(), mask=missing)


def _found_blocks(
    trials: pa.Table, per_batch: int
) -> Iterator[tuple[int, pa.Table, dict[int, tuple]]]:
    """(first row, block of ``trials``, its packed summaries) for every ``per_batch`` trials,
    results not packed yet packed first."""
    ids: Sequence[int] = trials.column("t_rid").to_pylist()
    packed.fill(packed.missing(ids))
    starts = list(range(0, trials.num_rows, per_batch))
    blocks = [trials.slice(start, per_batch) for start in starts]
    keys = [b.column("t_rid").to_pylist() for b in blocks]
    yield from zip(starts, blocks, _packed_blocks(keys), strict=True)


def summary_batches(
    f: Filters, trials: pa.Table, per_batch: int = PER_BATCH
) -> Iterator[pa.RecordBatch]:
    """Record batches of ``columns.TRIAL + SUMMARY`` of the ``trials`` (a
    :func:`ujiweb.cohort.batches.trial_table`) that the filters ``f`` keep (its angles and
    groups), ``per_batch`` trials each, in the export's order."""
    schema = exports.arrow_schema(cols.TRIAL + cols.SUMMARY)
    names = _Names(f)
    for _, block, found in _found_blocks(trials, per_batch):
        batch = _batch(block, found, names, schema)
        if batch is not None:
            yield batch


def summary_csv_blocks(f: Filters, trials: pa.Table, per_batch: int = PER_BATCH) -> Iterator[bytes]:
    """The CSV text (no header) of :func:`summary_batches`, one block per batch: the text
    ``exports.csv_of_batches`` writes of those batches (the tests hold it to that), made
    with far less printing.

    Each trial's ``columns.TRIAL`` are printed once (:func:`csv_text.trial_prefixes`, as the
    database's CSV path does); pyarrow prints the ``columns.SUMMARY`` of a batch's rows, and
    each trial's text is put in front of each of its lines."""
    schema = exports.arrow_schema(cols.SUMMARY)
    prefixes = csv_text.trial_prefixes(trials)
    names = _Names(f)
    for start, block, found in _found_blocks(trials, per_batch):
        rows = _rows(block, found, names)
        if rows is None:
            continue
        arrays = _summary_arrays(block, rows, names)
        columns = [one_chunk(arrays[field.name]) for field in schema]
        batch = pa.RecordBatch.from_arrays(columns, schema=schema)
        text = exports.csv_bytes(batch)
        ends = np.flatnonzero(np.frombuffer(text, np.uint8) == ord("\n"))
        if len(ends) != batch.num_rows:
            raise ValueError("an angle, group or unit name holds a line end: no CSV row can")
        # Line j of the text is text[bounds[j]:bounds[j + 1]], its "\n" included.
        bounds = [0, *(ends + 1).tolist()]
        counts = np.bincount(rows[0], minlength=block.num_rows).tolist()
        parts, line = [], 0
        for i, k in enumerate(counts):
            if not k:
                continue
            parts += csv_text.prefixed(
                prefixes[start + i], text[bounds[line] : bounds[line + k] - 1]
            )
            line += k
        yield b"".join(parts)
