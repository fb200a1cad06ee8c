"""Datasets: list, create, edit, freeze a version, versions, their files (built by a worker)."""

from __future__ import annotations

from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, extend_schema, extend_schema_view
from rest_framework import serializers, status
from rest_framework.decorators import action
from rest_framework.response import Response

from ujiweb.access.policy import Action
from ujiweb.api.views.common import DOWNLOAD, ApiViewSet
from ujiweb.datasets import downloads, selectors, services
from ujiweb.datasets.formats import citation_text
from ujiweb.datasets.models import Licence
from ujiweb.labs import selectors as labs

FILTERS = [OpenApiParameter("lab", OpenApiTypes.UUID, description="Only this lab's datasets.")]
NUMBER = r"versions/(?P<number>[0-9]{1,9})"


class AuthorInput(serializers.Serializer):
    name = serializers.CharField()
    affiliation = serializers.CharField(required=False, allow_blank=True)
    orcid = serializers.CharField(
        required=False, allow_blank=True, help_text="ORCID iD, e.g. 0000-0002-1825-0097."
    )


class DatasetInput(serializers.Serializer):
    lab = serializers.UUIDField(help_text="The lab the dataset belongs to (you manage it).")
    title = serializers.CharField()
    description = serializers.CharField()
    authors = AuthorInput(many=True)
    licence = serializers.ChoiceField(choices=Licence.values)
    how_to_cite = serializers.CharField(required=False, allow_blank=True)
    funding = serializers.CharField(required=False, allow_blank=True, help_text="One per line.")
    ethics = serializers.CharField(required=False, allow_blank=True)
    keywords = serializers.ListField(child=serializers.CharField(), required=False)
    doi = serializers.CharField(required=False, allow_blank=True, help_text="10.xxxx/...")
    query = serializers.CharField(
        required=False,
        allow_blank=True,
        help_text="The cohort query: the filters of /api/v1/summaries/ as a query string.",
    )


class DatasetUpdate(DatasetInput):
    """What the dataset cites (``PATCH``: a field left out keeps its value)."""

    lab = None
    query = None


def dataset_body(dataset, user) -> dict:
    versions = list(selectors.versions_of_dataset(user, dataset))
    return {
        "id": str(dataset.public_id),
        "lab": {"id": str(dataset.lab.public_id), "name": dataset.lab.name},
        "title": dataset.title,
        "description": dataset.description,
        "authors": dataset.authors,
        "licence": dataset.licence,
        "how_to_cite": dataset.how_to_cite,
        "funding": dataset.funding,
        "ethics": dataset.ethics,
        "keywords": dataset.keywords,
        "doi": dataset.doi or None,
        "query": dataset.query,
        "created_at": dataset.created_at.isoformat(),
        "versions": [{"number": v.number, "id": str(v.public_id)} for v in versions],
    }


def version_body(version, user) -> dict:
    facts = selectors.facts_of(version)
    withdrawal = selectors.withdrawal_of(version)
    body = {
        "id": str(version.public_id),
        "dataset": str(version.dataset.public_id),
        "number": version.number,
        "frozen_at": version.frozen_at.isoformat(),
        "query": version.query,
        "code_version": version.code_version,
        # What the version cited when it was frozen, not the dataset's later edits.
        "title": version.cited.title,
        "citation": citation_text(version.cited, facts),
        "doi": version.cited.doi or None,
        "licence": version.cited.licence,
        "contributing_labs": list(facts.labs),
        "counts": selectors.counts_of(version).as_dict(),
        "withdrawn": {
            "sessions": withdrawal.sessions,
            "trials": withdrawal.trials,
            "last_date": withdrawal.last_date or None,
            "notice": withdrawal.notice or None,
        },
        "build": selectors.build_progress(user, version),
        "changes_from_previous": None,
    }
    previous = (
        selectors.versions_of_dataset(user, version.dataset)
        .filter(number__lt=version.number)
        .last()
    )
    if previous is not None:
        body["changes_from_previous"] = {
            "from": previous.number,
            **selectors.diff(previous, version).as_dict(),
        }
    return body


