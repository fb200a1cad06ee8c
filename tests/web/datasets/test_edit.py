"""Editing what a dataset cites: its managers change it on a page or with PATCH; the dataset
and later versions show the edit, a frozen version keeps what it was frozen with, and the
lab's activity log records what changed."""

from __future__ import annotations

import json

import pytest
from django.test import Client, TestCase
from django.urls import reverse

from tests.web.datasets.conftest import AUTHORS, build, read
from ujiweb.audit.models import AuditAction, AuditEvent
from ujiweb.datasets import services
from ujiweb.datasets.models import Dataset

pytestmark = pytest.mark.django_db

EDIT = {
    "title": "Grasps of three subjects, corrected",
    "description": "Cylinder and pinch grasps of the right hand.",
    "authors": [{"name": "Bo Li", "affiliation": "Lab B"}, AUTHORS[0]],
    "licence": "CC0-1.0",
    "how_to_cite": "Li B, Pérez A (2026). Grasps of three subjects.",
    "funding": "Grant PID-2",
    "ethics": "Approved again (CD/2/2026).",
    "keywords": ["hand", "grasp", "kinematics"],
    "doi": "10.5281/zenodo.7654321",
}
CITATION_FILES = ("datacite.json", "CITATION.cff", "README.txt", "bids.zip", "manifest.tsv")


def test_an_edit_shows_on_the_dataset_and_later_versions_never_on_a_frozen_one(frozen, client):
    api, dataset = frozen["api"]["alice"], frozen["dataset"]
    v1 = build(frozen["version"])
    before = {path: read(v1, path) for path in CITATION_FILES}
    url = f"/api/v1/datasets/{dataset.public_id}/"

    response = api.patch(url, EDIT, format="json")

    assert response.status_code == 200, response.content
    assert {k: response.json()[k] for k in EDIT} == {**EDIT, "authors": [
        {"name": "Bo Li", "affiliation": "Lab B", "orcid": ""}, AUTHORS[0]]}  # fmt: skip
    # Version 1: the same files when built again, the same page and API body.
    v1 = build(v1)
    assert {path: read(v1, path) for path in CITATION_FILES} == before
    assert json.loads(before["datacite.json"])["titles"] == [{"title": "Grasps of three subjects"}]
    client.force_login(frozen["alice"])
    page = client.get(reverse("web:dataset-version", args=[dataset.public_id, 1])).content.decode()
    assert "10.5281/zenodo.1234567" in page and EDIT["doi"] not in page
    assert "CC-BY-4.0" in page and EDIT["how_to_cite"] not in page
    body = api.get(f"{url}versions/1/").json()
    assert (body["title"], body["doi"], body["licence"]) == (
        "Grasps of three subjects",
        "10.5281/zenodo.1234567",
        "CC-BY-4.0",
    )
    # The dataset's page and version 2 show the edit.
    page = client.get(reverse("web:dataset", args=[dataset.public_id])).content.decode()
    assert EDIT["title"] in page and EDIT["doi"] in page and "Grant PID-2" in page
    with TestCase.captureOnCommitCallbacks(execute=False):
        v2 = services.freeze(user=frozen["alice"], dataset=dataset)
    v2 = build(v2)
    datacite = json.loads(read(v2, "datacite.json"))
    assert datacite["titles"] == [{"title": EDIT["title"]}] and datacite["doi"] == EDIT["doi"]
    assert datacite["rightsList"][0]["rightsIdentifier"] == "CC0-1.0"
    assert [c["name"] for c in datacite["creators"]] == ["Bo Li", "Ana Pérez"]
    assert EDIT["how_to_cite"].encode() in read(v2, "README.txt")
    assert api.get(f"{url}versions/2/").json()["citation"] == EDIT["how_to_cite"]
    # The lab's activity log: who changed which fields, and what they were.
    event = AuditEvent.objects.get(action=AuditAction.DATASET_EDITED)
    assert (event.actor, event.lab, event.via) == (frozen["alice"], frozen["lab_a"], "api")
    assert event.details["changed"] == list(EDIT)
    assert event.details["before"]["doi"] == "10.5281/zenodo.1234567"


