"""File downloads: every stored file and the session bundle, through the access policy."""

from __future__ import annotations

from django.contrib.auth.decorators import login_required
from django.http import FileResponse
from django.views.decorators.http import require_GET

from ujiweb.processing import bundle, selectors
from ujiweb.studies import selectors as studies


@require_GET
@login_required
def download_file(request, file_id):
    stored = studies.file_for(request.user, file_id)
    return FileResponse(
        stored.file.open("rb"),
        as_attachment=True,
        filename=stored.original_name,
        content_type=stored.content_type,
    )


@require_GET
@login_required
def download_bundle(request, run_id):
    run = selectors.run_for(request.user, run_id)
    archive, filename = bundle.build(request.user, run)
    return FileResponse(
        archive, as_attachment=True, filename=filename, content_type="application/zip"
    )
