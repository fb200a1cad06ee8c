"""Cohort summaries: the rows, their numbers, the filters and the three formats."""

from __future__ import annotations

import io

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.web.cohort.conftest import read_csv, stored_series
from ujiweb.cohort import columns as cols
from ujiweb.processing.models import TrialResult

pytestmark = pytest.mark.django_db


def body(response) -> bytes:
    return b"".join(response.streaming_content)


def test_one_row_per_trial_result_and_angle_with_every_column(cohort):
    api = cohort["api"]["alice"]
    rows = api.get("/api/v1/summaries/", {"page_size": 1000}).json()
    n_results = TrialResult.objects.count()  # every one readable by alice
    angles_per_result = rows["count"] // n_results
    assert rows["count"] == n_results * angles_per_result and angles_per_result == 61
    first = rows["results"][0]
    assert list(first) == cols.names(cols.TRIAL + cols.SUMMARY)
    assert first["units"] == "deg" and first["quality"] in ("pass", "warn")
    assert first["side"] == "right" and first["cmc34"] in ("measured", "interpolate")
    assert first["rom"] == pytest.approx(first["maximum"] - first["minimum"], abs=1e-12)
    assert {r["lab"] for r in rows["results"]} == {"Lab A", "Lab B"}


def test_statistics_equal_numpy_on_the_stored_series(cohort):
    api = cohort["api"]["alice"]
    rows = api.get("/api/v1/summaries/", {"angle": "mcp2_flexion,pip3_flexion"}).json()
    assert rows["count"] == 2 * TrialResult.objects.count()
    for row in rows["results"]:
        result = TrialResult.objects.get(
            trial__public_id=row["trial_id"], run__public_id=row["run_id"]
        )
        v = stored_series(result, row["angle"])
        v = v[~np.isnan(v)]
        lo, hi = np.percentile(v, [2.5, 97.5])
        assert row["n_valid"] == v.size
        assert row["minimum"] == v.min() and row["maximum"] == v.max()
        assert row["mean"] == pytest.approx(v.mean(), rel=1e-12)
        assert row["sd"] == pytest.approx(v.std(ddof=1), rel=1e-12)
        assert row["p2_5"] == pytest.approx(lo, rel=1e-12)
        assert row["p97_5"] == pytest.approx(hi, rel=1e-12)
        assert row["rom_robust"] == pytest.approx(hi - lo, rel=1e-12)


def test_summaries_equal_the_per_trial_summary_endpoint(cohort):
    api = cohort["api"]["alice"]
    trial = cohort["sessions"][0].trials.first()
    per_trial = api.get(f"/api/v1/trials/{trial.public_id}/summary/").json()["angles"]
    rows = api.get("/api/v1/summaries/", {"subject_code": "A1", "page_size": 1000}).json()
    mine = [r for r in rows["results"] if r["trial_id"] == str(trial.public_id)]
    assert [r["angle"] for r in mine] == [a["angle"] for a in per_trial]
    for row, one in zip(mine, per_trial, strict=True):
        for name in ("minimum", "maximum", "mean", "sd", "p2_5", "p97_5", "n_valid", "n_filled"):
            assert row[name] == one[name], name
        assert row["rom"] == one["range_of_motion"]


def test_filters_narrow_the_rows_and_bad_values_are_named(cohort):
    api = cohort["api"]["alice"]

    def trials(**query):
        rows = api.get("/api/v1/summaries/", {"angle": "mcp2_flexion", **query}).json()
        return sorted(
            (r["subject_code"], r["trial_label"], r["repetition"]) for r in rows["results"]
        )

    assert trials(sex="female", grasp_type="1") == [
        ("A1", "Cyl", 1),
        ("A1", "Cyl", 2),
        ("B1", "Cyl", 1),
    ]
    assert trials(sex="male") == [("A2", "Cyl", 1), ("A2", "Pinch", 1)]
    assert trials(lab=str(cohort["lab_b"].public_id)) == [("B1", "Cyl", 1)]
    assert trials(grasp_type="9", label="pinch") == [("A1", "Pinch", 1), ("A2", "Pinch", 1)]
    assert trials(repetition="2") == [("A1", "Cyl", 2)]
    assert trials(age_min="31") == []
    assert trials(date_from="2026-03-03") == []
    assert len(trials(protocol="shap")) == 6
    for bad in ({"sex": "f"}, {"angle": "mcp9_flexion"}, {"grasp_type": "40"}, {"age_min": "x"}):
        response = api.get("/api/v1/summaries/", bad)
        assert response.status_code == 400
        assert response.json()["problems"][0]["field"] == next(iter(bad))


