"""Audited downloads, written once for the pages and the API.

Each answers with the file as an attachment and writes the download to the audit log of the
lab that owns the data, with ``via`` saying where it was asked (``"web"`` or ``"api"``). The
caller has read the object through a selector, so the user may read it.
"""

from __future__ import annotations

from django.http import FileResponse, HttpRequest, HttpResponse
from django.utils.cache import get_conditional_response, patch_vary_headers
from django.utils.http import content_disposition_header

from ujiweb.audit import services as audit
from ujiweb.processing import bundle
from ujiweb.processing.models import ProcessingRun, SeriesFile, TrialResult
from ujiweb.studies.models import FileKind, StoredFile

#: What an upload is served as: its bytes, never a page or an image the browser would render
#: (an uploaded ``.html`` or ``.svg`` would otherwise run in the site's origin).
UPLOAD_TYPE = "application/octet-stream"


def attach(response: HttpResponse, filename: str) -> HttpResponse:
    """Mark ``response`` as an attachment named ``filename``, escaped as every download is
    (quotes, non-ASCII names: RFC 6266 with ``filename*``)."""
    response["Content-Disposition"] = content_disposition_header(True, filename)
    return response


def file_download(
    user, stored: StoredFile, *, via: str, content_type: str | None = None
) -> FileResponse:
    """The bytes of ``stored`` as they were stored, under its original name; uploads as
    :data:`UPLOAD_TYPE` whatever their name says."""
    audit.file_downloaded(user, stored, via=via)
    if stored.kind == FileKind.UPLOAD:
        content_type = UPLOAD_TYPE
    return FileResponse(
        stored.file.open("rb"),
        as_attachment=True,
        filename=stored.original_name,
        content_type=content_type or stored.content_type,
    )


def bundle_download(user, run: ProcessingRun, *, via: str) -> FileResponse:
    """The zip bundle of ``run`` (see :mod:`ujiweb.processing.bundle`)."""
    archive, filename = bundle.build(user, run)
    audit.bundle_downloaded(user, run, via=via)
    return FileResponse(
        archive, as_attachment=True, filename=filename, content_type="application/zip"
    )


#: Every answer is checked with the server each time, by its ETag (a 304 costs no body):
#: even one pinned to a run, whose bytes never change, since the reader's right to them can
#: end (sharing withdrawn, the session deleted) and every export is recorded.
REVALIDATE = "private, no-cache"


def series_download(
    request: HttpRequest,
    result: TrialResult,
    stored: SeriesFile,
    *,
    fmt: str,
    media_type: str,
    filename: str | None,
    via: str,
) -> HttpResponse:
    """A result's stored series form (``processing.series``) as it was stored.

    Its ETag is the SHA-256 of the bytes; a request whose ``If-None-Match`` names it is
    answered 304 with no body, and is not recorded (the client has the bytes already). A
    gzipped form goes with ``Content-Encoding: gzip``. Every answer is revalidated
    (:data:`REVALIDATE`), one naming the run too.
    """
    head = HttpResponse(content_type=media_type)
    head["ETag"] = f'"{stored.sha256}"'
    head["Cache-Control"] = REVALIDATE
    if stored.form.endswith(".gz"):
        head["Content-Encoding"] = "gzip"
    if filename is not None:
        attach(head, filename)
    patch_vary_headers(head, ("Accept-Encoding",))
    # The head itself when no precondition applies; else a 304 (or 412) carrying its headers.
    answer = get_conditional_response(request, etag=head["ETag"], response=head)
    if answer is not head:
        return answer
    audit.angles_exported(request.user, result, angles=stored.angles, fmt=fmt, via=via)
    response = FileResponse(stored.file.open("rb"), content_type=media_type)
    if filename is None:  # not the storage's name (``angles.v1.json.gz``) for "Save as"
        del response["Content-Disposition"]
    for name, value in head.items():
        if name != "Content-Type":
            response[name] = value
    return response
