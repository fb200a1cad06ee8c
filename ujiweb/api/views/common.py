"""What the API views share: the base view set, file responses, renderers."""

from __future__ import annotations

from collections.abc import Sequence

from django.http import FileResponse
from drf_spectacular.utils import OpenApiParameter
from rest_framework import viewsets
from rest_framework.negotiation import BaseContentNegotiation
from rest_framework.renderers import BaseRenderer, JSONRenderer

from ujiweb.api.params import Params, refuse_unknown
from ujiweb.labs import selectors as labs
from ujiweb.processing import downloads

#: Route ids: a UUID, or anything else that the selectors will report as missing (404).
ID = "id"
#: The pagination's query parameters, accepted by every paginated list.
PAGE = ("page", "page_size")


class StrictQuery:
    # Every query parameter of a request must be one the action documents (``query``, by
    # action name; the schema reads the same lists, see ujiweb.api.schema); paginated
    # actions (``paginated``) also take PAGE. Anything else is a 400 naming it.

    query: dict[str, Sequence[OpenApiParameter]] = {}
    paginated: Sequence[str] = ("list",)

    def accepted_query(self, action: str | None) -> list[str]:
        names = [p.name for p in self.query.get(action or "", ())]
        return names + list(PAGE) if action in self.paginated else names

    def initial(self, request, *args, **kwargs):
        super().initial(request, *args, **kwargs)  # type: ignore[misc]
        action = getattr(self, "action", None) or request.method.lower()
        refuse_unknown(request.query_params, self.accepted_query(action))


class ApiViewSet(StrictQuery, viewsets.GenericViewSet):
    # Objects are looked up by their public id in the ``id`` URL argument, through a
    # selector (never ``get_object``'s unscoped query); the serializers get the user's roles.
    # (A comment, not a docstring: the schema shows the view sets' docstrings to API users.)

    lookup_field = "public_id"
    lookup_url_kwarg = ID
    http_method_names = ["get", "post", "patch", "delete", "head", "options"]

    def get_serializer_context(self):
        context = super().get_serializer_context()
        context["roles"] = labs.roles_of(self.request.user)
        return context

    def params(self) -> Params:
        return Params(self.request)

    @staticmethod
    def params_of(request) -> Params:
        return Params(request)

    def page(self, queryset, serializer_class, attach=None):
        """A paginated response of ``queryset`` serialized by ``serializer_class``;
        ``attach(rows)`` adds what the serializer needs to the page's rows only."""
        rows = list(self.paginate_queryset(queryset))
        if attach is not None:
            attach(rows)
        data = serializer_class(rows, many=True, context=self.get_serializer_context()).data
        return self.get_paginated_response(data)


class CSVRenderer(BaseRenderer):
    """``text/csv`` (``?format=csv``); the views build the text, errors are JSON anyway."""

    media_type = "text/csv"
    format = "csv"
    charset = "utf-8"

    def render(self, data, accepted_media_type=None, renderer_context=None):
        return data if isinstance(data, bytes) else str(data).encode()


class FileRenderer(BaseRenderer):
    """Any file; the views answer with the file itself."""

    media_type = "*/*"
    format = "file"
    charset = None

    def render(self, data, accepted_media_type=None, renderer_context=None):
        return data


class FileNegotiation(BaseContentNegotiation):
    """A download is the file whatever the Accept header says (no 406 for ``Accept: */json``)."""

    def select_parser(self, request, parsers):
        return parsers[0]

    def select_renderer(self, request, renderers, format_suffix=None):
        return renderers[0], renderers[0].media_type


DOWNLOAD = {
    "renderer_classes": [FileRenderer, JSONRenderer],
    "content_negotiation_class": FileNegotiation,
}


def file_response(request, stored, *, content_type: str | None = None) -> FileResponse:
    """The bytes of a stored file as an attachment, recorded in the audit log."""
    return downloads.file_download(request.user, stored, via="api", content_type=content_type)


def bundle_response(request, run) -> FileResponse:
    """A run's zip bundle as an attachment, recorded in the audit log."""
    return downloads.bundle_download(request.user, run, via="api")