def test_csv_and_parquet_hold_the_same_rows_as_json(cohort):
    api = cohort["api"]["alice"]
    query = {"angle": "mcp2_flexion,cmc1_flexion"}
    page = api.get("/api/v1/summaries/", query).json()["results"]
    csv = api.get("/api/v1/summaries/", {**query, "format": "csv"})
    assert csv["Content-Type"].startswith("text/csv")
    frame = read_csv(body(csv))
    assert list(frame.columns) == cols.names(cols.TRIAL + cols.SUMMARY)
    assert len(frame) == len(page)
    parquet = api.get("/api/v1/summaries/", {**query, "format": "parquet"})
    table = pq.read_table(io.BytesIO(body(parquet)))
    assert table.num_rows == len(page)
    assert str(table.schema.field("session_date").type) == "date32[day]"
    assert str(table.schema.field("grasp_type").type) == "int64"
    assert str(table.schema.field("mean").type) == "double"
    from_parquet = table.to_pandas()
    for name in cols.names(cols.TRIAL + cols.SUMMARY):
        a = frame[name].astype(str).replace("nan", "")
        b = from_parquet[name].astype(str).replace({"None": "", "nan": "", "NaT": ""})
        if cols.BY_NAME[name].type == "number":
            assert np.array_equal(
                frame[name].to_numpy(float), from_parquet[name].to_numpy(float), equal_nan=True
            ), name
        elif cols.BY_NAME[name].type != "date":
            assert list(a) == list(b), name
    for row, (_, line) in zip(page, frame.iterrows(), strict=True):
        assert row["mean"] == line["mean"] and row["p97_5"] == line["p97_5"]


def test_the_parquet_file_carries_the_data_dictionary(cohort):
    response = cohort["api"]["alice"].get("/api/v1/summaries/", {"format": "parquet", "angle": "x"})
    assert response.status_code == 400
    response = cohort["api"]["alice"].get(
        "/api/v1/summaries/", {"format": "parquet", "sex": "male"}
    )
    meta = pq.read_schema(io.BytesIO(body(response))).metadata
    import json

    described = json.loads(meta[b"ujiweb.columns"])
    assert [c["name"] for c in described] == cols.names(cols.TRIAL + cols.SUMMARY)
    assert meta[b"ujiweb.angles"] == b"/api/v1/angles/"
    assert b"sex=male" in meta[b"ujiweb.query"]


def test_an_empty_result_is_an_empty_file_with_the_columns(cohort):
    api = cohort["api"]["eve"]
    assert read_csv(body(api.get("/api/v1/summaries/", {"format": "csv"}))).empty
    table = pq.read_table(io.BytesIO(body(api.get("/api/v1/summaries/", {"format": "parquet"}))))
    assert table.num_rows == 0 and table.column_names == cols.names(cols.TRIAL + cols.SUMMARY)


def test_the_dictionary_describes_every_column(cohort):
    d = cohort["api"]["alice"].get("/api/v1/summaries/dictionary/").json()
    assert [c["name"] for c in d["trial"] + d["summaries"]] == cols.names(cols.TRIAL + cols.SUMMARY)
    assert all(c["meaning"] and c["type"] for c in d["summaries"])
    assert "weigh equally" in d["aggregate_weighting"]


def test_trials_the_checks_failed_stay_out_unless_asked_for(cohort):
    api = cohort["api"]["alice"]
    failed = TrialResult.objects.filter(trial__label="Pinch").order_by("pk").first()
    failed.verdict = "fail"
    failed.save(update_fields=["verdict"])

    def trial_ids(**query):
        rows = api.get("/api/v1/summaries/", {"angle": "mcp2_flexion", **query}).json()
        return {(r["trial_id"], r["quality"]) for r in rows["results"]}

    everyone = {str(r.trial.public_id) for r in TrialResult.objects.all()}
    shown = trial_ids()
    assert {t for t, _ in shown} == everyone - {str(failed.trial.public_id)}
    assert {q for _, q in shown} <= {"pass", "warn"}
    assert trial_ids(quality="fail") == {(str(failed.trial.public_id), "fail")}
    assert {t for t, _ in trial_ids(quality="pass,warn,fail")} == everyone
