"""Cohort CSV exports whose text PostgreSQL prints, a block of trials at a time: the event
values' (the summaries' CSV is printed from their packed numbers,
:func:`ujiweb.cohort.packed.summary_csv_blocks`, which uses this module's trial text).

Parsing the database's numbers into Arrow and printing them again costs the serving process
about as much as the database spends printing them. So on PostgreSQL this CSV export keeps
the database's text:

1. each trial's columns (``columns.TRIAL``) are printed once per trial by pyarrow's CSV
   writer, from the :func:`ujiweb.cohort.batches.trial_table` (the same text as the Arrow
   path prints for them);
2. for each block of trials, one query gives, per trial result, its rows (a
   :class:`ujiweb.cohort.batches.Spec`) printed by the database as CSV lines in the rows'
   order (``string_agg ... ORDER BY``): text quoted, an empty or missing value an empty
   field, numbers as PostgreSQL prints them;
3. the trial's text is put in front of each of its lines (a ``bytes.replace``), the trials in
   the export's order.

The text is that of the Arrow path (:func:`ujiweb.cohort.exports.csv_of_batches`, which the
Parquet export and the other databases use): both print the shortest digits that read back
as the same float64, and the few numbers whose notation differs (below 1e-4 in magnitude)
are printed as pyarrow does (:func:`_number`). Elsewhere (SQLite) the Arrow path writes the
CSV.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pa_csv
from django.db import connection

from ujiweb.cohort import batches, exports
from ujiweb.cohort import columns as cols
from ujiweb.cohort.ahead import prefetched

#: Trials per query: about 15,000 summary rows, 6 MB of CSV.
TRIALS_PER_BLOCK = batches.TRIALS_PER_BATCH
#: Ends each trial's text while pyarrow prints them (PostgreSQL text never holds it).
_END = "\x00"


def row_texts(table: pa.Table) -> list[bytes]:
    """The CSV text of each row of ``table`` as pyarrow prints it, followed by a comma."""
    if table.num_rows == 0:
        return []
    sink = pa.BufferOutputStream()
    pa_csv.write_csv(table, sink, pa_csv.WriteOptions(include_header=False, eol=_END))
    found = sink.getvalue().to_pybytes().split(_END.encode())[:-1]
    if len(found) != table.num_rows:
        raise ValueError("a text value holds a NUL character: no CSV line can hold it")
    return [line + b"," for line in found]


def trial_prefixes(trials: pa.Table) -> list[bytes]:
    """The CSV text of each trial's ``columns.TRIAL`` columns, followed by a comma."""
    return row_texts(trials.select([c.name for c in cols.TRIAL]))


def prefixed(prefix: bytes, lines: bytes) -> list[bytes]:
    """The parts of the CSV ``lines`` (no line end after the last) with ``prefix`` (a
    trial's text) in front of each line, and a line end after the last."""
    return [prefix, lines.replace(b"\n", b"\n" + prefix), b"\n"]


def repeated_lines(prefixes: list[bytes], middle: list[bytes], last: pa.Array) -> bytes:
    """CSV lines of each prefix in turn followed by each of ``middle`` in turn and a field of
    ``last`` (``len(prefixes) * len(middle)`` values, printed by pyarrow; null: empty): the
    text of a table whose first columns repeat each trial's values over its rows and whose
    next ones repeat the same rows for every trial (the curves' angle and percent)."""
    n, m = len(middle), len(prefixes)
    text = pc.binary_join_element_wise(
        pa.array(prefixes, pa.binary()).take(pa.array(np.repeat(np.arange(m), n), pa.int64())),
        pa.array(middle, pa.binary()).take(pa.array(np.tile(np.arange(n), m), pa.int64())),
        pc.cast(last, pa.string()).cast(pa.binary()).fill_null(b""),
        pa.scalar(b"\n", pa.binary()),
        b"",
    )
    # The lines lie end to end in the array's data buffer: that buffer is the text.
    offsets = np.frombuffer(text.buffers()[1], dtype=np.int32)
    start, end = offsets[text.offset], offsets[text.offset + len(text)]
    return text.buffers()[2][start:end].to_pybytes()


