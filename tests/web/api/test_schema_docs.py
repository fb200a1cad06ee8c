"""The OpenAPI schema and its interactive docs, served from our own static files."""

from __future__ import annotations

import pytest
from django.test import Client

pytestmark = pytest.mark.django_db


def test_the_schema_is_openapi_3_with_the_token_scheme_and_every_resource(db):
    schema = Client().get("/api/schema/", HTTP_ACCEPT="application/vnd.oai.openapi+json").json()
    assert schema["openapi"].startswith("3.")
    assert schema["components"]["securitySchemes"]["tokenAuth"]["in"] == "header"
    paths = set(schema["paths"])
    for path in (
        "/api/v1/sessions/",
        "/api/v1/sessions/{id}/visibility/",
        "/api/v1/trials/{id}/angles/",
        "/api/v1/runs/{id}/bundle/",
        "/api/v1/files/{id}/",
    ):
        assert path in paths
    upload = schema["paths"]["/api/v1/sessions/"]["post"]["requestBody"]["content"]
    assert list(upload) == ["multipart/form-data"]
    errors = schema["paths"]["/api/v1/sessions/"]["post"]["responses"]
    assert {"400", "401", "403", "404", "409", "422"} <= set(errors)


@pytest.mark.parametrize("page", ["/api/docs/", "/api/redoc/"])
def test_the_docs_load_their_scripts_from_our_static_files_not_a_cdn(page):
    client = Client()
    html = client.get(page).content.decode()
    assert "/static/drf_spectacular_sidecar/" in html
    assert "cdn." not in html and "unpkg" not in html and "jsdelivr" not in html
    script = html.split('src="/static/drf_spectacular_sidecar/', 1)[1].split('"', 1)[0]
    response = client.get("/static/drf_spectacular_sidecar/" + script)
    assert response.status_code == 200