def test_a_patch_changes_only_the_fields_it_names(frozen):
    api, dataset = frozen["api"]["alice"], frozen["dataset"]
    url = f"/api/v1/datasets/{dataset.public_id}/"
    assert api.patch(url, {"keywords": ["grip"]}, format="json").status_code == 200
    dataset.refresh_from_db()
    assert dataset.keywords == ["grip"] and dataset.title == "Grasps of three subjects"
    assert AuditEvent.objects.get(action=AuditAction.DATASET_EDITED).details["changed"] == [
        "keywords"
    ]
    assert api.patch(url, {"keywords": ["grip"]}, format="json").status_code == 200
    assert AuditEvent.objects.filter(action=AuditAction.DATASET_EDITED).count() == 1  # no change


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"doi": "zenodo 1234"}, "doi", "expected a DOI"),
        ({"authors": [{"name": "A", "orcid": "0000-0002-1825-0096"}]}, "authors.0.orcid", "check"),
        ({"title": " "}, "title", "may not be blank"),
        ({"query": "sex=male"}, "query", "cannot be changed"),
        ({"lab": "2f8a0a6e-7a51-4f7e-9d1c-1b1b1b1b1b1b"}, "lab", "cannot be changed"),
    ],
)
def test_a_bad_edit_is_refused_naming_the_field_and_changes_nothing(frozen, change, field, words):
    api, dataset = frozen["api"]["alice"], frozen["dataset"]
    response = api.patch(f"/api/v1/datasets/{dataset.public_id}/", change, format="json")
    assert response.status_code in (400, 422), response.content
    problems = response.json()["problems"]
    assert any(p["field"] == field and words in p["message"] for p in problems), problems
    assert Dataset.objects.get(pk=dataset.pk).cited == dataset.cited
    assert not AuditEvent.objects.filter(action=AuditAction.DATASET_EDITED).exists()


def test_the_edit_page_shows_the_fields_and_saves_them(frozen):
    client = Client()
    client.force_login(frozen["alice"])
    dataset = frozen["dataset"]
    url = reverse("web:dataset-edit", args=[dataset.public_id])
    page = client.get(url).content.decode()
    assert "Ana Pérez; Lab A; 0000-0002-1825-0097" in page and "Bo Li; Lab B" in page
    assert 'value="hand, grasp"' in page
    form = {
        "title": "New title",
        "description": "New description",
        "authors": "Ana Pérez; Lab A; 0000-0002-1825-0097\nBo Li; ; ",
        "licence": "CC-BY-SA-4.0",
        "keywords": "hand",
        "doi": "doi:10.5281/zenodo.9",
    }
    refused = client.post(url, {**form, "doi": "not a doi"})
    assert refused.status_code == 400
    assert "expected a DOI such as 10.5281/zenodo.1234567" in refused.content.decode()

    saved = client.post(url, form)

    assert saved.status_code == 302 and saved["Location"] == reverse(
        "web:dataset", args=[dataset.public_id]
    )
    dataset.refresh_from_db()
    assert (dataset.title, dataset.licence, dataset.doi) == (
        "New title",
        "CC-BY-SA-4.0",
        "10.5281/zenodo.9",
    )
    assert dataset.authors[1] == {"name": "Bo Li", "affiliation": "", "orcid": ""}
    assert (dataset.funding, dataset.keywords) == ("", ["hand"])
    assert AuditEvent.objects.get(action=AuditAction.DATASET_EDITED).via == "web"


def test_the_schema_documents_the_edit(db):
    schema = Client().get("/api/schema/", HTTP_ACCEPT="application/vnd.oai.openapi+json").json()
    patch = schema["paths"]["/api/v1/datasets/{id}/"]["patch"]
    body = patch["requestBody"]["content"]["application/json"]["schema"]["$ref"].split("/")[-1]
    fields = schema["components"]["schemas"][body]["properties"]
    assert set(fields) == set(EDIT) and not schema["components"]["schemas"][body].get("required")
    assert {"403", "404", "422"} <= set(patch["responses"])
