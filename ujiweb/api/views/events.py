"""A trial's named events (read and set), and the angle values at the events of a cohort."""

from __future__ import annotations

from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, extend_schema, extend_schema_view
from rest_framework import serializers
from rest_framework.response import Response
from rest_framework.views import APIView

from ujiweb.access.policy import Action
from ujiweb.api.views.common import ApiViewSet, StrictQuery
from ujiweb.api.views.labs import _valid
from ujiweb.api.views.summaries import FILES, FORMAT, TABLES, json_page, table_response
from ujiweb.cohort import batches, filters, rows
from ujiweb.cohort import columns as cols
from ujiweb.events import selectors as event_selectors
from ujiweb.events import services as events
from ujiweb.studies import selectors as studies


class EventsInput(serializers.Serializer):
    events = serializers.DictField(
        child=serializers.IntegerField(),
        help_text='Event name -> frame number, e.g. {"onset": 112, "contact": 240}: the '
        "trial's whole set of events (names left out are removed; {} removes all).",
    )


class EventsOutput(serializers.Serializer):
    trial = serializers.UUIDField()
    first_frame = serializers.IntegerField(allow_null=True)
    last_frame = serializers.IntegerField(allow_null=True)
    events = serializers.DictField(child=serializers.IntegerField())


def _events_body(trial) -> dict:
    span = event_selectors.capture_range(trial)
    return {
        "trial": str(trial.public_id),
        "first_frame": span[0] if span else None,
        "last_frame": span[1] if span else None,
        "events": {e.name: e.frame for e in trial.events.order_by("frame", "name")},
    }


class TrialEventsView(StrictQuery, APIView):
    """A trial's named events: frame numbers of its capture (as numbered in the file)."""

    @extend_schema(summary="The trial's named events", responses=EventsOutput)
    def get(self, request, id):
        return Response(_events_body(studies.trial_by_id(request.user, id)))

    @extend_schema(
        summary="Set the trial's named events (contributors)",
        description="A frame outside the capture is refused (422) with the capture's range.",
        request={"application/json": EventsInput},
        responses=EventsOutput,
    )
    def put(self, request, id):
        trial = studies.trial_by_id(request.user, id, Action.CONTRIBUTE)
        data = _valid(EventsInput, request.data)
        events.set_events(user=request.user, trial=trial, events=dict(data["events"]))
        return Response(_events_body(trial))


EVENT = OpenApiParameter("event", str, description="Only these events. Comma-separated list.")


@extend_schema_view(
    list=extend_schema(
        summary="Angle values at the trials' events: one row per trial x event x angle",
        responses={200: OpenApiTypes.OBJECT, **FILES},
    )
)
class EventValueViewSet(ApiViewSet):
    """The value of every angle at every named event of the trials you may read, with the
    trial's metadata; the filters and formats of the summaries."""

    http_method_names = ["get", "head", "options"]
    renderer_classes = TABLES
    query = {"list": [*filters.PARAMETERS, EVENT, FORMAT]}

    def list(self, request):
        f = filters.parse(request.query_params)
        wanted = tuple(self.params().words("event") or ())
        columns = cols.TRIAL + cols.EVENT_VALUE
        if request.accepted_renderer.format in ("csv", "parquet"):
            found = (batches.event_value_spec(f, wanted), batches.trial_table(request.user, f))
            return table_response(request, columns, found, "event_values", "event-values")
        return json_page(self, rows.event_values(request.user, f, wanted))