@extend_schema_view(
    list=extend_schema(summary="Datasets you may read"),
    retrieve=extend_schema(summary="One dataset, with the versions you may read"),
    create=extend_schema(
        summary="Create a dataset from a cohort query (the lab's managers)",
        request={"application/json": DatasetInput},
        responses={201: OpenApiTypes.OBJECT},
    ),
    partial_update=extend_schema(
        summary="Edit what a dataset cites (the lab's managers); frozen versions keep theirs",
        description="Any of title, description, authors, licence, how_to_cite, funding, "
        "ethics, keywords and doi; the fields left out keep their values, the query and the "
        "lab cannot change (422). The dataset and the versions frozen from now on show the "
        "edit; every version frozen before keeps what it was frozen with, in its files "
        "(datacite.json, CITATION.cff, README.txt, bids.zip) and on its page. The lab's "
        "activity log records what changed.",
        request={"application/json": DatasetUpdate},
        responses={200: OpenApiTypes.OBJECT},
    ),
)
class DatasetViewSet(ApiViewSet):
    """Citable datasets: a lab's cohort query with a title, authors, a licence and a
    citation, frozen into numbered versions whose trials and runs never change. A version
    is read by exactly those who read every session in it. Its files (the cohort exports as
    CSV and Parquet, the dictionaries, datacite.json, CITATION.cff, the Motion-BIDS tree,
    the OpenSim bundles and manifest.tsv with every file's size and SHA-256) are built by a
    worker: POST .../build/, poll .../versions/{number}/ until build.status is ready."""

    http_method_names = ["get", "post", "patch", "head", "options"]
    serializer_class = DatasetInput  # what OPTIONS describes
    query = {"list": FILTERS}

    def list(self, request):
        qs = selectors.readable_datasets(request.user)
        if (lab := self.params().uuid("lab")) is not None:
            qs = qs.filter(lab__public_id=lab)
        rows = list(self.paginate_queryset(qs))
        return self.get_paginated_response([dataset_body(d, request.user) for d in rows])

    def retrieve(self, request, id):
        dataset = selectors.dataset_by_id(request.user, id)
        return Response(dataset_body(dataset, request.user))

    def create(self, request):
        parsed = DatasetInput(data=request.data)
        parsed.is_valid(raise_exception=True)
        lab = labs.lab_by_id(request.user, parsed.validated_data["lab"])
        data = {k: v for k, v in request.data.items() if k != "lab"}
        dataset = services.create_dataset(user=request.user, lab=lab, data=data, via="api")
        return Response(dataset_body(dataset, request.user), status=status.HTTP_201_CREATED)

    def partial_update(self, request, id):
        dataset = selectors.dataset_by_id(request.user, id, Action.PUBLISH)
        DatasetUpdate(data=request.data, partial=True).is_valid(raise_exception=True)
        data = dict(request.data.items())
        dataset = services.update_dataset(user=request.user, dataset=dataset, data=data, via="api")
        return Response(dataset_body(dataset, request.user))

    @extend_schema(
        summary="Freeze the query into the next version (the lab's managers)",
        request=None,
        responses={201: OpenApiTypes.OBJECT},
    )
    @action(detail=True, methods=["post"])
    def freeze(self, request, id):
        dataset = selectors.dataset_by_id(request.user, id, Action.PUBLISH)
        version = services.freeze(user=request.user, dataset=dataset, via="api")
        return Response(version_body(version, request.user), status=status.HTTP_201_CREATED)

    @extend_schema(summary="The versions you may read", responses={200: OpenApiTypes.OBJECT})
    @action(detail=True, methods=["get"])
    def versions(self, request, id):
        dataset = selectors.dataset_by_id(request.user, id)
        found = selectors.versions_of_dataset(request.user, dataset)
        return Response({"results": [version_body(v, request.user) for v in found]})

    def _version(self, request, id, number):
        dataset = selectors.dataset_by_id(request.user, id)
        return selectors.version_of_dataset(request.user, dataset, int(number))

    @extend_schema(
        summary="One version: citation, counts, withdrawals, build status, changes",
        responses={200: OpenApiTypes.OBJECT},
    )
    @action(detail=True, methods=["get"], url_path=NUMBER, url_name="version")
    def version(self, request, id, number):
        return Response(version_body(self._version(request, id, number), request.user))

    @extend_schema(
        summary="Build the version's files (kept once built)",
        request=None,
        responses={202: OpenApiTypes.OBJECT},
    )
    @action(detail=True, methods=["post"], url_path=f"{NUMBER}/build", url_name="version-build")
    def build(self, request, id, number):
        version = services.request_build(
            user=request.user, version=self._version(request, id, number)
        )
        return Response(
            selectors.build_progress(request.user, version), status=status.HTTP_202_ACCEPTED
        )

    @extend_schema(
        summary="The version's files: path, size (bytes), SHA-256, address",
        responses={200: OpenApiTypes.OBJECT},
    )
    @action(detail=True, methods=["get"], url_path=f"{NUMBER}/files", url_name="version-files")
    def files(self, request, id, number):
        version = self._version(request, id, number)
        base = request.build_absolute_uri()
        rows = [
            {"path": f.path, "size": f.size, "sha256": f.sha256, "url": f"{base}{f.path}"}
            for f in selectors.files_of_version(request.user, version)
        ]
        return Response({"build": selectors.build_progress(request.user, version), "files": rows})

    @extend_schema(
        summary="Download one file of the version",
        responses={(200, "*/*"): OpenApiTypes.BINARY},
    )
    def file(self, request, id, number, path):
        version = self._version(request, id, number)
        return downloads.file_download(request.user, version, path, via="api")


#: ``.../versions/{number}/files/{path}``: the path keeps its slashes and dots (no trailing
#: slash of the router's), so a file is addressed by its name in manifest.tsv.
file_view = DatasetViewSet.as_view({"get": "file"}, **DOWNLOAD)
