"""One value per number: the bundle's CSV, the API's JSON and CSV, and the summaries of the
same run carry the same numbers (samples stored with 4 decimals, as float64)."""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest

from kinematics import precision
from tests.web.cohort.conftest import stored_series

pytestmark = pytest.mark.django_db


def test_bundle_csv_api_csv_api_json_and_summaries_agree(cohort):
    api = cohort["api"]["alice"]
    trial = cohort["sessions"][0].trials.first()
    result = trial.results.get()
    with result.angles_csv.file.open("rb") as f:
        bundle = pd.read_csv(f)
    api_csv = api.get(f"/api/v1/trials/{trial.public_id}/angles/", {"format": "csv"})
    served = pd.read_csv(io.BytesIO(api_csv.getvalue()))
    as_json = json.loads(api.get(f"/api/v1/trials/{trial.public_id}/angles/").getvalue())["angles"]
    summary = {
        r["angle"]: r
        for r in api.get("/api/v1/summaries/", {"subject_code": "A1", "page_size": 1000}).json()[
            "results"
        ]
        if r["trial_id"] == str(trial.public_id)
    }
    skip = ("frame", "time", "quality_flag")
    names = [c for c in bundle.columns if c not in skip and not c.endswith("_filled")]
    assert names
    for name in names:
        stored = stored_series(result, name)
        assert stored.dtype == np.float64
        assert np.array_equal(stored, precision.round_values(stored), equal_nan=True)
        assert np.array_equal(bundle[name].to_numpy(), stored, equal_nan=True), name
        assert np.array_equal(served[name].to_numpy(), stored, equal_nan=True), name
        from_json = np.array([np.nan if v is None else v for v in as_json[name]["values"]])
        assert np.array_equal(from_json, stored, equal_nan=True), name
        if name in summary:
            assert summary[name]["minimum"] == np.nanmin(stored)
            assert summary[name]["maximum"] == np.nanmax(stored)


def test_rounding_gives_the_text_the_writers_print():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-180, 180, 20000), [0.12345, 2.00005, -0.00004, np.nan]])
    y = precision.round_values(x)
    for a, b in zip(x, y, strict=True):
        if np.isnan(a):
            assert np.isnan(b)
        else:
            assert f"{b:.4f}" == f"{a:.4f}" and b == float(f"{a:.4f}")


def test_rounding_works_on_column_major_tables():
    x = np.asfortranarray(np.array([[94.81725, 1.0], [2.0, 11.89625]]))
    assert precision.round_values(x).tolist() == [[94.8173, 1.0], [2.0, 11.8963]]
