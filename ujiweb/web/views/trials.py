"""The trial page and the two binary responses its script fetches (angles, markers)."""

from __future__ import annotations

from django.conf import settings
from django.contrib.auth.decorators import login_required
from django.http import HttpResponse, HttpResponseBadRequest
from django.shortcuts import render
from django.urls import reverse
from django.views.decorators.http import require_GET

from ujiweb.processing import selectors as processing
from ujiweb.studies import selectors as studies
from ujiweb.web import angle_meta, encoding, queries

#: The 3D view loads at most this many frames (a 10-min 100 Hz trial: every 20th frame).
MAX_FRAMES_3D = getattr(settings, "UJIWEB_MAX_FRAMES_3D", 3000)
#: A result's files never change (a re-run makes a new result), so browsers may keep them.
IMMUTABLE = "private, max-age=31536000, immutable"


@require_GET
@login_required
def trial_detail(request, trial_id):
    trial = studies.trial_for(request.user, trial_id)
    page = queries.trial_page(request.user, trial)
    meta = None
    if page.result is not None:
        meta = {
            "anglesUrl": reverse("web:trial-angles", args=[page.result.public_id]),
            "markersUrl": reverse("web:trial-markers", args=[page.result.public_id]),
            "nFrames": page.result.n_frames,
            "rateHz": page.result.rate_hz,
            "maxFrames3d": MAX_FRAMES_3D,
            "groups": angle_meta.groups(),
            "repetitions": [
                {
                    "label": f"rep. {row.trial.repetition} (task {row.trial.position + 1})",
                    "repetition": row.trial.repetition,
                    "current": row.trial.pk == trial.pk,
                    "normalisedUrl": reverse("web:trial-normalised", args=[row.result.public_id]),
                }
                for row in page.repetitions
            ],
        }
    return render(
        request,
        "web/trial.html",
        {
            "page": page,
            "meta": meta,
            "angle_names": angle_meta.by_name(),
            "default_angle": angle_meta.default_angle(),
        },
    )


def _binary(body: bytes) -> HttpResponse:
    response = HttpResponse(body, content_type=encoding.CONTENT_TYPE)
    response["Cache-Control"] = IMMUTABLE
    return response


@require_GET
@login_required
def trial_angles(request, result_id):
    result = processing.trial_result_for(request.user, result_id)
    return _binary(queries.angles_bytes(request.user, result))


@require_GET
@login_required
def trial_markers(request, result_id):
    try:
        step = int(request.GET.get("step", "1"))
    except ValueError:
        step = 0
    if not 1 <= step <= 10_000:
        return HttpResponseBadRequest("step: expected a whole number of frames from 1 to 10000")
    result = processing.trial_result_for(request.user, result_id)
    return _binary(queries.markers_bytes(request.user, result, step))


@require_GET
@login_required
def trial_normalised(request, result_id):
    result = processing.trial_result_for(request.user, result_id)
    return _binary(queries.normalised_bytes(request.user, result))
