"""Cohort summaries: one row per trial result x angle, as JSON pages, CSV or Parquet; their
data dictionary; and aggregates of any of their statistics by group."""

from __future__ import annotations

from django.http import StreamingHttpResponse
from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, extend_schema, extend_schema_view
from rest_framework.decorators import action
from rest_framework.exceptions import ValidationError
from rest_framework.renderers import BaseRenderer, JSONRenderer
from rest_framework.response import Response

from ujiweb.api.views.common import ApiViewSet, CSVRenderer
from ujiweb.cohort import aggregates, batches, csv_text, exports, filters, packed, rows
from ujiweb.cohort import columns as cols
from ujiweb.cohort.columns import columns_dictionary
from ujiweb.cohort.dictionary import ANGLES_URL
from ujiweb.processing.models import SeriesForm
from ujiweb.processing.series import formats


class ParquetRenderer(BaseRenderer):
    """``application/vnd.apache.parquet`` (``?format=parquet``); the views stream the file."""

    media_type = formats.MEDIA_TYPES[SeriesForm.PARQUET]
    format = "parquet"
    charset = None

    def render(self, data, accepted_media_type=None, renderer_context=None):
        return data


FORMAT = OpenApiParameter(
    "format",
    str,
    enum=["json", "csv", "parquet"],
    description="json: pages of rows (default); csv and parquet: every row, streamed.",
)
TABLES = [JSONRenderer, CSVRenderer, ParquetRenderer]
FILES = {
    (200, "text/csv"): OpenApiTypes.BINARY,
    (200, ParquetRenderer.media_type): OpenApiTypes.BINARY,
}
GROUP_BY = OpenApiParameter(
    "group_by",
    str,
    required=True,
    description=f"Comma-separated columns: any of {', '.join(cols.GROUPABLE)}.",
)
STATISTIC = OpenApiParameter(
    "statistic", str, required=True, enum=list(cols.STATISTICS), description="The column."
)


def table_response(
    request, columns, found, name: str, kind: str, record_batches=None, csv_blocks=None
):
    """Every row streamed as CSV or Parquet, as the request asked. ``found``: the
    :class:`batches.Spec` of the rows of ``columns`` and its :func:`batches.trial_table`;
    ``record_batches``, what gives the Parquet file's batches instead of
    ``batches.batches(*found)``, and ``csv_blocks`` the CSV text instead of
    ``csv_text.csv_blocks(*found)`` (the same rows and text)."""
    query = request.GET.urlencode()
    parquet = request.accepted_renderer.format == "parquet"
    spec, trials = found
    if parquet:
        made = record_batches() if record_batches else batches.batches(spec, trials)
        body = exports.parquet_of_batches(columns, made, query=query, kind=kind)
    else:
        text = csv_blocks() if csv_blocks else csv_text.csv_blocks(spec, trials)
        body = exports.csv_stream(columns, text)
    if parquet:
        response = StreamingHttpResponse(body, content_type=ParquetRenderer.media_type)
        filename = f"{name}.parquet"
    else:
        response = StreamingHttpResponse(body, content_type="text/csv; charset=utf-8")
        filename = f"{name}.csv"
    response["Content-Disposition"] = f'attachment; filename="{filename}"'
    response["Link"] = f'<{ANGLES_URL}>; rel="describedby"'
    return response


def json_page(view, rows):
    """A page of ``rows`` as JSON objects named after the columns."""
    return view.get_paginated_response(view.paginate_queryset(rows))


@extend_schema_view(
    list=extend_schema(
        summary="Cohort summaries: one row per trial result and angle",
        responses={200: OpenApiTypes.OBJECT, **FILES},
    ),
)
class SummaryViewSet(ApiViewSet):
    """Summaries of every angle of every trial you may read (the newest succeeded run of
    each session unless run= pins others), with the trial's metadata: as JSON pages, or
    whole as CSV or Parquet. The columns are described at summaries/dictionary/ and the
    angles at angles/."""

    http_method_names = ["get", "head", "options"]
    renderer_classes = TABLES
    query = {
        "list": [*filters.PARAMETERS, FORMAT],
        "aggregate": [*filters.PARAMETERS, GROUP_BY, STATISTIC],
    }

    def list(self, request):
        f = filters.parse(request.query_params)
        columns = cols.TRIAL + cols.SUMMARY
        if request.accepted_renderer.format in ("csv", "parquet"):
            trials = batches.trial_table(request.user, f)
            return table_response(
                request,
                columns,
                (batches.summary_spec(f), trials),
                "summaries",
                "summaries",
                # The packed summaries: no number printed by the database.
                record_batches=lambda: packed.summary_batches(f, trials),
                csv_blocks=lambda: packed.summary_csv_blocks(f, trials),
            )
        return json_page(self, rows.summaries(request.user, f))

    @extend_schema(
        summary="The columns of the cohort exports: type, units, meaning",
        responses={200: OpenApiTypes.OBJECT},
    )
    @action(detail=False, methods=["get"], renderer_classes=[JSONRenderer])
    def dictionary(self, request):
        return Response(columns_dictionary())

    @extend_schema(
        summary="Statistics of a summaries column by group (subjects weigh equally)",
        responses={200: OpenApiTypes.OBJECT},
    )
    @action(detail=False, methods=["get"], renderer_classes=[JSONRenderer])
    def aggregate(self, request):
        group_by, statistic = aggregate_params(request, cols.STATISTICS)
        f = filters.parse(request.query_params)
        result = aggregates.summary_aggregate(request.user, f, group_by, statistic)
        return Response({"group_by": list(group_by), "statistic": statistic, "rows": result.rows})


def aggregate_params(request, statistics) -> tuple[tuple[str, ...], str]:
    p = ApiViewSet.params_of(request)
    group_by = tuple(p.words("group_by") or ())
    if not group_by:
        raise ValidationError({"group_by": [f"give one or more of {', '.join(cols.GROUPABLE)}"]})
    for name in group_by:
        if name not in cols.GROUPABLE:
            raise ValidationError(
                {
                    "group_by": [
                        f"{name!r} is no column to group by; one of {', '.join(cols.GROUPABLE)}"
                    ]
                }
            )
    statistic = p.choice("statistic", list(statistics))
    if statistic is None:
        raise ValidationError({"statistic": [f"give one of {', '.join(statistics)}"]})
    return group_by, statistic
