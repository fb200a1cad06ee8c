"""Upload a session in one form: subject, Ref1, Ref2 and the task files with their labels.

The studies service reads every file with the kinematics readers and checks the session
before storing or queuing anything; its problems are shown per file on the form. The page's
script sends the form itself (to show the upload's progress) and asks for JSON: a refusal is
then answered as the API answers one, ``{"detail", "problems": [{"field", "file",
"message"}]}``, with ``field`` the name of the form's input (``ref1``, ``tasks-0-file``) or
``""`` for the form as a whole, and the script shows each problem next to its input.
"""

from __future__ import annotations

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.http import HttpResponse, JsonResponse
from django.shortcuts import redirect, render
from django.urls import reverse
from django.views.decorators.http import require_http_methods

from ujiweb.studies import services
from ujiweb.web import queries
from ujiweb.web.forms import SessionUploadForm, TaskFormSet, attach_problems, form_problems


@require_http_methods(["GET", "POST"])
@login_required
def upload(request):
    lab_qs, subjects = queries.upload_choices(request.user)
    if not lab_qs.exists():
        return render(request, "web/upload.html", {"no_lab": True}, status=403)
    form_args = {"labs": lab_qs, "subjects": subjects}
    if request.method == "GET":
        initial = {"subject": request.GET.get("subject", "")}
        form = SessionUploadForm(initial=initial, **form_args)
        tasks = TaskFormSet(prefix="tasks")
        return render(request, "web/upload.html", {"form": form, "tasks": tasks})

    form = SessionUploadForm(request.POST, request.FILES, **form_args)
    tasks = TaskFormSet(request.POST, request.FILES, prefix="tasks")
    status = 400
    overridable = False
    if form.is_valid() and tasks.is_valid():
        try:
            session = services.submit_session(
                user=request.user,
                lab=form.cleaned_data["lab"],
                subject=form.subject_input(),
                date=form.cleaned_data["date"],
                ref1=form.cleaned_data["ref1"],
                ref2=form.cleaned_data["ref2"],
                trials=[f.upload() for f in tasks.kept_forms()],
                options=form.options(),
                protocol=form.cleaned_data["protocol"],
                override_reason=form.reason_to_store_anyway(),
            )
        except services.Refused as rejected:
            attach_problems(form, tasks, rejected)
            overridable = rejected.overridable
            status = 422
        else:
            messages.success(request, "The files passed the checks; the session is queued.")
            url = reverse("web:session", kwargs={"session_id": session.public_id})
            if request.headers.get("X-Requested-With") == "XMLHttpRequest":
                # The page's script sent the form (to show its progress) and goes to the
                # session itself: a redirect would be followed by the request, out of sight,
                # and the message above shown there instead.
                return HttpResponse(status=201, headers={"Location": url})
            return redirect(url)
    if "application/json" in request.headers.get("Accept", ""):
        problems = form_problems(form, tasks, request.FILES)
        body = {"detail": _detail(problems), "problems": problems, "overridable": overridable}
        return JsonResponse(body, status=status)
    context = {"form": form, "tasks": tasks, "rejected": True, "overridable": overridable}
    return render(request, "web/upload.html", context, status=status)


def _detail(problems: list[dict]) -> str:
    if len(problems) == 1:
        return problems[0]["message"]
    return f"{len(problems)} problems were found; nothing was stored or queued."
