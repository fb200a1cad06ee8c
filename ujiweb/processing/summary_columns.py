"""A trial result's summaries packed as columns of numbers, which the cohort summaries'
CSV and Parquet exports read instead of the summary rows.

Printed by the database as text, the 61 summary rows of each of 10,000 trials cost it more
CPU than the whole export may take, and the server as much again to parse them. So each
result also stores its summaries (its :class:`~ujiweb.processing.models.AngleSummary` rows,
in their order) once more, packed in one
:class:`~ujiweb.processing.models.SummaryColumns` row: ``angles``, the JSON list of each
row's ``[angle, group]``; ``values``, one ``RECORD`` per row (little-endian float64 of
``FLOATS``, int64 of ``COUNTS``, and a byte whose bit ``j`` marks ``FLOATS[j]`` missing),
which numpy reads as it is (:func:`unpack`). They are packed from the summary rows as the
database stores them (:func:`fill`): by the worker, in the transaction that stores a run's
results, and by the first export that needs those of a result stored before them.

The summaries' exported fields are never changed once written: a run stores its results'
summaries in one transaction and a new run makes new results; the only later edit
(``processing.services.update_event_values``) writes ``event_frame`` and ``value_at_event``,
which are not packed; deleting a result deletes both. Whoever changes a packed field must
delete the result's row here (:func:`forget`), which the next export packs again.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence

import numpy as np
from django.db import connection, transaction

from ujiweb.processing.models import AngleSummary, SummaryColumns, TrialResult

#: Version of the packing; rows of another are packed again (``SummaryColumns.layout``).
LAYOUT = 1
#: The packed numbers of a summary row, in the order of ``RECORD``.
FLOATS = ("minimum", "maximum", "mean", "sd", "range_of_motion", "p2_5", "p97_5")
COUNTS = ("n_valid", "n_filled")
#: AngleSummary fields packed, in the order :func:`pack` reads them from a row.
FIELDS = ("angle", "group", *FLOATS, *COUNTS)
RECORD = np.dtype(
    [*((name, "<f8") for name in FLOATS), *((name, "<i8") for name in COUNTS), ("nulls", "u1")]
)
#: Results packed per query of :func:`fill`.
FILL_CHUNK = 500


def pack(rows: Sequence[Sequence]) -> tuple[str, bytes]:
    """``(angles, values)`` of summary rows, each the values of ``FIELDS`` in turn."""
    records = np.zeros(len(rows), RECORD)
    if rows:
        by_field = dict(zip(FIELDS, zip(*rows, strict=True), strict=True))
        for j, name in enumerate(FLOATS):
            found = by_field[name]
            missing = np.fromiter((v is None for v in found), bool, len(rows))
            records[name] = [np.nan if v is None else v for v in found]
            records["nulls"] |= missing.astype(np.uint8) << j
        for name in COUNTS:
            records[name] = by_field[name]
    names = [[angle, group] for angle, group, *_ in rows]
    return json.dumps(names, separators=(",", ":")), records.tobytes()


def unpack(values: bytes) -> np.ndarray:
    """The records of ``values`` (one or more results' ``values`` joined), read in place."""
    return np.frombuffer(values, RECORD)


def missing_mask(records: np.ndarray, name: str) -> np.ndarray:
    """True where the ``FLOATS`` field ``name`` of ``records`` is missing (NULL)."""
    return ((records["nulls"] >> FLOATS.index(name)) & 1).astype(bool)


def missing(result_ids: Sequence[int]) -> list[int]:
    """Those of ``result_ids`` whose summaries are not packed (in this ``LAYOUT``)."""
    have: set[int] = set()
    table = SummaryColumns._meta.db_table
    with connection.cursor() as cursor:
        if connection.vendor == "postgresql":
            # One array parameter: an IN list of every export's results costs its building.
            cursor.execute(
                f"SELECT trial_result_id FROM {table} WHERE layout = %s "
                "AND trial_result_id = ANY(%s)",
                [LAYOUT, list(result_ids)],
            )
            have.update(rid for (rid,) in cursor.fetchall())
        else:
            for start in range(0, len(result_ids), FILL_CHUNK):
                chunk = list(result_ids[start : start + FILL_CHUNK])
                cursor.execute(
                    f"SELECT trial_result_id FROM {table} WHERE layout = %s "
                    f"AND trial_result_id IN ({', '.join(['%s'] * len(chunk))})",
                    [LAYOUT, *chunk],
                )
                have.update(rid for (rid,) in cursor.fetchall())
    return [rid for rid in result_ids if rid not in have]


def fill(result_ids: Sequence[int]) -> None:
    """Pack and store the summaries of ``result_ids`` (results stored before their packed
    columns were, or packed in another layout)."""
    for start in range(0, len(result_ids), FILL_CHUNK):
        chunk = list(result_ids[start : start + FILL_CHUNK])
        # A result deleted meanwhile is left out (its row would name no result).
        present = TrialResult.objects.filter(pk__in=chunk).values_list("pk", flat=True)
        rows: dict[int, list[tuple]] = {rid: [] for rid in present}
        found = (
            AngleSummary.objects.filter(trial_result_id__in=chunk)
            .order_by("trial_result_id", "id")
            .values_list("trial_result_id", *FIELDS)
        )
        for rid, *row in found:
            rows[rid].append(tuple(row))
        with transaction.atomic():
            SummaryColumns.objects.filter(trial_result_id__in=chunk).delete()
            SummaryColumns.objects.bulk_create(
                [
                    SummaryColumns(trial_result_id=rid, layout=LAYOUT, angles=a, values=v)
                    for rid, (a, v) in ((rid, pack(r)) for rid, r in rows.items())
                ],
                ignore_conflicts=True,  # a concurrent export stored the same columns
            )


def forget(result_ids: Iterable[int]) -> None:
    """Drop the packed summaries of ``result_ids`` (after a change of a packed field); the
    next export packs them again."""
    SummaryColumns.objects.filter(trial_result_id__in=list(result_ids)).delete()
