"""Errors are JSON a person can act on, never a traceback or a 500 for what was sent."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.django_db


def test_an_unknown_api_address_is_a_json_404_pointing_to_the_docs(api):
    response = api.get("/api/v1/sesions/")
    assert response.status_code == 404
    assert response.json()["detail"].endswith("The endpoints are listed at /api/docs/.")


def test_a_missing_trailing_slash_is_named(api):
    response = api.get("/api/v1/sessions")
    assert response.status_code == 404
    assert "end with a slash: /api/v1/sessions/" in response.json()["detail"]


def test_a_malformed_id_is_missing_like_any_other(api):
    for url in ("/api/v1/sessions/not-a-uuid/", "/api/v1/trials/1/angles/"):
        response = api.get(url)
        assert response.status_code == 404, url
        assert response.json() == {"detail": response.json()["detail"], "problems": []}


def test_a_body_that_is_not_json_is_a_400(api, processed):
    response = api.post(
        f"/api/v1/sessions/{processed.public_id}/reprocess/",
        data="{not json",
        content_type="application/json",
    )
    assert response.status_code == 400
    assert "JSON" in response.json()["detail"]


def test_an_unsupported_body_type_is_a_415(api, processed):
    response = api.patch(
        f"/api/v1/sessions/{processed.public_id}/", data="x", content_type="text/plain"
    )
    assert response.status_code == 415


def test_a_method_an_endpoint_lacks_is_a_405(api, processed):
    response = api.put(f"/api/v1/sessions/{processed.public_id}/", {}, format="json")
    assert response.status_code == 405
    assert response.json()["detail"]


def test_an_unexpected_error_is_a_plain_json_500_without_traceback(api, monkeypatch, caplog):
    from ujiweb.api.views import labs

    def broken(user):
        raise RuntimeError("database on fire")

    monkeypatch.setattr(labs.selectors, "labs_allowing", broken)
    response = api.get("/api/v1/labs/")
    assert response.status_code == 500
    assert "went wrong on our side" in response.json()["detail"]
    assert "database on fire" not in response.content.decode()
    assert "database on fire" in caplog.text  # logged for the administrators


@pytest.mark.parametrize(
    "fields",
    [
        {"trials": "not json"},
        {"trials": '{"label": "x"}'},
        {"trials": '[{"grasp_type": "nine"}]'},
        {"max_gap": "-1"},
        {"hand_length_mm": "inf"},
        {"date": "2026-13-01"},
        {"tasks": "not a file"},
        {"trials": "[" * 100_000 + "]" * 100_000},
        {"trials": '[{"label": "\\ud800"}]'},
    ],
)
def test_malformed_upload_fields_are_400_naming_the_field(api, lab, sim_files, fields):
    ref1, ref2, task = sim_files.uploads()
    body = {
        "lab": str(lab.public_id),
        "subject_code": "E01",
        "date": "2026-05-04",
        "ref1": ref1,
        "ref2": ref2,
        "tasks": [task],
    }
    body.update(fields)
    response = api.post("/api/v1/sessions/", body, format="multipart")
    assert response.status_code == 400, response.content
    assert response.json()["problems"][0]["field"].split(".")[0] in fields


@pytest.mark.parametrize(
    "query",
    [
        "sessions/?subject_code=%00",
        "sessions/?protocol=a%00b",
        "subjects/?code=%00",
        "trials/?label=%00",
        "summaries/aggregate/?group_by=trial_id%00&statistic=mean",
        "curves/?protocol=%00",
        "summaries/?subject_code=a%00",
    ],
)
def test_a_nul_byte_in_a_filter_is_a_400_naming_the_filter(api, query):
    response = api.get(f"/api/v1/{query}")
    assert response.status_code == 400, response.content
    name = query.split("?")[1].split("=")[0]
    assert response.json()["problems"][0]["field"] == name


def test_deeply_nested_json_in_a_body_is_a_400(api, processed):
    response = api.patch(
        f"/api/v1/sessions/{processed.public_id}/",
        data="[" * 100_000 + "]" * 100_000,
        content_type="application/json",
    )
    assert response.status_code == 400, response.content
    assert "nested" in response.json()["detail"]


@pytest.mark.parametrize(
    ("endpoint", "body", "field"),
    [
        ("", '{"notes": "\\ud800"}', "notes"),
        ("reprocess/", '{"side": "\\udfff"}', "side"),
    ],
)
def test_a_lone_surrogate_in_a_field_is_a_json_400_naming_it(api, processed, endpoint, body, field):
    method = api.patch if not endpoint else api.post
    response = method(
        f"/api/v1/sessions/{processed.public_id}/{endpoint}",
        data=body,
        content_type="application/json",
    )
    assert response.status_code == 400, response.content
    assert response.json()["problems"][0]["field"] == field


def test_a_task_file_name_longer_than_a_label_gives_a_label_cut_to_its_length(api, lab, sim_files):
    ref1, ref2, task = sim_files.uploads(task_name="t" * 240 + ".csv")
    body = {
        "lab": str(lab.public_id),
        "subject_code": "E01",
        "date": "2026-05-04",
        "ref1": ref1,
        "ref2": ref2,
        "tasks": [task],
    }
    response = api.post("/api/v1/sessions/", body, format="multipart")
    assert response.status_code == 201, response.content
    trial = api.get(f"/api/v1/trials/?session={response.json()['id']}").json()["results"][0]
    assert trial["label"] == "t" * 200


@pytest.mark.parametrize(
    "url",
    ["/api/v1/files/%0A/", "/api/v1/files/%0A", "/api/v1/%0A", "/api/%0Ax/", "/api/v1/labs/a%0Ab/"],
)
def test_an_api_address_holding_a_newline_is_the_apis_json_404(api, url):
    response = api.get(url)
    assert response.status_code == 404
    assert response["Content-Type"] == "application/json"
    assert response.json()["detail"]
