"""Processing runs (status, progress, results, bundle, model, QC report) and stored files."""

from __future__ import annotations

from django.http import Http404
from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, extend_schema, extend_schema_view
from rest_framework.decorators import action
from rest_framework.response import Response

from ujiweb.api.serializers import RunDetailSerializer, RunSerializer
from ujiweb.api.views.common import DOWNLOAD, ApiViewSet, bundle_response, file_response
from ujiweb.api.views.sessions import OSIM, ZIP
from ujiweb.processing import selectors
from ujiweb.processing.models import RunStatus
from ujiweb.studies import selectors as studies
from ujiweb.studies.models import StoredFile

FILTERS = [
    OpenApiParameter(
        "session", OpenApiTypes.UUID, description="Only this session's runs (its id)."
    ),
    OpenApiParameter("status", str, enum=RunStatus.values),
]


@extend_schema_view(
    list=extend_schema(summary="Runs you may read, newest first"),
    retrieve=extend_schema(summary="A run's status, progress, provenance and results"),
)
class RunViewSet(ApiViewSet):
    """Processing runs: status and progress (poll until finished), parameters, code
    version, input checksums, and the run's results and files."""

    serializer_class = RunSerializer
    query = {"list": FILTERS}
    http_method_names = ["get", "head", "options"]

    def get_queryset(self):
        return selectors.readable_runs(self.request.user)

    def list(self, request):
        p = self.params()
        qs = self.get_queryset()
        if (session := p.uuid("session")) is not None:
            qs = qs.filter(session__public_id=session)
        if (state := p.choice("status", RunStatus.values)) is not None:
            qs = qs.filter(status=state)
        return self.page(qs.order_by("-created_at", "pk"), RunSerializer)

    def retrieve(self, request, id):
        run = selectors.run_by_id(request.user, id)
        context = self.get_serializer_context() | {
            "results": selectors.results_of_run(request.user, run)
        }
        return Response(RunDetailSerializer(run, context=context).data)

    @extend_schema(summary="The zip bundle of a succeeded run", responses=ZIP)
    @action(detail=True, methods=["get"], **DOWNLOAD)
    def bundle(self, request, id):
        return bundle_response(request, selectors.run_by_id(request.user, id))

    @extend_schema(summary="The OpenSim model (.osim) of a run", responses=OSIM)
    @action(detail=True, methods=["get"], **DOWNLOAD)
    def model(self, request, id):
        run = selectors.run_by_id(request.user, id)
        if run.model_file is None:
            raise Http404("This run has no OpenSim model (it failed, or is not finished).")
        return file_response(request, run.model_file)

    @extend_schema(
        summary="The run's QC report (gaps, references, parameters, checksums)",
        responses={200: OpenApiTypes.OBJECT},
    )
    @action(detail=True, methods=["get"])
    def report(self, request, id):
        report = selectors.run_report(request.user, selectors.run_by_id(request.user, id))
        if report is None:
            raise Http404("This run has no QC report (it failed, or is not finished).")
        return Response(report)


class FileViewSet(ApiViewSet):
    """Stored files (uploads and results) byte for byte; sessions, trials and runs link
    to them."""

    http_method_names = ["get", "head", "options"]
    renderer_classes = DOWNLOAD["renderer_classes"]
    content_negotiation_class = DOWNLOAD["content_negotiation_class"]

    def get_queryset(self):  # for the schema's id type only; reads go through the selector
        return StoredFile.objects.none()

    @extend_schema(
        summary="A stored file (an upload or a result), exactly as stored",
        responses={(200, "*/*"): OpenApiTypes.BINARY},
    )
    def retrieve(self, request, id):
        return file_response(request, studies.file_by_id(request.user, id))
