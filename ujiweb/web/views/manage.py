"""A session's sharing (managers), and deleting a session or a subject after a confirmation
page that says what goes."""

from __future__ import annotations

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.shortcuts import redirect, render
from django.urls import reverse
from django.views.decorators.http import require_http_methods

from ujiweb.access.policy import Action
from ujiweb.labs.models import Role
from ujiweb.problems import Refused
from ujiweb.processing.services import RunInProgress
from ujiweb.sharing import selectors as sharing_selectors
from ujiweb.sharing import services as sharing
from ujiweb.studies import deletion, selectors
from ujiweb.web.manage_forms import DeleteForm, VisibilityForm


@require_http_methods(["GET", "POST"])
@login_required
def session_sharing(request, session_id):
    session = selectors.session_by_id(request.user, session_id, Action.SHARE)
    other_labs, consortia = sharing_selectors.share_targets(request.user, session)
    choices = {"labs": other_labs, "consortia": consortia}
    status = 200
    if request.method == "GET":
        form = VisibilityForm(
            initial={
                "visibility": session.visibility,
                "shared_with": list(session.shared_with.all()),
                "consortium": session.consortium,
                "embargo_until": session.embargo_until,
                "release_to": session.release_to,
            },
            **choices,
        )
    else:
        form = VisibilityForm(request.POST, **choices)
        if form.is_valid():
            d = form.cleaned_data
            try:
                sharing.set_visibility(
                    user=request.user,
                    session=session,
                    visibility=d["visibility"],
                    shared_with=d["shared_with"],
                    consortium=d["consortium"],
                    embargo_until=d["embargo_until"],
                    release_to=d["release_to"],
                )
            except Refused as rejected:
                for problem in rejected.problems:
                    form.add_error(problem.field, problem.message)
            else:
                messages.success(request, f"{sharing_selectors.describe(session, Role.MANAGER)}.")
                return redirect("web:session", session_id=session.public_id)
        status = 422
    return render(
        request,
        "web/session_sharing.html",
        {
            "session": session,
            "form": form,
            "sharing": sharing_selectors.describe(session, Role.MANAGER),
        },
        status=status,
    )


def _confirm_delete(request, obj, plan, code: str, back_url: str, perform):
    form = DeleteForm(request.POST or None, code=code)
    if request.method == "POST" and form.is_valid():
        try:
            done = perform()
        except RunInProgress as busy:
            form.add_error(None, str(busy))
        else:
            messages.success(
                request,
                f"Deleted {done.object_type} {done.label} for good: {done.sentence()} removed "
                "from the database and the file storage.",
            )
            return redirect("web:lab", lab_id=obj.lab.public_id)
    return render(
        request,
        "web/confirm_delete.html",
        {"object": obj, "plan": plan, "form": form, "back_url": back_url},
        status=422 if request.method == "POST" else 200,
    )


@require_http_methods(["GET", "POST"])
@login_required
def session_delete(request, session_id):
    session = selectors.session_by_id(request.user, session_id, Action.DELETE)
    plan = deletion.plan_session(request.user, session)
    return _confirm_delete(
        request,
        session,
        plan,
        session.subject.code,
        reverse("web:session", args=[session.public_id]),
        lambda: deletion.delete_session(user=request.user, session=session),
    )


@require_http_methods(["GET", "POST"])
@login_required
def subject_delete(request, subject_id):
    subject = selectors.subject_by_id(request.user, subject_id, Action.DELETE)
    plan = deletion.plan_subject(request.user, subject)
    return _confirm_delete(
        request,
        subject,
        plan,
        subject.code,
        reverse("web:lab", args=[subject.lab.public_id]),
        lambda: deletion.delete_subject(user=request.user, subject=subject),
    )
