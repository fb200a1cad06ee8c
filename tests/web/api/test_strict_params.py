"""Strict requests: every API endpoint refuses a query parameter it does not document, and
a list refuses a page larger than its maximum, instead of answering another question."""

from __future__ import annotations

import pytest
from drf_spectacular.generators import SchemaGenerator

pytestmark = pytest.mark.django_db


def _operations():
    schema = SchemaGenerator().get_schema(request=None, public=True)
    for path, methods in schema["paths"].items():
        get = methods.get("get")
        if get is None or not path.startswith("/api/v1/"):
            continue
        query = {p["name"] for p in get.get("parameters", []) if p["in"] == "query"}
        yield path, query


OPERATIONS = dict(_operations())
LISTS = sorted(p for p in OPERATIONS if "{" not in p)


def _fill(path: str, world) -> str:
    for key, value in world.items():
        path = path.replace("{" + key + "}", str(value))
    return path


@pytest.fixture
def world(processed):
    trial = processed.trials.get()
    return {"id": trial.public_id}


def test_the_schema_lists_the_new_cohort_endpoints():
    for path in ("/api/v1/angles/", "/api/v1/consortia/", "/api/v1/me/"):
        assert path in LISTS


@pytest.mark.parametrize("path", LISTS)
def test_a_list_refuses_an_unknown_query_parameter_naming_it_and_the_accepted_ones(api, path):
    response = api.get(path, {"sex_typo": "female"})
    assert response.status_code == 400, response.content
    body = response.json()
    assert body["problems"][0]["field"] == "sex_typo"
    message = body["problems"][0]["message"]
    assert "unknown query parameter 'sex_typo'" in message
    for name in OPERATIONS[path]:
        assert name in message, (path, name)


@pytest.mark.parametrize("path", [p for p in LISTS if "page_size" in OPERATIONS[p]])
def test_a_page_larger_than_the_maximum_is_refused_not_cut(api, path):
    response = api.get(path, {"page_size": 1001})
    assert response.status_code == 400, response.content
    assert response.json()["problems"][0]["field"] == "page_size"
    assert "from 1 to 1000" in response.json()["detail"]
    assert api.get(path, {"page_size": 1000}).status_code == 200


def test_the_trials_list_no_longer_ignores_a_filter_it_does_not_have(api, processed):
    response = api.get("/api/v1/trials/", {"sex": "female"})
    assert response.status_code == 400
    assert "unknown query parameter 'sex'" in response.json()["detail"]


def test_endpoints_of_one_object_are_strict_too(api, world):
    for path in [p for p in OPERATIONS if p.startswith("/api/v1/trials/{id}/")]:
        url = _fill(path, world)
        assert api.get(url, {"bogus": "1"}).status_code == 400, url
    angles = _fill("/api/v1/trials/{id}/angles/", world)
    assert api.get(angles, {"angles": "mcp2_flexion", "format": "csv"}).status_code == 200


@pytest.mark.parametrize("path", ["/api/v1/sessions/", "/api/v1/summaries/"])
def test_a_nul_character_in_a_parameter_is_a_400(api, path):
    response = api.get(path, {"protocol": "SH\x00AP"})
    assert response.status_code == 400
    assert response.json()["problems"][0]["field"] == "protocol"
