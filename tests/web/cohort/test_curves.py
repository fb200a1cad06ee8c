"""Time-normalised curves equal numpy.interp on the stored series; trials without the
events are counted, not dropped; aggregates weigh subjects equally."""

from __future__ import annotations

import io

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.web.cohort.conftest import read_csv, stored_series
from ujiweb.cohort import columns as cols
from ujiweb.cohort.curves import resample
from ujiweb.processing.models import TrialResult

pytestmark = pytest.mark.django_db


def body(response) -> bytes:
    return b"".join(response.streaming_content)


def frames_of(result):
    with result.angles.file.open("rb") as f:
        from ujiweb.processing import formats

        return np.asarray(
            formats.read_angle_table(f.read(), ["mcp2_flexion"], markers=False).frames
        )


def test_resampling_a_known_signal_equals_numpy_interp():
    frames = np.arange(10, 110)
    signal = np.sin(frames / 7.0)[:, None] * np.array([1.0, 2.0])
    got = resample(frames, signal, 10, 109, 101)
    want = np.interp(np.linspace(10, 109, 101), frames, signal[:, 1])
    np.testing.assert_allclose(got[:, 1], want, rtol=0, atol=1e-12)
    between = resample(frames, signal, 30, 57, 11)
    np.testing.assert_allclose(
        between[:, 0], np.interp(np.linspace(30, 57, 11), frames, signal[:, 0]), atol=1e-12
    )


def test_an_instant_next_to_a_missing_frame_is_missing():
    frames = np.arange(5)
    signal = np.array([[0.0], [1.0], [np.nan], [3.0], [4.0]])
    got = resample(frames, signal, 0, 4, 9)[:, 0]
    assert got[0] == 0 and got[2] == 1.0 and got[8] == 4
    assert np.isnan(got[3]) and np.isnan(got[4]) and np.isnan(got[5])


def test_curves_over_the_whole_capture_equal_numpy_interp(cohort):
    api = cohort["api"]["alice"]
    rows = api.get(
        "/api/v1/curves/", {"angle": "mcp2_flexion", "points": 21, "page_size": 1000}
    ).json()
    assert rows["left_out"] == 0
    assert rows["count"] == TrialResult.objects.count() * 21
    first = rows["results"][0]
    assert list(first) == cols.names(cols.TRIAL + cols.CURVE)
    result = TrialResult.objects.get(trial__public_id=first["trial_id"])
    series, frames = stored_series(result, "mcp2_flexion"), frames_of(result)
    mine = [r for r in rows["results"] if r["trial_id"] == first["trial_id"]]
    want = np.interp(np.linspace(frames[0], frames[-1], 21), frames, series)
    got = np.array([np.nan if r["value"] is None else r["value"] for r in mine])
    np.testing.assert_allclose(got, want, atol=1e-9)
    assert [r["percent"] for r in mine] == list(np.linspace(0, 100, 21))


def test_curves_between_events_and_trials_without_them_are_counted(cohort):
    api = cohort["api"]["alice"]
    trial = cohort["sessions"][0].trials.first()
    s = trial.file.parse_summary
    onset, offset = s["first_frame"] + 20, s["first_frame"] + 120
    api.put(
        f"/api/v1/trials/{trial.public_id}/events/",
        {"events": {"onset": onset, "offset": offset}},
        format="json",
    )
    response = api.get(
        "/api/v1/curves/",
        {"angle": "pip2_flexion", "start": "onset", "end": "offset", "points": 11},
    )
    body_ = response.json()
    assert body_["left_out"] == TrialResult.objects.count() - 1
    assert response["X-Trials-Left-Out"] == str(body_["left_out"])
    result = trial.results.get()
    series, frames = stored_series(result, "pip2_flexion"), frames_of(result)
    want = np.interp(np.linspace(onset, offset, 11), frames, series)
    got = np.array([r["value"] for r in body_["results"]])
    np.testing.assert_allclose(got, want, atol=1e-9)
    csv = api.get(
        "/api/v1/curves/", {"start": "onset", "end": "offset", "points": 11, "format": "csv"}
    )
    assert csv["X-Trials-Left-Out"] == str(body_["left_out"])


def test_curves_as_csv_and_parquet_hold_the_same_numbers(cohort):
    api = cohort["api"]["alice"]
    query = {"angle": "mcp2_flexion,cmc1_flexion", "points": 11}
    frame = read_csv(body(api.get("/api/v1/curves/", {**query, "format": "csv"})))
    table = pq.read_table(
        io.BytesIO(body(api.get("/api/v1/curves/", {**query, "format": "parquet"})))
    ).to_pandas()
    assert len(frame) == len(table) == TrialResult.objects.count() * 2 * 11
    assert np.array_equal(
        frame["value"].to_numpy(float), table["value"].to_numpy(float), equal_nan=True
    )
    assert list(frame["trial_id"]) == list(table["trial_id"])
    pages = api.get("/api/v1/curves/", {**query, "page_size": 7, "page": 3}).json()["results"]
    assert [r["value"] for r in pages] == [
        None if v != v else v for v in frame["value"].iloc[14:21]
    ]


def test_aggregated_curves_average_each_subject_first(cohort):
    api = cohort["api"]["alice"]
    query = {"angle": "mcp2_flexion", "points": 5, "grasp_type": "1"}
    frame = read_csv(body(api.get("/api/v1/curves/", {**query, "format": "csv"})))
    rows = api.get("/api/v1/curves/", {**query, "aggregate": "sex"}).json()["rows"]
    per_subject = frame.groupby(["sex", "subject_id", "percent"])["value"].mean().reset_index()
    want = per_subject.groupby(["sex", "percent"])["value"].agg(["mean", "std", "count"])
    assert len(rows) == len(want)
    for r in rows:
        w = want.loc[(r["sex"], r["percent"])]
        assert r["mean"] == pytest.approx(w["mean"], rel=1e-9)
        assert r["n"] == w["count"]
        if r["n"] > 1:
            assert r["sd"] == pytest.approx(w["std"], rel=1e-9)
