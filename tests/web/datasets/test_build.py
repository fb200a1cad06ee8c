"""A version's files: built from its pinned runs, the same bytes each build, never changed by
what is uploaded or re-run later, and the same numbers as the API."""

from __future__ import annotations

import hashlib
import io
import json

import pandas as pd
import pyarrow.parquet as pq
import pytest
from django.test import TestCase

from tests.web.datasets.conftest import build, read, unzip
from ujiweb.datasets import selectors, services
from ujiweb.processing.tasks import process_run
from ujiweb.studies import services as studies

pytestmark = pytest.mark.django_db


def test_a_version_pins_each_trial_to_the_run_it_was_frozen_with(frozen):
    version = frozen["version"]
    pins = list(version.pins.all())
    assert len(pins) == 6 and version.number == 1
    for pin in pins:
        assert pin.result.run.public_id == pin.run_public_id
        assert pin.result.trial.public_id == pin.trial_public_id
    assert selectors.contributing_labs(version) == ("Lab A", "Lab B")
    counts = selectors.counts_of(version)
    assert (counts.labs, counts.subjects, counts.sessions, counts.trials) == (2, 3, 3, 6)
    assert dict(counts.grasp_types) == {"1. Large diameter": 4, "9. Palmar pinch": 2}


def test_two_builds_of_a_version_are_byte_identical(frozen):
    first = build(frozen["version"])
    one = {f.path: read(first, f.path) for f in first.files.all()}
    second = build(first)
    two = {f.path: read(second, f.path) for f in second.files.all()}
    assert sorted(one) == sorted(two)
    assert {"summaries.parquet", "curves.csv", "bids.zip", "datacite.json"} <= set(one)
    different = [p for p in one if one[p] != two[p]]
    assert not different, different
    manifest = pd.read_csv(io.BytesIO(one["manifest.tsv"]), sep="\t")
    assert set(manifest["file"]) == set(one) - {"manifest.tsv"}
    for row in manifest.itertuples():
        assert row.size == len(one[row.file])
        assert row.sha256 == hashlib.sha256(one[row.file]).hexdigest()


def test_a_rerun_after_freezing_does_not_change_the_frozen_version(frozen, sent):
    alice, session = frozen["alice"], frozen["sessions"][0]
    before = build(frozen["version"])
    summaries_before = read(before, "summaries.csv")
    old_runs = set(pd.read_csv(io.BytesIO(summaries_before))["run_id"])
    with TestCase.captureOnCommitCallbacks(execute=True):
        run = studies.reprocess_session(user=alice, session=session)
    process_run.apply(args=[run.pk])
    after = build(before)
    assert read(after, "summaries.csv") == summaries_before
    assert str(run.public_id) not in old_runs
    with TestCase.captureOnCommitCallbacks(execute=False):
        v2 = services.freeze(user=alice, dataset=frozen["dataset"])
    change = selectors.diff(before, v2)
    assert change.added == () and change.removed == ()
    assert set(change.rerun) == {str(t.public_id) for t in session.trials.all()}
    v2 = build(v2)
    rows = pd.read_csv(io.BytesIO(read(v2, "summaries.csv")))
    assert str(run.public_id) in set(rows["run_id"])


def test_the_exports_hold_the_numbers_the_api_gives_for_the_version(frozen):
    version = build(frozen["version"])
    api = frozen["api"]["alice"]
    csv_rows = pd.read_csv(io.BytesIO(read(version, "summaries.csv")))
    parquet_rows = pq.read_table(io.BytesIO(read(version, "summaries.parquet"))).to_pandas()
    answer = api.get(
        "/api/v1/summaries/", {"dataset": str(version.public_id), "page_size": 1000}
    ).json()
    assert answer["count"] == len(csv_rows) == len(parquet_rows) == 6 * 61
    by_key = {(r["trial_id"], r["angle"]): r for r in answer["results"]}
    for row in csv_rows.itertuples():
        one = by_key[(row.trial_id, row.angle)]
        assert row.run_id == one["run_id"]
        for name in ("minimum", "maximum", "mean", "rom_robust"):
            assert getattr(row, name) == one[name], name
    assert list(parquet_rows["mean"]) == list(csv_rows["mean"])


def test_the_bids_angles_are_the_apis_angle_series(frozen):
    version = build(frozen["version"])
    api = frozen["api"]["alice"]
    tree = unzip(read(version, "bids.zip"))
    description = json.loads(tree["dataset_description.json"])
    assert description["License"] == "CC-BY-4.0"
    assert [a for a in description["Authors"]][:1] == ["Ana Pérez"]
    derived = sorted(p for p in tree if p.startswith("derivatives/") and p.endswith("_motion.tsv"))
    assert len(derived) == 6
    pin = version.pins.select_related("trial", "session__subject").get(session__subject__code="B1")
    mine = [p for p in derived if "sub-B1" in p]
    assert len(mine) == 1
    sidecar = mine[0].replace("_motion.tsv", "_channels.tsv")
    channels = pd.read_csv(io.BytesIO(tree[sidecar]), sep="\t")
    values = pd.read_csv(io.BytesIO(tree[mine[0]]), sep="\t", header=None, na_values="n/a")
    series = api.get(
        f"/api/v1/trials/{pin.trial_public_id}/angles/", {"angles": "mcp2_flexion"}
    ).json()
    column = list(channels["name"]).index("mcp2_flexion")
    ours = values[column].to_numpy()
    theirs = pd.Series(series["angles"]["mcp2_flexion"]["values"], dtype=float).to_numpy()
    assert len(ours) == len(theirs)
    assert ((ours == theirs) | (pd.isna(ours) & pd.isna(theirs))).all()


def _api_csv(api, path: str, version) -> pd.DataFrame:
    response = api.get(path, {"format": "csv", "dataset": str(version.public_id)})
    assert response.status_code == 200, response.content
    return pd.read_csv(io.BytesIO(b"".join(response.streaming_content)))


def test_a_versions_summaries_csv_holds_the_values_of_the_api_csv_of_its_trials(frozen):
    version = build(frozen["version"])
    ours = pd.read_csv(io.BytesIO(read(version, "summaries.csv")))
    theirs = _api_csv(frozen["api"]["alice"], "/api/v1/summaries/", version)
    assert len(ours) == 6 * 61
    assert list(ours.columns) == list(theirs.columns)
    pd.testing.assert_frame_equal(ours, theirs, check_exact=True)


def test_a_versions_event_values_csv_holds_the_values_of_the_api_csv_of_its_trials(frozen):
    api = frozen["api"]["alice"]
    for session in frozen["sessions"][:2]:
        trial = session.trials.first()
        first = trial.file.parse_summary["first_frame"]
        url = f"/api/v1/trials/{trial.public_id}/events/"
        response = api.put(
            url, {"events": {"onset": first + 10, "contact": first + 40}}, format="json"
        )
        assert response.status_code == 200, response.content
    version = build(frozen["version"])
    ours = pd.read_csv(io.BytesIO(read(version, "event_values.csv")))
    theirs = _api_csv(api, "/api/v1/event-values/", version)
    assert len(ours) == 2 * 2 * 61
    assert set(ours["event"]) == {"onset", "contact"}
    pd.testing.assert_frame_equal(ours, theirs, check_exact=True)
    parquet = pq.read_table(io.BytesIO(read(version, "event_values.parquet"))).to_pandas()
    assert list(parquet["value"].fillna(-1e9)) == list(ours["value"].fillna(-1e9))
