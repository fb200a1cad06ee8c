"""503 Service Unavailable, with Retry-After, while the database cannot be reached.

A database outage is not a bug of the request: the same request succeeds once the database
is back. Answering 503 with ``Retry-After`` (RFC 9110, section 10.2.3) instead of a plain 500
tells browsers, proxies and API clients (the bulk client among them) to wait and try again;
nothing was stored, since the request's transaction could not commit.
"""

from __future__ import annotations

import logging
import sys

from django.conf import settings
from django.db import InterfaceError, OperationalError
from django.http import HttpResponse, JsonResponse
from django.template.loader import render_to_string
from django.views.defaults import server_error as default_server_error

log = logging.getLogger(__name__)

# Errors of the database driver that mean "unreachable or overloaded", as Django wraps them.
DATABASE_UNAVAILABLE = (OperationalError, InterfaceError)

MESSAGE = (
    "The database cannot be reached at the moment; nothing was changed. Try again in a "
    "minute: requests are answered again as soon as it is back."
)


def retry_after() -> str:
    return str(settings.UJIWEB_RETRY_AFTER_SECONDS)


def api_response() -> JsonResponse:
    response = JsonResponse({"detail": MESSAGE, "problems": []}, status=503)
    response["Retry-After"] = retry_after()
    return response


def page_response() -> HttpResponse:
    # Rendered without the request: the context processors would query the database.
    response = HttpResponse(render_to_string("503.html", {"message": MESSAGE}), status=503)
    response["Retry-After"] = retry_after()
    return response


class DatabaseUnavailableMiddleware:
    """Turns a database outage met by a page (or a non-REST-framework API view) into 503.

    The REST framework views handle their own exceptions (``ujiweb.api.errors``); this
    middleware sees what reaches Django's handler from every other view.
    """

    def __init__(self, get_response):
        self.get_response = get_response

    def __call__(self, request):
        return self.get_response(request)

    def process_exception(self, request, exception):
        if not isinstance(exception, DATABASE_UNAVAILABLE):
            return None
        log.warning("database unavailable in %s %s: %s", request.method, request.path, exception)
        return api_response() if request.path.startswith("/api/") else page_response()


def server_error(request):
    """``handler500``: an outage met outside any view (a middleware, a response being
    rendered) is a 503 too; every other error gets Django's own 500 page."""
    if isinstance(sys.exc_info()[1], DATABASE_UNAVAILABLE):
        return api_response() if request.path.startswith("/api/") else page_response()
    return default_server_error(request)
