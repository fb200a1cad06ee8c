"""Every API error as JSON a person can act on: ``{"detail": ..., "problems": [...]}``.

``detail`` is one sentence; ``problems`` lists each thing to fix, as
``{"field": ..., "file": ..., "message": ...}`` (``field`` names the request field, e.g.
``ref1``, ``trials.0`` for the first task file, ``date``; ``file`` the uploaded file's name
when the problem is in a file). A request the API cannot serve because of what was sent is
never a 500: bad parameters are 400, refused uploads and settings 422, a busy session 409.
While the database cannot be reached the answer is 503 with ``Retry-After`` (nothing was
stored; the same request succeeds later). An unexpected error is logged with its traceback
and answered with a plain 500 message.
"""

from __future__ import annotations

import logging

from django.conf import settings
from django.core.exceptions import (
    PermissionDenied,
    RequestDataTooBig,
    SuspiciousOperation,
    TooManyFieldsSent,
    TooManyFilesSent,
)
from django.http import Http404, JsonResponse
from django.urls import Resolver404, resolve
from django.views.decorators.csrf import csrf_exempt
from rest_framework import exceptions, status
from rest_framework.renderers import JSONRenderer
from rest_framework.response import Response
from rest_framework.views import set_rollback

from ujiweb import unavailable
from ujiweb.problems import Refused
from ujiweb.processing.services import RunInProgress

log = logging.getLogger(__name__)

SERVER_ERROR = (
    "Something went wrong on our side; the error was logged for the administrators. Try "
    "again later, and tell them if it keeps happening."
)

#: Added to the detail of an upload refused by the quality checks only.
OVERRIDE_HINT = (
    " To store the session anyway, send the same request again with override_reason saying "
    "why; the reason is kept with the session and in the lab's activity log."
)


def body(detail: str, problems: list[dict] | None = None) -> dict:
    return {"detail": detail, "problems": problems or []}


def problem(field: str, message: str, file: str = "") -> dict:
    return {"field": field, "file": file, "message": message}


def exception_handler(exc, context):
    """REST framework's EXCEPTION_HANDLER: map each exception to its status and body."""
    request = context.get("request")
    if request is not None:
        # Errors are JSON whatever was asked for (CSV, a file): the renderer of the
        # endpoint would otherwise render the error body.
        request.accepted_renderer = JSONRenderer()
        request.accepted_media_type = "application/json"
    headers: dict[str, str] = {}
    if isinstance(exc, Refused):
        problems = [
            problem(p.field, p.message, p.file_name) | {"overridable": p.overridable}
            for p in exc.problems
        ]
        n = len(problems)
        detail = (
            problems[0]["message"]
            if n == 1
            else f"{n} problems were found; nothing was changed. Each is listed in problems."
        )
        if exc.overridable:
            detail += OVERRIDE_HINT
        code, data = status.HTTP_422_UNPROCESSABLE_ENTITY, body(detail, problems)
    elif isinstance(exc, RunInProgress):
        code, data = status.HTTP_409_CONFLICT, body(str(exc))
    elif isinstance(exc, RequestDataTooBig):
        code, data = (
            status.HTTP_413_REQUEST_ENTITY_TOO_LARGE,
            body(
                "The request's fields are too large; send the captures as files (multipart), "
                "not as text fields."
            ),
        )
    elif isinstance(exc, TooManyFilesSent | TooManyFieldsSent):
        code, data = (
            status.HTTP_400_BAD_REQUEST,
            body(
                f"Too many files or fields in one request (at most "
                f"{settings.DATA_UPLOAD_MAX_NUMBER_FILES} files); split the upload."
            ),
        )
    elif isinstance(exc, SuspiciousOperation):
        code, data = status.HTTP_400_BAD_REQUEST, body("The request is malformed.")
    elif isinstance(exc, Http404):
        code, data = status.HTTP_404_NOT_FOUND, body(str(exc) or "Not found.")
    elif isinstance(exc, PermissionDenied):
        code, data = status.HTTP_403_FORBIDDEN, body(str(exc) or "You may not do this.")
    elif isinstance(exc, exceptions.ValidationError):
        problems = list(_flatten(exc.detail))
        first = problems[0] if problems else problem("", "Invalid input.")
        where = f"{first['field']}: " if first["field"] else ""
        code, data = exc.status_code, body(where + first["message"], problems)
    elif isinstance(exc, exceptions.APIException):
        if getattr(exc, "auth_header", None):
            headers["WWW-Authenticate"] = exc.auth_header
        if getattr(exc, "wait", None):
            headers["Retry-After"] = str(int(exc.wait))
        code, data = exc.status_code, body(_text(exc.detail))
    elif isinstance(exc, unavailable.DATABASE_UNAVAILABLE):
        log.warning("database unavailable in %s: %s", _where(request), exc)
        headers["Retry-After"] = unavailable.retry_after()
        code, data = status.HTTP_503_SERVICE_UNAVAILABLE, body(unavailable.MESSAGE)
    else:
        log.error("unexpected error in %s", _where(request), exc_info=exc)
        code, data = status.HTTP_500_INTERNAL_SERVER_ERROR, body(SERVER_ERROR)
    set_rollback()
    return Response(data, status=code, headers=headers)


def _flatten(detail, field: str = ""):
    """Problems of a REST framework error detail (nested dicts and lists of messages)."""
    if isinstance(detail, dict):
        for key, value in detail.items():
            name = "" if key == "non_field_errors" else str(key)
            yield from _flatten(value, f"{field}.{name}" if field and name else field or name)
    elif isinstance(detail, list):
        nested = any(isinstance(item, dict | list) for item in detail)
        for i, item in enumerate(detail):
            yield from _flatten(item, f"{field}.{i}" if nested else field)
    else:
        yield problem(field, str(detail))


def _text(detail) -> str:
    if isinstance(detail, dict | list):
        return "; ".join(p["message"] for p in _flatten(detail))
    return str(detail)


def _where(request) -> str:
    return f"{request.method} {request.path}" if request is not None else "the API"


@csrf_exempt  # an API address: answered with JSON whatever the method, like the endpoints
def not_found(request, path: str = ""):
    """Any URL under /api/ that is no endpoint: a JSON 404 that says where the endpoints are."""
    detail = f"There is no API endpoint at {request.path}."
    if not request.path.endswith("/"):
        try:
            resolved = resolve(request.path + "/")
        except Resolver404:
            resolved = None
        if resolved is not None and resolved.func is not not_found:
            detail += f" API addresses end with a slash: {request.path}/"
    detail += " The endpoints are listed at /api/docs/."
    return JsonResponse(body(detail), status=404)
