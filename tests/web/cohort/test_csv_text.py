"""The CSV that PostgreSQL prints (``csv_text``) holds the values of the Arrow path (the
record batches written by pyarrow, what the Parquet export and SQLite use), row for row,
however the trials are cut into blocks."""

from __future__ import annotations

import io

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pytest
from django.http import QueryDict

from tests.web.cohort.magnitudes import set_means
from ujiweb.cohort import batches, csv_text, curves, exports, filters
from ujiweb.cohort import columns as cols
from ujiweb.events import services as events
from ujiweb.processing.models import ResultCurve

pytestmark = pytest.mark.django_db


def parsed(text: bytes, columns) -> pa.Table:
    return pa_csv.read_csv(
        io.BytesIO(text),
        read_options=pa_csv.ReadOptions(column_names=[c.name for c in columns]),
        convert_options=pa_csv.ConvertOptions(
            column_types=exports.arrow_schema(columns), strings_can_be_null=True
        ),
    )


def both_paths(spec, trials, per_block: int) -> tuple[bytes, bytes]:
    printed = b"".join(csv_text.csv_blocks(spec, trials, per_block))
    arrow = b"".join(exports.csv_of_batches(batches.batches(spec, trials, per_block)))
    return printed, arrow


def assert_same_values(printed: bytes, arrow: bytes, columns) -> None:
    a, b = parsed(printed, columns), parsed(arrow, columns)
    assert a.num_rows == b.num_rows > 0
    for c in columns:
        x, y = a.column(c.name).to_pylist(), b.column(c.name).to_pylist()
        if c.type == "number":
            assert np.array_equal(np.array(x, float), np.array(y, float), equal_nan=True), c.name
        else:
            assert x == y, c.name


@pytest.mark.parametrize("per_block", [1, 2, 500])
@pytest.mark.parametrize("query", ["", "angle=mcp2_flexion,cmc1_abduction", "group=thumb&sex=male"])
def test_the_databases_summaries_csv_holds_the_values_of_the_arrow_path(cohort, per_block, query):
    f = filters.parse(QueryDict(query))
    trials = batches.trial_table(cohort["alice"], f)
    printed, arrow = both_paths(batches.summary_spec(f), trials, per_block)
    assert_same_values(printed, arrow, cols.TRIAL + cols.SUMMARY)
    assert printed == arrow


def test_numbers_of_every_magnitude_are_printed_as_pyarrow_prints_them(cohort):
    result = cohort["sessions"][0].trials.first().results.get()
    values = set_means(result, 7)
    f = filters.parse(QueryDict("subject_code=A1"))
    trials = batches.trial_table(cohort["alice"], f)
    printed, arrow = both_paths(batches.summary_spec(f), trials, 10)
    assert_same_values(printed, arrow, cols.TRIAL + cols.SUMMARY)
    assert printed == arrow
    table = parsed(printed, cols.TRIAL + cols.SUMMARY).to_pylist()
    means = [r["mean"] for r in table if r["trial_id"] == str(result.trial.public_id)]
    assert means[: len(values)] == values


def test_text_with_quotes_commas_and_line_ends_is_quoted_as_pyarrow_does(cohort):
    session = cohort["sessions"][0]
    session.protocol = 'SHAP, "short"\nform'
    session.save(update_fields=["protocol"])
    trial = session.trials.first()
    trial.object_name = ""
    trial.save(update_fields=["object_name"])
    f = filters.parse(QueryDict("subject_code=A1&angle=mcp2_flexion"))
    trials = batches.trial_table(cohort["alice"], f)
    printed, arrow = both_paths(batches.summary_spec(f), trials, 2)
    assert printed == arrow
    assert b'"SHAP, ""short""\nform"' in printed


@pytest.mark.parametrize("per_block", [1, 500])
def test_the_databases_event_values_csv_holds_the_values_of_the_arrow_path(cohort, per_block):
    alice = cohort["alice"]
    for i, trial in enumerate(cohort["sessions"][0].trials.order_by("position")):
        events.set_events(user=alice, trial=trial, events={"onset": 10 + i, "release": 50})
    for name in ("", "onset"):
        f = filters.parse(QueryDict("angle=mcp2_flexion,pip3_flexion"))
        trials = batches.trial_table(alice, f)
        spec = batches.event_value_spec(f, (name,) if name else ())
        printed, arrow = both_paths(spec, trials, per_block)
        assert_same_values(printed, arrow, cols.TRIAL + cols.EVENT_VALUE)
        assert printed == arrow


def test_a_filter_that_matches_nothing_prints_nothing(cohort):
    f = filters.parse(QueryDict("sex=male&grasp_type=33"))
    trials = batches.trial_table(cohort["alice"], f)
    assert list(csv_text.csv_blocks(batches.summary_spec(f), trials)) == []


@pytest.mark.parametrize("points", [7, 101])
def test_the_curves_csv_is_the_text_pyarrow_writes_of_their_record_batches(cohort, points):
    # Missing and tiny values in a stored curve (what 101 instants read).
    row = ResultCurve.objects.filter(angle="mcp2_flexion").order_by("pk").first()
    values = np.frombuffer(row.values, dtype="<f8").copy()
    values[3:6], values[7], values[8] = np.nan, 2.5e-7, -3e-5
    row.values = values.tobytes()
    row.save()
    f = filters.parse(QueryDict("angle=mcp2_flexion,cmc1_abduction,pip5_flexion"))
    plan = curves.plan(cohort["alice"], f, start=None, end=None, points=points)
    printed = b"".join(curves.csv_blocks(plan, per_batch=2))
    arrow = b"".join(exports.csv_of_batches(curves.record_batches(plan, per_batch=3)))
    assert printed == arrow
    assert printed.count(b"\n") == plan.count > 0
    if points == 101:
        assert b",,\n" not in printed and b",\n" in printed and b"2.5e-7" in printed
