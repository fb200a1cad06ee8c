"""The trial page's summary table as CSV: one row per angle, the API's fields and numbers.

The columns are those of the API's ``trials/{id}/summary/`` (``ujiweb.api.serializers.
SummarySerializer``), and each number is written as the shortest text that reads back as the
same float, as JSON writes it: the file and the API give the same values.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable

from ujiweb.processing.models import AngleSummary

COLUMNS = AngleSummary.SHOWN_FIELDS


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def csv_text(rows: Iterable[AngleSummary]) -> str:
    """The summaries as CSV text with a header row; empty cells where a value is missing."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow([_cell(getattr(row, name)) for name in COLUMNS])
    return out.getvalue()
