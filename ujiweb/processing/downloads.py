"""Audited downloads, written once for the pages and the API.

Each answers with the file as an attachment and writes the download to the audit log of the
lab that owns the data, with ``via`` saying where it was asked (``"web"`` or ``"api"``). The
caller has read the object through a selector, so the user may read it.
"""

from __future__ import annotations

from django.http import FileResponse

from ujiweb.audit import services as audit
from ujiweb.processing import bundle
from ujiweb.processing.models import ProcessingRun
from ujiweb.studies.models import StoredFile


def file_download(
    user, stored: StoredFile, *, via: str, content_type: str | None = None
) -> FileResponse:
    """The bytes of ``stored`` as they were stored, under its original name."""
    audit.file_downloaded(user, stored, via=via)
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
