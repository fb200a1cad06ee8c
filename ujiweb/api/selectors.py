"""Reads on personal API tokens: a user sees their own tokens and nobody else's."""

from __future__ import annotations

from django.db import models

from ujiweb.api.models import ApiToken


def tokens_of(user) -> models.QuerySet[ApiToken]:
    """The user's tokens, active first, newest first."""
    if user is None or not user.is_authenticated:
        return ApiToken.objects.none()
    return ApiToken.objects.filter(user=user).order_by(
        models.F("revoked_at").desc(nulls_first=True), "-created_at"
    )
