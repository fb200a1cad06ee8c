"""Each result stores its summaries packed as columns when its run finishes; they hold its
summary rows exactly; the Parquet export's batches read from them equal the record batches
of the SQL rows (the plain path), however cut and filtered, NULLs and odd numbers included,
and the CSV text made from them is the text pyarrow writes of those batches; results stored
before get theirs on first use; and the Parquet file holds the CSV's values."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest
from django.db import connection
from django.http import QueryDict

from tests.web.cohort.magnitudes import set_means
from ujiweb.cohort import batches, exports, filters, packed
from ujiweb.cohort import columns as cols
from ujiweb.processing import summary_columns
from ujiweb.processing.models import AngleSummary, SummaryColumns, TrialResult

pytestmark = pytest.mark.django_db


def stored_rows(result_id: int) -> list[tuple]:
    """The result's summary rows, the plain reference: the fields packed, in id order."""
    found = AngleSummary.objects.filter(trial_result_id=result_id).order_by("id")
    return list(found.values_list(*summary_columns.FIELDS))


def unpacked(row: SummaryColumns) -> list[tuple]:
    """The summary rows a SummaryColumns row holds, as ``stored_rows`` gives them."""
    records = summary_columns.unpack(bytes(row.values))
    missing = {n: summary_columns.missing_mask(records, n) for n in summary_columns.FLOATS}
    out = []
    for i, (angle, group) in enumerate(json.loads(row.angles)):
        floats = [None if missing[n][i] else float(records[n][i]) for n in missing]
        counts = [int(records[n][i]) for n in summary_columns.COUNTS]
        out.append((angle, group, *floats, *counts))
    assert len(out) == len(records)
    return out


def same(a: list[tuple], b: list[tuple]) -> bool:
    """Equal rows, NaN equal to NaN and -0.0 apart from 0.0."""

    def key(v):
        if isinstance(v, float):
            return ("nan",) if math.isnan(v) else (v, math.copysign(1.0, v))
        return v

    return [tuple(map(key, r)) for r in a] == [tuple(map(key, r)) for r in b]


def concat(found) -> pa.Table:
    return pa.Table.from_batches(
        list(found), schema=exports.arrow_schema(cols.TRIAL + cols.SUMMARY)
    )


def test_a_finished_run_stores_every_results_summaries_packed(cohort):
    results = list(TrialResult.objects.values_list("pk", flat=True))
    assert results and SummaryColumns.objects.count() == len(results)
    for rid in results:
        row = SummaryColumns.objects.get(trial_result_id=rid)
        assert row.layout == summary_columns.LAYOUT
        want = stored_rows(rid)
        differ = [(a, b) for a, b in zip(unpacked(row), want, strict=True) if not same([a], [b])]
        assert len(want) == 61 and differ == []


def odd_values(result_id: int) -> None:
    """Give a result's summaries the values a plain reading could get wrong: NULLs, NaN,
    -0.0, tiny and huge numbers, an empty group; then drop its packed copy, as whoever
    changes a packed field must."""
    rows = list(AngleSummary.objects.filter(trial_result_id=result_id).order_by("id")[:6])
    rows[0].minimum = rows[0].maximum = rows[0].mean = rows[0].sd = None
    rows[0].range_of_motion = rows[0].p2_5 = rows[0].p97_5 = None
    rows[2].mean, rows[2].minimum = -0.0, 1e-7
    rows[3].p2_5, rows[3].p97_5 = 2.5e-5, 123456.789012345
    rows[4].group = ""
    rows[5].p2_5 = None  # rom_robust missing, p97_5 not
    AngleSummary.objects.bulk_update(
        rows, ["minimum", "maximum", "mean", "sd", "range_of_motion", "p2_5", "p97_5", "group"]
    )
    if connection.vendor == "postgresql":  # SQLite keeps no NaN
        with connection.cursor() as cursor:
            cursor.execute(
                "UPDATE processing_anglesummary SET sd = 'NaN'::float8 WHERE id = %s", [rows[1].pk]
            )
    summary_columns.forget([result_id])


@pytest.mark.parametrize("per_batch", [1, 2, 500])
@pytest.mark.parametrize(
    "query", ["", "angle=mcp2_flexion,cmc1_abduction", "group=thumb&sex=male", "angle=nothing_x"]
)
def test_packed_batches_equal_the_batches_of_the_sql_rows(cohort, per_batch, query):
    odd_values(TrialResult.objects.order_by("pk").first().pk)
    alice = cohort["alice"]
    if "nothing" in query:  # an angle no row has (the API refuses unknown names)
        f = filters.Filters(angle=("nothing_x",))
    else:
        f = filters.parse(QueryDict(query))
    trials = batches.trial_table(alice, f)
    want = concat(batches.batches(batches.summary_spec(f), trials, per_batch=per_batch))
    got = concat(packed.summary_batches(f, trials, per_batch=per_batch))
    assert got.schema.equals(want.schema, check_metadata=True)
    assert got.num_rows == want.num_rows
    assert (got.num_rows > 0) == ("nothing" not in query)
    for c in got.column_names:
        a, b = got.column(c).to_pylist(), want.column(c).to_pylist()
        assert same([(v,) for v in a], [(v,) for v in b]), c


def arrow_csv(f, trials, per_batch: int) -> bytes:
    """The plain CSV: pyarrow's text of the record batches of the SQL rows."""
    found = batches.batches(batches.summary_spec(f), trials, per_batch=per_batch)
    return b"".join(exports.csv_of_batches(found))


