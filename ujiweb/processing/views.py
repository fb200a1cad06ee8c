"""File downloads: every stored file and the session bundles, through the access policy.

A file or run the user may not read is a 404, like a file that does not exist. Every
download is written to the audit log of the lab that owns the data.
"""

from __future__ import annotations

from django.contrib.auth.decorators import login_required
from django.http import Http404
from django.views.decorators.http import require_GET

from ujiweb.processing import downloads, selectors
from ujiweb.studies import selectors as studies


@require_GET
@login_required
def download_file(request, file_id):
    stored = studies.file_by_id(request.user, file_id)
    return downloads.file_download(request.user, stored, via="web")


@require_GET
@login_required
def download_run_bundle(request, run_id):
    run = selectors.run_by_id(request.user, run_id)
    return downloads.bundle_download(request.user, run, via="web")


@require_GET
@login_required
def download_session_bundle(request, session_id):
    session = studies.session_by_id(request.user, session_id)
    run = selectors.newest_succeeded_run_of_session(request.user, session)
    if run is None:
        raise Http404("This session has no results yet.")
    return downloads.bundle_download(request.user, run, via="web")