def _number(x: str) -> str:
    """SQL of the float8 ``x`` as pyarrow prints it, for magnitudes below 1e10.

    Both print the shortest digits that read back as the same float64; PostgreSQL writes
    ``d.ddde-05`` below 1e-4 where pyarrow writes ``0.0000dddd`` down to 1e-6, and
    ``d.ddde-7`` (no zero padding) below. Text is made over only for those rare numbers.
    (From 1e10 on, pyarrow writes an exponent and PostgreSQL from 1e15: no angle, in
    degrees, comes near.)"""
    text = f"({x})::text"
    mantissa, exponent = f"split_part({text}, 'e', 1)", f"(-split_part({text}, 'e', 2)::int)"
    return (
        f"CASE WHEN abs({x}) >= float8 '1e-4' OR {x} = float8 '0' THEN {text} "
        f"WHEN abs({x}) >= float8 '1e-6' THEN CASE WHEN {x} < 0 THEN '-' ELSE '' END || '0.' || "
        f"repeat('0', {exponent} - 1) || replace(ltrim({mantissa}, '-'), '.', '') "
        f"ELSE {mantissa} || 'e-' || {exponent}::text END"
    )


def _field(expression: str, type_: str) -> str:
    """SQL of ``expression`` as one CSV field as the Arrow path prints it, NULL for an empty
    field (:func:`batches.csv_line`): text quoted (an empty text is a missing value), numbers
    as pyarrow prints them (:func:`_number`), days as YYYY-MM-DD."""
    if type_ == "number":
        return _number(expression)
    return batches._text_or_null(expression, type_)


def _lines_sql(spec: batches.Spec) -> str:
    """One row per trial result of the block: its key and its lines (no trailing newline).
    The parameters: the block's keys, then one array per ``spec.from_trial`` column, then
    ``spec.params``."""
    trial_cols = list(dict.fromkeys(spec.from_trial.values()))
    fields = []
    for c in spec.columns:
        if c.name in spec.from_trial:
            fields.append(_field(f't."{spec.from_trial[c.name]}"', c.type))
        else:
            fields.append(_field(spec.select[c.name], c.type))
    arrays = ", ".join(["%s::bigint[]"] * (1 + len(trial_cols)))
    names = ", ".join(['"t_key"', *(f'"{n}"' for n in trial_cols)])
    line = batches.csv_line(fields)
    return (
        f"SELECT t.t_key, convert_to(string_agg({line}, E'\\n' ORDER BY "
        f"{', '.join(spec.order)}), 'UTF8') "
        f"FROM {spec.source} JOIN unnest({arrays}) AS t({names}) ON {spec.key} = t.t_key "
        f"WHERE TRUE{spec.where} GROUP BY t.t_key"
    )


def csv_blocks(
    spec: batches.Spec, trials: pa.Table, per_block: int = TRIALS_PER_BLOCK
) -> Iterator[bytes]:
    """The CSV text (no header) of ``columns.TRIAL + spec.columns`` of the ``trials`` (a
    :func:`ujiweb.cohort.batches.trial_table`), one block of bytes per ``per_block`` trials,
    in the export's order."""
    if connection.vendor != "postgresql":
        yield from exports.csv_of_batches(batches.batches(spec, trials, per_block))
        return
    prefixes = trial_prefixes(trials)
    sql = _lines_sql(spec)
    trial_cols = list(dict.fromkeys(spec.from_trial.values()))
    starts = list(range(0, trials.num_rows, per_block))
    connection.ensure_connection()
    raw = connection.connection

    def fetch(start: int) -> tuple[list[int], dict[int, bytes]]:
        # Fetched in binary: the lines arrive as bytes, with no decoding into Python text.
        block = trials.slice(start, per_block)
        keys = block.column("t_rid").to_pylist()
        params = [keys, *(block.column(n).to_pylist() for n in trial_cols), *spec.params]
        return keys, dict(batches.fetch_binary(raw, sql, params))

    # The database prints the next block while this thread joins the last.
    for start, (keys, found) in zip(starts, prefetched(fetch, starts), strict=True):
        parts = []
        for i, key in enumerate(keys):
            lines = found.get(key)
            if lines is None:
                continue
            parts += prefixed(prefixes[start + i], lines)
        if parts:
            yield b"".join(parts)
