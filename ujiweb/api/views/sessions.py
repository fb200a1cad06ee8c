"""Sessions: list, read, upload (Ref1, Ref2 and the tasks in one request), edit, share,
reprocess, delete; the bundle and the OpenSim model of the newest succeeded run."""

from __future__ import annotations

from django.http import Http404
from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, extend_schema, extend_schema_view
from rest_framework import status
from rest_framework.decorators import action
from rest_framework.exceptions import ValidationError
from rest_framework.response import Response

from kinematics.options import ProcessOptions
from ujiweb.access.policy import Action
from ujiweb.api import inputs
from ujiweb.api.serializers import (
    DeletionSerializer,
    RunSerializer,
    SessionDetailSerializer,
    SessionSerializer,
)
from ujiweb.api.views.common import DOWNLOAD, ApiViewSet, bundle_response, file_response
from ujiweb.api.views.labs import _valid
from ujiweb.api.views.subjects import deletion_body
from ujiweb.labs import selectors as labs
from ujiweb.processing import selectors as processing
from ujiweb.sharing import selectors as sharing_selectors
from ujiweb.sharing import services as sharing
from ujiweb.studies import deletion, selectors, services
from ujiweb.studies.models import Visibility

FILTERS = [
    OpenApiParameter("lab", OpenApiTypes.UUID, description="Only this lab's sessions (its id)."),
    OpenApiParameter(
        "subject", OpenApiTypes.UUID, description="Only this subject's sessions (its id)."
    ),
    OpenApiParameter("subject_code", str, description="Only sessions of subjects with this code."),
    OpenApiParameter("date_from", OpenApiTypes.DATE, description="Sessions on or after this day."),
    OpenApiParameter("date_to", OpenApiTypes.DATE, description="Sessions on or before this day."),
    OpenApiParameter("protocol", str, description="Protocol (exact, any case)."),
    OpenApiParameter("visibility", str, enum=Visibility.values),
    OpenApiParameter("owned", bool, description="true: your labs' sessions; false: shared ones."),
    OpenApiParameter(
        "sha256",
        str,
        description="Comma-separated SHA-256 checksums: only sessions whose current Ref1, Ref2 "
        "and task files include every one (how a bulk upload finds what it already sent).",
    ),
]
ZIP = {(200, "application/zip"): OpenApiTypes.BINARY}
OSIM = {(200, "application/xml"): OpenApiTypes.BINARY}


