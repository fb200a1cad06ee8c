"""Labs, subjects and trials through the API: list, detail, create, update within one's rights."""

from __future__ import annotations

import pytest

from ujiweb.labs import services as labs
from ujiweb.labs.models import Lab, Role
from ujiweb.processing.models import RunStatus
from ujiweb.studies.models import Subject

from .conftest import client_for

pytestmark = pytest.mark.django_db


def test_the_lab_list_holds_the_users_labs_with_their_role(api, lab, stranger):
    data = api.get("/api/v1/labs/").json()
    assert [row["name"] for row in data["results"]] == ["Hand Lab"]
    assert data["results"][0]["permissions"]["role"] == "contributor"
    theirs = Lab.objects.get(name="Other Lab")
    assert api.get(f"/api/v1/labs/{theirs.public_id}/").status_code == 404


def test_labs_are_created_by_administrators_and_renamed_by_managers(user, make_user):
    response = client_for(user).post("/api/v1/labs/", {"name": "My Lab"}, format="json")
    assert response.status_code == 403
    assert "administrators" in response.json()["detail"]

    admin = make_user("root")
    admin.is_staff = True
    admin.save()
    api = client_for(admin)
    response = api.post("/api/v1/labs/", {"name": "New Lab"}, format="json")
    assert response.status_code == 201
    assert response.json()["permissions"]["role"] == "manager"
    again = api.post("/api/v1/labs/", {"name": "new lab"}, format="json")
    assert again.status_code == 400 and "exists" in again.json()["detail"]
    url = f"/api/v1/labs/{response.json()['id']}/"
    assert api.patch(url, {"name": "Newer Lab"}, format="json").json()["name"] == "Newer Lab"
    labs.add_member(lab=Lab.objects.get(name="Newer Lab"), user=user, role=Role.CONTRIBUTOR)
    assert client_for(user).patch(url, {"name": "Mine"}, format="json").status_code == 403


def test_a_contributor_creates_and_edits_a_subject_with_the_services_checks(api, lab):
    response = api.post(
        "/api/v1/subjects/",
        {"lab": str(lab.public_id), "code": "P07", "hand_length_mm": 190, "sex": "male"},
        format="json",
    )
    assert response.status_code == 201, response.json()
    data = response.json()
    assert data["code"] == "P07" and data["n_sessions"] == 0
    url = f"/api/v1/subjects/{data['id']}/"
    response = api.patch(url, {"hand_breadth_mm": 85.5}, format="json")
    assert response.json()["hand_breadth_mm"] == 85.5
    response = api.patch(url, {"hand_length_mm": 2000}, format="json")
    assert response.status_code == 422
    assert "millimetres" in response.json()["detail"]
    taken = api.post("/api/v1/subjects/", {"lab": str(lab.public_id), "code": "P07"}, format="json")
    assert taken.status_code == 422 and "already exists" in taken.json()["detail"]
    listed = api.get("/api/v1/subjects/", {"code": "P07"}).json()
    assert [row["id"] for row in listed["results"]] == [data["id"]]


def test_only_a_manager_deletes_a_subject(api, user, lab, processed):
    url = f"/api/v1/subjects/{processed.subject.public_id}/"
    assert api.delete(url).status_code == 403
    labs.add_member(lab=lab, user=user, role=Role.MANAGER)
    response = api.delete(url)
    assert response.status_code == 200
    assert response.json()["sessions"] == 1
    assert not Subject.objects.exists()


def test_a_task_is_added_to_a_session_and_the_session_queued(
    api, processed, sim_files, sent, django_capture_on_commit_callbacks
):
    _, _, task = sim_files.uploads(task_name="again.csv")
    with django_capture_on_commit_callbacks(execute=True):
        response = api.post(
            "/api/v1/trials/",
            {"session": str(processed.public_id), "file": task, "label": "Again", "repetition": 2},
            format="multipart",
        )
    assert response.status_code == 201, response.json()
    assert response.json()["position"] == 1 and response.json()["result"] is None
    assert processed.runs.filter(status=RunStatus.QUEUED).count() == 1
    busy = api.post(
        "/api/v1/trials/",
        {"session": str(processed.public_id), "file": sim_files.uploads()[2]},
        format="multipart",
    )
    assert busy.status_code == 409


def test_a_trials_labels_and_event_frame_are_edited(api, processed):
    trial = processed.trials.get()
    frame = trial.results.get().first_frame + 5
    url = f"/api/v1/trials/{trial.public_id}/"
    response = api.patch(url, {"object_name": "mug", "event_frame": frame}, format="json")
    assert response.status_code == 200, response.json()
    assert response.json()["object_name"] == "mug"
    summary = api.get(url + "summary/").json()["angles"][0]
    assert summary["event_frame"] == frame
    response = api.patch(url, {"grasp_type": 99}, format="json")
    assert response.status_code == 422
    assert "Feix" in response.json()["problems"][0]["message"]


def test_a_viewer_reads_but_does_not_edit(make_user, lab, processed):
    viewer = make_user("vera")
    labs.add_member(lab=lab, user=viewer, role=Role.VIEWER)
    api = client_for(viewer)
    trial = processed.trials.get()
    assert api.get(f"/api/v1/trials/{trial.public_id}/").status_code == 200
    response = api.patch(f"/api/v1/trials/{trial.public_id}/", {"label": "x"}, format="json")
    assert response.status_code == 403
    subject = processed.subject
    response = api.patch(f"/api/v1/subjects/{subject.public_id}/", {"notes": "x"}, format="json")
    assert response.status_code == 403
