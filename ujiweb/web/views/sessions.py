"""The session page, its run status (polled by the progress bar), re-runs (with the session's
options or changed ones), replacing a file and adding a task file."""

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
from ujiweb.web.forms import ReplaceFileForm, RerunForm, TaskForm


def _render(request, page, status=200, **forms):
    context = {
        "page": page,
        "replace_form": ReplaceFileForm(trials=[row.trial for row in page.trials]),
        "rerun_form": RerunForm.of(page.session),
        "task_form": TaskForm(prefix="add"),
    }
    context.update(forms)
    return render(request, "web/session.html", context, status=status)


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
    form = RerunForm.of(session, request.POST)
    # A form without options (an older page, a script) re-runs with the session's own.
    if form.sent_options() and not form.is_valid():
        page = queries.session_page(request.user, session)
        return _render(request, page, status=422, rerun_form=form)
    options = form.options() if form.sent_options() else None
    try:
        services.reprocess_session(user=request.user, session=session, options=options)
    except processing.RunInProgress as busy:
        messages.error(request, str(busy))
    except services.Refused as rejected:
        for problem in rejected.problems:
            form.add_error(None, problem.message)
        page = queries.session_page(request.user, session)
        return _render(request, page, status=422, rerun_form=form)
    else:
        messages.success(request, "The session is queued again.")
    return redirect("web:session", session_id=session.public_id)


@require_POST
@login_required
def session_add_task(request, session_id):
    session = studies.session_by_id(request.user, session_id, Action.CONTRIBUTE)
    form = TaskForm(request.POST, request.FILES, prefix="add")
    if form.is_valid():
        try:
            services.add_trial(user=request.user, session=session, upload=form.upload())
        except services.Refused as rejected:
            for problem in rejected.problems:
                form.add_error("file", problem.message)
        except processing.RunInProgress as busy:
            form.add_error(None, str(busy))
        else:
            messages.success(request, "The task was added and the session is queued again.")
            return redirect("web:session", session_id=session.public_id)
    page = queries.session_page(request.user, session)
    return _render(request, page, status=422, task_form=form)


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
    return _render(request, page, status=422, replace_form=form)
