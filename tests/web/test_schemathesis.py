"""Schemathesis against our own OpenAPI schema: no server error, every response as documented.

The schema is read from the application itself (``/api/schema/``, through WSGI); every
operation gets generated requests, valid and invalid, sent with a manager's token. Half of
the requests name real objects (a processed session of the manager's lab and its subject,
trial, run, file), so the operations are exercised past "404, no such object" as well.

A quarter of the requests carry a hostile value (a NUL, a newline) in the
path, a query parameter or a JSON field.

Checks: no 5xx, and each response's status code, content type, headers and body match the
schema. Not checked: that every schema-valid request is accepted (``positive_data_acceptance``)
and every invalid one refused (``negative_data_rejection``): the services refuse valid-looking
input the schema cannot describe (random bytes as a capture file, a hand 2 km long) with a
422, which is the right answer.
"""

from __future__ import annotations

import itertools

import pytest
import schemathesis
from django.core import signals
from django.core.wsgi import get_wsgi_application
from django.db import close_old_connections
from hypothesis import HealthCheck, settings
from schemathesis import checks

from ujiweb.api import services as tokens
from ujiweb.labs import services as labs
from ujiweb.labs.models import Role
from ujiweb.processing.tasks import process_run

pytestmark = [pytest.mark.integration, pytest.mark.django_db]

schema = schemathesis.openapi.from_wsgi("/api/schema/", get_wsgi_application())

CHECKS = [
    checks.not_a_server_error,
    checks.status_code_conformance,
    checks.content_type_conformance,
    checks.response_headers_conformance,
    checks.response_schema_conformance,
]
EXAMPLES = 30

_alternate = itertools.count()
_hostile = itertools.count()
#: Values that once ended in a 500 or an HTML answer: a NUL (PostgreSQL refuses it) and a
#: newline (missed by a URL pattern's "."). A lone surrogate cannot be sent through this
#: transport (it encodes bodies as UTF-8); tests/web/api/test_errors.py sends one as JSON.
HOSTILE_TEXT = ("\x00", "a\x00b", "\n")


@pytest.fixture
def in_test_transaction():
    """Serve the WSGI requests inside the test's transaction, as Django's test client does:
    the handler would otherwise close the database connection at the end of each request."""
    signals.request_started.disconnect(close_old_connections)
    signals.request_finished.disconnect(close_old_connections)
    yield
    signals.request_started.connect(close_old_connections)
    signals.request_finished.connect(close_old_connections)


@pytest.fixture
def world(user, lab, submit, sent, in_test_transaction):
    """A processed session of a lab ``user`` manages, and a token of the user."""
    labs.add_member(lab=lab, user=user, role=Role.MANAGER)
    session = submit(user, lab, protocol="SHAP")
    process_run.apply(args=[sent[-1]])
    trial = session.trials.get()
    run = session.runs.get()
    _, key = tokens.create_token(user=user, name="schemathesis")
    return {
        # The in-process transport hands back the bytes as sent: ask for them uncompressed
        # (the gzip answers are tested in tests/web/api/test_results.py).
        "headers": {"Authorization": f"Token {key}", "Accept-Encoding": "identity"},
        "ids": {
            "labs": lab.public_id,
            "subjects": session.subject.public_id,
            "sessions": session.public_id,
            "trials": trial.public_id,
            "runs": run.public_id,
            "files": session.ref1.public_id,
        },
        "fields": {"lab": lab.public_id, "session": session.public_id},
    }


def _with_real_ids(case, world) -> None:
    """Every other request names the world's objects instead of random ids."""
    if next(_alternate) % 2:
        return
    resource = case.path.split("/")[3] if case.path.startswith("/api/v1/") else ""
    if case.path_parameters and "id" in case.path_parameters and resource in world["ids"]:
        case.path_parameters["id"] = str(world["ids"][resource])
    if isinstance(case.body, dict):
        for name, value in world["fields"].items():
            if name in case.body:
                case.body[name] = str(value)


def _with_hostile_values(case) -> None:
    """Every fourth request carries a hostile value in its path id, a query parameter or a
    text field of its JSON body (one place each, so the others still reach the checks)."""
    n = next(_hostile)
    if n % 4:
        return
    text = HOSTILE_TEXT[(n // 4) % len(HOSTILE_TEXT)]
    if case.path_parameters and "id" in case.path_parameters:
        case.path_parameters["id"] = text
    elif case.query:
        name = sorted(case.query)[0]
        case.query[name] = text
    elif isinstance(case.body, dict):
        strings = sorted(k for k, v in case.body.items() if isinstance(v, str))
        if strings:
            case.body[strings[0]] = "\x00"


@schema.parametrize()
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    # One world per operation, shared by its examples on purpose: a DELETE example removes
    # the session and the later ones then meet 404s, which must match the schema too.
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.filter_too_much,
        HealthCheck.function_scoped_fixture,
    ],
)
def test_the_api_answers_every_generated_request_as_its_schema_says(case, world):
    _with_real_ids(case, world)
    _with_hostile_values(case)
    case.call_and_validate(headers=world["headers"], checks=CHECKS)
