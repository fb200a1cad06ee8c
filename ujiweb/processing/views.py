"""File downloads: every stored file and the session bundles, through the access policy.

A file or run the user may not read is a 404, like a file that does not exist. Every
download is written to the audit log of the lab that owns the data.
"""

from __future__ import annotations

from django.contrib.auth.decorators import login_required
from django.http import FileResponse, Http404
from django.views.decorators.http import require_GET

from ujiweb.audit import services as audit
from ujiweb.processing import bundle, selectors
from ujiweb.studies import selectors as studies


@require_GET
@login_required
def download_file(request, file_id):
    stored = studies.file_for(request.user, file_id)
    audit.file_downloaded(request.user, stored, via="web")
    return FileResponse(
        stored.file.open("rb"),
        as_attachment=True,
        filename=stored.original_name,
        content_type=stored.content_type,
    )


@require_GET
@login_required
def download_run_bundle(request, run_id):
    run = selectors.run_for(request.user, run_id)
    return _bundle_response(request.user, run)


@require_GET
@login_required
def download_session_bundle(request, session_id):
    session = studies.session_for(request.user, session_id)
    run = selectors.latest_succeeded_run(request.user, session)
    if run is None:
        raise Http404("This session has no results yet.")
    return _bundle_response(request.user, run)


def _bundle_response(user, run):
    archive, filename = bundle.build(user, run)
    audit.bundle_downloaded(user, run, via="web")
    return FileResponse(
        archive, as_attachment=True, filename=filename, content_type="application/zip"
    )
