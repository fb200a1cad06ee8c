"""Named events: set through the API, refused outside the capture, and their angle values."""

from __future__ import annotations

import numpy as np
import pytest

from tests.web.cohort.conftest import stored_series
from ujiweb.events.models import TrialEvent
from ujiweb.processing.tasks import process_run
from ujiweb.studies import services as runs

pytestmark = pytest.mark.django_db


def frames_of(trial):
    s = trial.file.parse_summary
    return s["first_frame"], s["last_frame"]


def test_events_are_set_read_and_replaced_through_the_api(cohort):
    api = cohort["api"]["alice"]
    trial = cohort["sessions"][0].trials.first()
    first, last = frames_of(trial)
    url = f"/api/v1/trials/{trial.public_id}/events/"
    response = api.put(url, {"events": {"onset": first + 10, "offset": last - 5}}, format="json")
    assert response.status_code == 200, response.content
    assert response.json()["events"] == {"onset": first + 10, "offset": last - 5}
    assert api.get(url).json()["first_frame"] == first
    api.put(url, {"events": {"contact": first + 50}}, format="json")
    assert api.get(url).json()["events"] == {"contact": first + 50}
    api.put(url, {"events": {}}, format="json")
    assert not TrialEvent.objects.filter(trial=trial).exists()


def test_a_frame_outside_the_capture_is_refused_with_the_valid_range(cohort):
    api = cohort["api"]["alice"]
    trial = cohort["sessions"][0].trials.first()
    first, last = frames_of(trial)
    url = f"/api/v1/trials/{trial.public_id}/events/"
    response = api.put(url, {"events": {"onset": first + 1, "release": last + 1}}, format="json")
    assert response.status_code == 422
    problem = response.json()["problems"][0]
    assert problem["field"] == "events.release"
    assert f"frames are {first} to {last}" in problem["message"]
    assert not TrialEvent.objects.filter(trial=trial).exists()  # nothing stored
    bad_name = api.put(url, {"events": {"On Set!": first}}, format="json")
    assert bad_name.status_code == 422 and "slug" in bad_name.json()["detail"]
    patch = api.patch(
        f"/api/v1/trials/{trial.public_id}/", {"event_frame": last + 100}, format="json"
    )
    assert patch.status_code == 422 and f"{first} to {last}" in patch.json()["detail"]


def test_the_event_frame_of_a_trial_is_its_event_named_event(cohort):
    api = cohort["api"]["alice"]
    trial = cohort["sessions"][0].trials.first()
    first, _ = frames_of(trial)
    api.patch(f"/api/v1/trials/{trial.public_id}/", {"event_frame": first + 3}, format="json")
    assert api.get(f"/api/v1/trials/{trial.public_id}/events/").json()["events"] == {
        "event": first + 3
    }
    api.put(
        f"/api/v1/trials/{trial.public_id}/events/", {"events": {"event": first + 4}}, format="json"
    )
    trial.refresh_from_db()
    assert trial.event_frame == first + 4


def test_only_contributors_of_the_owning_lab_set_events(cohort):
    trial = cohort["sessions"][2].trials.first()  # Lab B's, shared with Lab A
    url = f"/api/v1/trials/{trial.public_id}/events/"
    assert cohort["api"]["alice"].get(url).status_code == 200
    assert cohort["api"]["alice"].put(url, {"events": {}}, format="json").status_code == 403
    assert cohort["api"]["eve"].get(url).status_code == 404


def test_event_values_equal_the_stored_series_at_the_event_frames(cohort):
    api = cohort["api"]["alice"]
    for trial in cohort["sessions"][0].trials.all():
        first, last = frames_of(trial)
        api.put(
            f"/api/v1/trials/{trial.public_id}/events/",
            {"events": {"onset": first + 7, "offset": last}},
            format="json",
        )
    rows = api.get(
        "/api/v1/event-values/", {"angle": "mcp2_flexion,cmc1_flexion", "page_size": 1000}
    ).json()
    assert rows["count"] == 3 * 2 * 2  # trials x events x angles
    for row in rows["results"]:
        trial = cohort["sessions"][0].trials.get(public_id=row["trial_id"])
        result = trial.results.get()
        series = stored_series(result, row["angle"])
        index = row["event_frame"] - frames_of(trial)[0]
        want = series[index]
        assert (row["value"] is None and np.isnan(want)) or row["value"] == want
    only = api.get("/api/v1/event-values/", {"event": "onset", "angle": "mcp2_flexion"}).json()
    assert only["count"] == 3 and {r["event"] for r in only["results"]} == {"onset"}


def test_a_new_run_computes_the_values_at_the_events(cohort, sent):
    api = cohort["api"]["alice"]
    session = cohort["sessions"][1]
    trial = session.trials.first()
    first, _ = frames_of(trial)
    api.put(
        f"/api/v1/trials/{trial.public_id}/events/", {"events": {"onset": first}}, format="json"
    )
    run = runs.reprocess_session(user=cohort["alice"], session=session)
    process_run.apply(args=[run.pk])
    rows = api.get("/api/v1/event-values/", {"angle": "mcp2_flexion"}).json()["results"]
    assert [r["run_id"] for r in rows] == [str(run.public_id)]
