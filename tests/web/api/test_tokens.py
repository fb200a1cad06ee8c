"""Personal tokens: only a hash is kept, a revoked token stops working, the login works too."""

from __future__ import annotations

import hashlib

import pytest
from rest_framework.test import APIClient

from ujiweb.api import services as tokens
from ujiweb.api.models import ApiToken

pytestmark = pytest.mark.django_db


def with_token(key: str) -> APIClient:
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION=f"Token {key}")
    return client


def test_a_token_is_stored_as_its_sha256_only(user):
    token, key = tokens.create_token(user=user, name="lab PC")
    assert key.startswith("uji_") and len(key) > 40
    row = ApiToken.objects.get(pk=token.pk)
    assert row.digest == hashlib.sha256(key.encode()).hexdigest()
    assert key not in {str(v) for v in row.__dict__.values()}
    assert key.startswith(row.prefix)


def test_a_token_authenticates_and_records_its_use(user):
    token, key = tokens.create_token(user=user, name="lab PC")
    response = with_token(key).get("/api/v1/me/")
    assert response.status_code == 200
    assert response.json()["username"] == "alice"
    token.refresh_from_db()
    assert token.last_used_at is not None
    bearer = APIClient().get("/api/v1/me/", HTTP_AUTHORIZATION=f"Bearer {key}")
    assert bearer.status_code == 200


def test_a_user_holds_several_named_tokens_and_revokes_one(user):
    first, first_key = tokens.create_token(user=user, name="laptop")
    _, second_key = tokens.create_token(user=user, name="cluster")
    tokens.revoke_token(user=user, public_id=first.public_id)
    response = with_token(first_key).get("/api/v1/me/")
    assert response.status_code == 401
    assert "revoked" in response.json()["detail"]
    assert with_token(second_key).get("/api/v1/me/").status_code == 200


def test_nobody_revokes_another_users_token(user, make_user):
    from django.http import Http404

    token, key = tokens.create_token(user=user, name="laptop")
    with pytest.raises(Http404):
        tokens.revoke_token(user=make_user("eve"), public_id=token.public_id)
    assert with_token(key).get("/api/v1/me/").status_code == 200


def test_a_token_of_a_deactivated_user_stops_working(user):
    _, key = tokens.create_token(user=user, name="laptop")
    user.is_active = False
    user.save()
    assert with_token(key).get("/api/v1/me/").status_code == 401


@pytest.mark.parametrize("header", ["Token", "Token a b", "Token nonsense", "Bearer uji_x"])
def test_a_malformed_or_unknown_token_is_a_401_saying_what_to_do(header):
    response = APIClient().get("/api/v1/me/", HTTP_AUTHORIZATION=header)
    assert response.status_code == 401
    assert response["WWW-Authenticate"].startswith("Token")
    assert response.json()["detail"]


def test_without_credentials_the_api_asks_for_them(db):
    response = APIClient().get("/api/v1/sessions/")
    assert response.status_code == 401
    assert response.json()["detail"]


def test_the_browser_login_works_for_the_api_with_its_csrf_check(user):
    client = APIClient(enforce_csrf_checks=True)
    client.force_login(user)
    assert client.get("/api/v1/me/").status_code == 200
    response = client.post("/api/v1/labs/", {"name": "Sneaky Lab"}, format="json")
    assert response.status_code == 403
    assert "CSRF" in response.json()["detail"]


def test_a_wrong_token_is_refused_even_with_a_login_cookie(user):
    client = APIClient()
    client.force_login(user)
    response = client.get("/api/v1/me/", HTTP_AUTHORIZATION="Token uji_wrong")
    assert response.status_code == 401
