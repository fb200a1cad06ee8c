"""The session page, its run status (polled by the progress bar), re-runs and file replacement."""

from __future__ import annotations

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.http import JsonResponse
from django.shortcuts import redirect, render
from django.views.decorators.cache import never_cache
from django.views.decorators.http import require_GET, require_POST

from ujiweb.access.policy import Action
from ujiweb.processing import services as processing
from ujiweb.studies import selectors as studies
from ujiweb.studies import services
from ujiweb.web import queries
from ujiweb.web.forms import ReplaceFileForm


def _render(request, page, replace_form=None, status=200):
    form = replace_form or ReplaceFileForm(trials=[row.trial for row in page.trials])
    return render(request, "web/session.html", {"page": page, "replace_form": form}, status=status)


@require_GET
@login_required
def session_detail(request, session_id):
    session = studies.session_by_id(request.user, session_id)
    return _render(request, queries.session_page(request.user, session))


@require_GET
@never_cache
@login_required
def session_status(request, session_id):
    session = studies.session_by_id(request.user, session_id)
    return JsonResponse(queries.session_progress(request.user, session))


@require_POST
@login_required
def session_rerun(request, session_id):
    session = studies.session_by_id(request.user, session_id, Action.CONTRIBUTE)
    try:
        services.reprocess_session(user=request.user, session=session)
    except processing.RunInProgress as busy:
        messages.error(request, str(busy))
    else:
        messages.success(request, "The session is queued again.")
    return redirect("web:session", session_id=session.public_id)


@require_POST
@login_required
def session_replace_file(request, session_id):
    session = studies.session_by_id(request.user, session_id, Action.CONTRIBUTE)
    form = ReplaceFileForm(
        request.POST, request.FILES, trials=studies.trials_of_session(request.user, session)
    )
    if form.is_valid():
        try:
            services.replace_file(
                user=request.user,
                session=session,
                target=form.target_input(),
                upload=form.cleaned_data["file"],
            )
        except services.Refused as rejected:
            for problem in rejected.problems:
                form.add_error("file", problem.message)
        except processing.RunInProgress as busy:
            form.add_error(None, str(busy))
        else:
            messages.success(request, "The file was replaced and the session is queued again.")
            return redirect("web:session", session_id=session.public_id)
    page = queries.session_page(request.user, session)
    return _render(request, page, replace_form=form, status=422)
