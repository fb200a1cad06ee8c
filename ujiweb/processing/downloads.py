"""Audited downloads, written once for the pages and the API.

Each answers with the file as an attachment and writes the download to the audit log of the
lab that owns the data, with ``via`` saying where it was asked (``"web"`` or ``"api"``). The
caller has read the object through a selector, so the user may read it.
"""

from __future__ import annotations

from django.http import FileResponse, HttpResponse
from django.utils.http import content_disposition_header

from ujiweb.audit import services as audit
from ujiweb.processing import bundle
from ujiweb.processing.models import ProcessingRun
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
