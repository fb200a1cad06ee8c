"""The lab dashboard: subjects, their sessions and each session's newest run."""

from __future__ import annotations

from django.contrib.auth.decorators import login_required
from django.shortcuts import render
from django.views.decorators.http import require_GET

from ujiweb.labs import selectors as labs
from ujiweb.web import queries


@require_GET
@login_required
def dashboard(request):
    return render(
        request,
        "web/dashboard.html",
        {"labs": queries.dashboard(request.user), "shared": queries.shared_with_me(request.user)},
    )


@require_GET
@login_required
def lab_dashboard(request, lab_id):
    lab = labs.lab_by_id(request.user, lab_id)
    return render(
        request,
        "web/dashboard.html",
        {"labs": queries.dashboard(request.user, lab=lab), "one_lab": lab},
    )
