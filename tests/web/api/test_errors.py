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
