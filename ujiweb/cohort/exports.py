"""Cohort rows as CSV or Parquet, streamed: the server holds one block of rows at a time.

The exports write Arrow record batches (:mod:`ujiweb.cohort.batches` for the summaries and
the event values, :mod:`ujiweb.cohort.curves` for the curves): ``csv_of_batches`` prints each
batch with pyarrow's CSV writer (floats as the shortest text that reads back as the same
float64; a missing value is an empty field; text is quoted), ``parquet_of_batches`` writes
each batch as a row group of one Parquet file, sent as soon as it is written. Both take the
same batches, so the two formats carry the same numbers by construction. The Parquet file's
metadata holds the data dictionary (``ujiweb.columns``: every column's type, units and
meaning; also in each field's metadata), where the angle dictionary is, and the query that
made it.
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterable, Iterator

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from ujiweb.cohort.ahead import prefetched
from ujiweb.cohort.columns import TYPES, Column
from ujiweb.cohort.dictionary import ANGLES_URL


def csv_header(columns: Iterable[Column]) -> bytes:
    return (",".join(c.name for c in columns) + "\n").encode()


def csv_stream(columns: tuple[Column, ...], blocks: Iterable[bytes]) -> Iterator[bytes]:
    yield csv_header(columns)
    yield from blocks


class _Collector:
    """A writable sink whose bytes are taken away after each row group."""

    def __init__(self):
        self.parts: list[bytes] = []
        self.closed = False
        self.position = 0

    def write(self, data) -> int:
        self.parts.append(bytes(data))
        self.position += len(data)
        return len(data)

    def tell(self) -> int:
        return self.position

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    def take(self) -> bytes:
        out, self.parts = b"".join(self.parts), []
        return out


def arrow_schema(columns: tuple[Column, ...], *, query: str = "", kind: str = "") -> pa.Schema:
    """The Arrow schema of ``columns`` (the types of ``columns.TYPES``), with the data
    dictionary in its metadata."""
    fields = [
        pa.field(
            c.name,
            getattr(pa, TYPES[c.type])(),
            metadata={"type": c.type, "units": c.units, "meaning": c.meaning},
        )
        for c in columns
    ]
    meta = {
        "ujiweb.export": kind,
        "ujiweb.columns": json.dumps([c.record() for c in columns]),
        "ujiweb.angles": ANGLES_URL,
        "ujiweb.query": query,
    }
    return pa.schema(fields, metadata=meta)


#: How the CSV exports print a batch (no header: ``csv_header`` writes it once).
CSV_OPTIONS = pa_csv.WriteOptions(include_header=False)


def csv_bytes(batch: pa.RecordBatch) -> bytes:
    """The CSV text (no header) of ``batch``."""
    # Written straight into Python's buffer: no second copy of the block.
    sink = io.BytesIO()
    pa_csv.write_csv(batch, sink, CSV_OPTIONS)
    return sink.getvalue()


def csv_of_batches(batches: Iterable[pa.RecordBatch]) -> Iterator[bytes]:
    """The CSV text (no header) of each record batch, one block per batch.

    Written in this thread: in a second one (as the Parquet row groups are), the blocks of
    text, allocated by one thread and freed by another, kept the server's memory 140 MB
    above its start for the whole export (about 20 MB here)."""
    for batch in batches:
        if batch.num_rows:
            yield csv_bytes(batch)


def parquet_of_batches(
    columns: tuple[Column, ...],
    batches: Iterable[pa.RecordBatch],
    *,
    query: str = "",
    kind: str = "",
) -> Iterator[bytes]:
    """A Parquet file of the record batches (of ``arrow_schema(columns)``'s fields), one row
    group per batch, its bytes sent after each row group."""
    schema = arrow_schema(columns, query=query, kind=kind)
    sink = _Collector()
    # Dictionary pages for the columns of few values only: a float64 column's values are
    # nearly all distinct, and trying them in a dictionary costs the writer a hash per
    # value and then a fall back to plain pages (measured: a fifth of the writer's time,
    # and a third of the file's size).
    repeated = [c.name for c in columns if c.type != "number"]
    # Page statistics (min / max) for the numbers and days only: those of the text columns
    # cost the writer a fifth of its time, for files read whole.
    ordered = [c.name for c in columns if c.type not in ("string", "uuid")]
    with pq.ParquetWriter(
        sink,
        schema,
        compression="zstd",
        use_dictionary=repeated,
        write_statistics=ordered,
    ) as writer:

        def row_group(batch: pa.RecordBatch) -> bytes:
            # Only the one writing thread touches the writer and its sink until the end.
            writer.write_batch(pa.RecordBatch.from_arrays(batch.columns, schema=schema))
            return sink.take()

        empty = True
        # Each row group is written in a second thread while this one reads the next batch
        # (so every database query stays in this thread); at most two batches are held.
        for part in prefetched(row_group, (b for b in batches if b.num_rows)):
            empty = False
            yield part
        if empty:
            writer.write_table(schema.empty_table())
    yield sink.take()
