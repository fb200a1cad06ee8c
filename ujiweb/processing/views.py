"""File downloads: every stored file and the session bundles, through the access policy.

A file or run of a lab the user does not belong to is a 404, like a file that does not exist.
"""

from __future__ import annotations

from django.contrib.auth.decorators import login_required
from django.http import FileResponse, Http404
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
    return FileResponse(
        archive, as_attachment=True, filename=filename, content_type="application/zip"
    )