@extend_schema_view(
    list=extend_schema(summary="Sessions you may read"),
    retrieve=extend_schema(summary="One session with its files and trials"),
    create=extend_schema(
        summary="Upload a session: Ref1, Ref2 and the task files in one multipart request",
        description="The files are checked exactly as by the upload page; when they pass, the "
        "session is stored and a processing run is queued (its id is in latest_run).",
        request={"multipart/form-data": inputs.SessionUpload},
        responses={201: SessionDetailSerializer},
    ),
    partial_update=extend_schema(
        summary="Change a session's date, protocol or notes (contributors)",
        request={"application/json": inputs.SessionUpdate},
        responses={200: SessionDetailSerializer},
    ),
    destroy=extend_schema(
        summary="Delete a session, its runs, results and files (managers)",
        responses={200: DeletionSerializer},
    ),
)
class SessionViewSet(ApiViewSet):
    """Sessions (one subject, one day: Ref1, Ref2 and the task trials): your labs' and
    those shared with you. Sharing lets other labs read; every change stays with the owning
    lab's contributors (upload, edit, reprocess) and managers (share, delete)."""

    serializer_class = SessionSerializer
    query = {"list": FILTERS}

    def get_queryset(self):
        qs = selectors.readable_sessions(self.request.user)
        return qs.select_related("consortium").prefetch_related("shared_with")

    def _annotated(self, session):
        """One session as the serializers want it: trial count, newest run."""
        row = self.get_queryset().select_related("ref1", "ref2").get(pk=session.pk)
        return processing.attach_latest_runs([row])[0]

    def list(self, request):
        p = self.params()
        qs = self.get_queryset()
        if (lab := p.uuid("lab")) is not None:
            qs = qs.filter(subject__lab__public_id=lab)
        if (subject := p.uuid("subject")) is not None:
            qs = qs.filter(subject__public_id=subject)
        if (code := p.text("subject_code")) is not None:
            qs = qs.filter(subject__code=code)
        if (start := p.date("date_from")) is not None:
            qs = qs.filter(date__gte=start)
        if (end := p.date("date_to")) is not None:
            qs = qs.filter(date__lte=end)
        if (protocol := p.text("protocol")) is not None:
            qs = qs.filter(protocol__iexact=protocol)
        if (visibility := p.choice("visibility", Visibility.values)) is not None:
            qs = qs.filter(visibility=visibility)
        if (owned := p.boolean("owned")) is not None:
            mine = labs.labs_allowing(request.user)
            qs = qs.filter(subject__lab__in=mine) if owned else qs.exclude(subject__lab__in=mine)
        if (checksums := p.sha256s("sha256")) is not None:
            qs = selectors.holding_files(qs, checksums)
        return self.page(
            qs.order_by("-date", "-created_at", "pk"),
            SessionSerializer,
            attach=processing.attach_latest_runs,
        )

    def _detail(self, session) -> dict:
        annotated = self._annotated(session)
        trials = selectors.trials_of_session(self.request.user, session)
        context = self.get_serializer_context() | {"trials": trials}
        return SessionDetailSerializer(annotated, context=context).data

    def retrieve(self, request, id):
        return Response(self._detail(selectors.session_by_id(request.user, id)))

    def create(self, request):
        parsed = inputs.SessionUpload(data=request.data)
        parsed.is_valid(raise_exception=True)
        d = parsed.validated_data
        lab = labs.lab_by_id(request.user, d["lab"])
        subject = (
            selectors.subject_by_id(request.user, d["subject"])
            if d.get("subject")
            else parsed.subject_spec()
        )
        session = services.submit_session(
            user=request.user,
            lab=lab,
            subject=subject,
            date=d["date"],
            ref1=d["ref1"],
            ref2=d["ref2"],
            trials=parsed.trial_uploads(),
            options=parsed.options(ProcessOptions()),
            protocol=d["protocol"],
            notes=d["notes"],
            override_reason=d["override_reason"],
            via="api",
        )
        return Response(self._detail(session), status=status.HTTP_201_CREATED)

    def partial_update(self, request, id):
        session = selectors.session_by_id(request.user, id, Action.CONTRIBUTE)
        changes = _valid(inputs.SessionUpdate, request.data)
        services.update_session(user=request.user, session=session, **changes)
        return Response(self._detail(session))

    def destroy(self, request, id):
        session = selectors.session_by_id(request.user, id, Action.DELETE)
        plan = deletion.delete_session(user=request.user, session=session, via="api")
        return Response(deletion_body(plan))

    @extend_schema(
        summary="What deleting the session would remove (managers)",
        responses={200: DeletionSerializer},
    )
    @action(detail=True, methods=["get"], url_path="deletion")
    def deletion_plan(self, request, id):
        session = selectors.session_by_id(request.user, id, Action.DELETE)
        plan = deletion.plan_session(request.user, session)
        body = deletion_body(plan)
        body["detail"] = f"Deleting session {plan.label} would remove {plan.sentence()}."
        return Response(body)

    @extend_schema(
        summary="Set who besides the owning lab reads the session (managers)",
        request={"application/json": inputs.VisibilityInput},
        responses={200: SessionSerializer},
    )
    @action(detail=True, methods=["post"])
    def visibility(self, request, id):
        session = selectors.session_by_id(request.user, id, Action.SHARE)
        d = _valid(inputs.VisibilityInput, request.data)
        shared, unknown = sharing_selectors.labs_by_id(d["shared_with"])
        if unknown:
            raise ValidationError({"shared_with": [f"No lab has the id {i}." for i in unknown]})
        consortium = None
        if d.get("consortium"):
            consortium = sharing_selectors.consortium_by_id(d["consortium"])
            if consortium is None:
                raise ValidationError(
                    {"consortium": [f"No consortium has the id {d['consortium']}."]}
                )
        sharing.set_visibility(
            user=request.user,
            session=session,
            visibility=d["visibility"],
            shared_with=shared,
            consortium=consortium,
            embargo_until=d.get("embargo_until"),
            release_to=d.get("release_to", ""),
            via="api",
        )
        annotated = self._annotated(session)
        return Response(SessionSerializer(annotated, context=self.get_serializer_context()).data)

    @extend_schema(
        summary="Queue a new run, optionally with new options (contributors)",
        request={"application/json": inputs.ReprocessInput},
        responses={202: RunSerializer},
    )
    @action(detail=True, methods=["post"])
    def reprocess(self, request, id):
        session = selectors.session_by_id(request.user, id, Action.CONTRIBUTE)
        parsed = inputs.ReprocessInput(data=request.data)
        parsed.is_valid(raise_exception=True)
        options = parsed.options(session.process_options()) if parsed.validated_data else None
        run = services.reprocess_session(user=request.user, session=session, options=options)
        run = processing.run_by_id(request.user, run.public_id)
        return Response(RunSerializer(run, context=self.get_serializer_context()).data, 202)

    @extend_schema(summary="The zip bundle of the newest succeeded run", responses=ZIP)
    @action(detail=True, methods=["get"], **DOWNLOAD)
    def bundle(self, request, id):
        session = selectors.session_by_id(request.user, id)
        run = processing.newest_succeeded_run_of_session(request.user, session)
        if run is None:
            raise Http404("This session has no results yet: no run of it has succeeded.")
        return bundle_response(request, run)

    @extend_schema(summary="The OpenSim model of the newest succeeded run", responses=OSIM)
    @action(detail=True, methods=["get"], **DOWNLOAD)
    def model(self, request, id):
        session = selectors.session_by_id(request.user, id)
        run = processing.newest_succeeded_run_of_session(request.user, session)
        if run is None or run.model_file is None:
            raise Http404("This session has no OpenSim model: no run of it has made one.")
        return file_response(request, run.model_file)
