"""Writes on personal API tokens: create (the token is returned once), revoke, authenticate."""

from __future__ import annotations

import datetime as dt
import hashlib
import secrets

from django.core.exceptions import ValidationError
from django.db import transaction
from django.http import Http404
from django.utils import timezone

from ujiweb.api.models import ApiToken

PREFIX = "uji_"
#: How stale ``last_used_at`` may get before a request writes it again (one write a minute,
#: not one per request).
LAST_USED_RESOLUTION = dt.timedelta(minutes=1)


class TokenNameError(ValueError):
    """A token needs a name of 1 to 100 characters."""


def digest_of(key: str) -> str:
    return hashlib.sha256(key.encode("utf-8", "surrogatepass")).hexdigest()


def create_token(*, user, name: str) -> tuple[ApiToken, str]:
    """A new token of ``user``; returns ``(token, key)``. Only the key's SHA-256 is stored,
    so ``key`` must be shown to the user now: it cannot be read back later."""
    name = name.strip()
    if not name or len(name) > 100:
        raise TokenNameError(
            "Name the token (up to 100 characters), e.g. after the computer it is for."
        )
    key = PREFIX + secrets.token_urlsafe(32)
    with transaction.atomic():
        token = ApiToken.objects.create(
            user=user, name=name, prefix=key[: len(PREFIX) + 8], digest=digest_of(key)
        )
    return token, key


def revoke_token(*, user, public_id) -> ApiToken:
    """Revoke one of ``user``'s tokens (another user's token is a 404). Idempotent."""
    try:
        token = ApiToken.objects.get(user=user, public_id=public_id)
    except (ApiToken.DoesNotExist, ValidationError, ValueError, TypeError):
        raise Http404("No token matches the given query.") from None
    if token.revoked_at is None:
        ApiToken.objects.filter(pk=token.pk, revoked_at__isnull=True).update(
            revoked_at=timezone.now()
        )
        token.refresh_from_db()
    return token


def authenticate(key: str) -> tuple[object, ApiToken] | None:
    """``(user, token)`` for a valid, unrevoked token of an active user, else None."""
    if not key.startswith(PREFIX) or len(key) > 200:
        return None
    token = (
        ApiToken.objects.select_related("user")
        .filter(digest=digest_of(key), revoked_at__isnull=True, user__is_active=True)
        .first()
    )
    if token is None:
        return None
    now = timezone.now()
    if token.last_used_at is None or now - token.last_used_at > LAST_USED_RESOLUTION:
        ApiToken.objects.filter(pk=token.pk).update(last_used_at=now)
    return token.user, token