@pytest.mark.parametrize("per_batch", [1, 2, 500])
@pytest.mark.parametrize(
    "query", ["", "angle=mcp2_flexion,cmc1_abduction", "group=thumb&sex=male", "angle=nothing_x"]
)
def test_the_packed_csv_is_the_text_of_the_batches_of_the_sql_rows(cohort, per_batch, query):
    odd_values(TrialResult.objects.order_by("pk").first().pk)
    if "nothing" in query:
        f = filters.Filters(angle=("nothing_x",))
    else:
        f = filters.parse(QueryDict(query))
    trials = batches.trial_table(cohort["alice"], f)
    got = b"".join(packed.summary_csv_blocks(f, trials, per_batch=per_batch))
    assert got == arrow_csv(f, trials, per_batch)
    assert (got == b"") == ("nothing" in query)
    if not got:
        return
    rows = sum(b.num_rows for b in batches.batches(batches.summary_spec(f), trials))
    assert got.count(b"\n") == rows


def test_the_packed_csv_prints_numbers_and_text_as_pyarrow_does(cohort):
    """Numbers of every magnitude, and trial text with quotes, commas and line ends."""
    session = cohort["sessions"][0]
    session.protocol = 'SHAP, "short"\nform'
    session.save(update_fields=["protocol"])
    result = session.trials.order_by("position").first().results.get()
    values = set_means(result, 11)
    summary_columns.forget([result.pk])
    f = filters.parse(QueryDict(""))
    trials = batches.trial_table(cohort["alice"], f)
    got = b"".join(packed.summary_csv_blocks(f, trials, per_batch=3))
    assert got == arrow_csv(f, trials, 3)
    assert b'"SHAP, ""short""\nform"' in got
    table = pa_csv.read_csv(
        io.BytesIO(exports.csv_header(cols.TRIAL + cols.SUMMARY) + got),
        convert_options=pa_csv.ConvertOptions(
            column_types=exports.arrow_schema(cols.TRIAL + cols.SUMMARY), strings_can_be_null=True
        ),
    ).to_pylist()
    means = [r["mean"] for r in table if r["trial_id"] == str(result.trial.public_id)]
    assert means[: len(values)] == values


def test_results_stored_before_get_theirs_packed_on_first_use(cohort):
    results = list(TrialResult.objects.order_by("pk").values_list("pk", flat=True))
    SummaryColumns.objects.filter(trial_result_id__in=results[:3]).delete()
    SummaryColumns.objects.filter(trial_result_id=results[3]).update(layout=0, values=b"")
    alice = cohort["alice"]
    f = filters.parse(QueryDict(""))
    trials = batches.trial_table(alice, f)
    want = concat(batches.batches(batches.summary_spec(f), trials))
    got = concat(packed.summary_batches(f, trials))
    assert got.to_pylist() == want.to_pylist()
    for rid in results[:4]:
        row = SummaryColumns.objects.get(trial_result_id=rid)
        assert row.layout == summary_columns.LAYOUT and same(unpacked(row), stored_rows(rid))
    assert summary_columns.missing(results) == []


def test_a_result_with_no_summary_is_packed_empty(cohort):
    result = TrialResult.objects.order_by("pk").first()
    AngleSummary.objects.filter(trial_result=result).delete()
    summary_columns.forget([result.pk])
    summary_columns.fill([result.pk])
    row = SummaryColumns.objects.get(trial_result=result)
    assert unpacked(row) == [] and summary_columns.missing([result.pk]) == []


def test_an_event_change_leaves_the_packed_fields_as_stored(cohort):
    """update_event_values writes only fields that are not packed."""
    from ujiweb.processing import services

    result = TrialResult.objects.order_by("pk").first()
    trial = result.trial
    trial.event_frame = result.first_frame + 3
    trial.save(update_fields=["event_frame"])
    services.update_event_values(trial)
    assert AngleSummary.objects.filter(trial_result=result, event_frame__isnull=False).exists()
    row = SummaryColumns.objects.get(trial_result=result)
    assert same(unpacked(row), stored_rows(result.pk))


def test_the_parquet_export_holds_the_values_of_the_csv_export(cohort):
    """Every row and value of the API's Parquet equals the API's CSV, the numbers to the bit
    (both read the packed summaries; the tests above hold each to the SQL rows)."""
    odd_values(TrialResult.objects.order_by("pk").first().pk)
    api = cohort["api"]["alice"]
    columns = cols.TRIAL + cols.SUMMARY
    csv = b"".join(api.get("/api/v1/summaries/", {"format": "csv"}).streaming_content)
    body = b"".join(api.get("/api/v1/summaries/", {"format": "parquet"}).streaming_content)
    parquet = pq.read_table(io.BytesIO(body))
    from_csv = pa_csv.read_csv(
        io.BytesIO(csv),
        convert_options=pa_csv.ConvertOptions(
            column_types=exports.arrow_schema(columns),
            null_values=[""],  # "NaN" is a number
            strings_can_be_null=True,
        ),
    )
    assert parquet.num_rows == from_csv.num_rows == 61 * TrialResult.objects.count()
    assert parquet.schema.equals(exports.arrow_schema(columns, query="format=parquet"))
    for c in columns:
        a, b = from_csv.column(c.name).to_pylist(), parquet.column(c.name).to_pylist()
        assert same([(v,) for v in a], [(v,) for v in b]), c.name
    assert sum(1 for v in parquet.column("sd").to_pylist() if v is not None and v != v) == 1


def test_the_packed_bytes_read_back_as_numbers(cohort):
    """The layout is the documented one: little-endian float64, int64 and the null byte."""
    row = SummaryColumns.objects.order_by("pk").first()
    records = summary_columns.unpack(bytes(row.values))
    first = stored_rows(row.trial_result_id)[0]
    raw = bytes(row.values)[: summary_columns.RECORD.itemsize]
    assert len(bytes(row.values)) == 61 * summary_columns.RECORD.itemsize
    assert np.frombuffer(raw[:8], "<f8")[0] == first[2] == records["minimum"][0]
