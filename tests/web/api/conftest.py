"""Fixtures of the API tests: a token-authenticated client and a processed session."""

from __future__ import annotations

import pytest
from rest_framework.test import APIClient

from ujiweb.api import services as tokens
from ujiweb.processing.models import RunStatus
from ujiweb.processing.tasks import process_run


def client_for(user) -> APIClient:
    """An API client sending a fresh personal token of ``user``."""
    _, key = tokens.create_token(user=user, name="tests")
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION=f"Token {key}")
    return client


@pytest.fixture
def api(user) -> APIClient:
    """The API as ``user`` (alice, contributor of Hand Lab)."""
    return client_for(user)


@pytest.fixture
def processed(user, lab, submit, sent):
    """A session of ``lab`` uploaded by ``user`` and processed."""
    session = submit(user, lab, protocol="SHAP")
    process_run.apply(args=[sent[-1]])
    assert session.runs.get().status == RunStatus.SUCCEEDED
    return session
