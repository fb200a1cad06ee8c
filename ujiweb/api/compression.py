"""Gzip for the large API answers (a trial's angle series), when the client accepts it.

A trial's whole series is gzipped once, when it is first built (``processing.series``);
this module compresses the answers built per request (chosen angles).

A 10-minute trial's angles are about 50 MB of JSON or 36 MB of CSV; gzip makes them four to
five times smaller. Level 1 is used: it compresses such text at well over 100 MB/s, where
the default level 6 takes several times longer for a few per cent more. Django's
``GZipMiddleware`` would compress every page (at level 6), including pages that carry a CSRF
token next to user data, so only these answers are compressed. HTTP clients such as
``requests`` ask for gzip and unpack it without being told.
"""

from __future__ import annotations

import gzip
import re

from django.http import HttpRequest, HttpResponse
from django.utils.cache import patch_vary_headers

_ACCEPTS_GZIP = re.compile(r"\bgzip\b(?!\s*;\s*q=0(\.0*)?\b)")
#: Answers smaller than this are sent as they are (compressing them gains nothing).
MIN_BYTES = 64 * 1024


def accepts_gzip(request: HttpRequest) -> bool:
    """Whether the request's ``Accept-Encoding`` takes gzip (not refused with ``q=0``)."""
    return bool(_ACCEPTS_GZIP.search(request.headers.get("Accept-Encoding", "")))


def text_response(request: HttpRequest, body: bytes, content_type: str) -> HttpResponse:
    """``body`` as a response, gzipped when the request accepts it and it is large."""
    if accepts_gzip(request) and len(body) >= MIN_BYTES:
        response = HttpResponse(gzip.compress(body, compresslevel=1, mtime=0), content_type)
        response["Content-Encoding"] = "gzip"
    else:
        response = HttpResponse(body, content_type)
    patch_vary_headers(response, ("Accept-Encoding",))
    return response
