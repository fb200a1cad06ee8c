"""Subjects: the caller's labs' and those with a session shared with the caller."""

from __future__ import annotations

from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, extend_schema, extend_schema_view
from rest_framework import status
from rest_framework.response import Response

from ujiweb.access.policy import Action
from ujiweb.api import inputs
from ujiweb.api.serializers import DeletionSerializer, SubjectSerializer
from ujiweb.api.views.common import ApiViewSet
from ujiweb.api.views.labs import _valid
from ujiweb.labs import selectors as labs
from ujiweb.studies import deletion, selectors, services
from ujiweb.studies.models import Handedness, Sex

FILTERS = [
    OpenApiParameter("lab", OpenApiTypes.UUID, description="Only this lab's subjects (its id)."),
    OpenApiParameter("code", str, description="The subject with this code (exact)."),
    OpenApiParameter("sex", str, enum=Sex.values),
    OpenApiParameter("handedness", str, enum=Handedness.values),
]


def deletion_body(plan) -> dict:
    return {
        "detail": f"Deleted {plan.object_type} {plan.label} for good: {plan.sentence()} "
        "removed from the database and the file storage.",
        **{
            k: getattr(plan, k) for k in ("sessions", "trials", "runs", "results", "files", "bytes")
        },
    }


@extend_schema_view(
    list=extend_schema(summary="Subjects you may read"),
    retrieve=extend_schema(summary="One subject"),
    create=extend_schema(
        summary="Create a subject (contributors)",
        request={"application/json": inputs.SubjectInput},
        responses={201: SubjectSerializer},
    ),
    partial_update=extend_schema(
        summary="Change a subject's fields (contributors)",
        request={"application/json": inputs.SubjectUpdate},
    ),
    destroy=extend_schema(
        summary="Delete a subject, its sessions, results and files (managers)",
        responses={200: DeletionSerializer},
    ),
)
class SubjectViewSet(ApiViewSet):
    """Pseudonymous subjects: your labs' and those with a session shared with you.
    n_sessions counts the sessions you may read."""

    serializer_class = SubjectSerializer
    query = {"list": FILTERS}

    def get_queryset(self):
        return selectors.readable_subjects(self.request.user)

    def list(self, request):
        p = self.params()
        qs = self.get_queryset()
        if (lab := p.uuid("lab")) is not None:
            qs = qs.filter(lab__public_id=lab)
        if (code := p.text("code", 200)) is not None:
            qs = qs.filter(code=code)
        if (sex := p.choice("sex", Sex.values)) is not None:
            qs = qs.filter(sex=sex)
        if (hand := p.choice("handedness", Handedness.values)) is not None:
            qs = qs.filter(handedness=hand)
        return self.page(qs, SubjectSerializer)

    def _one(self, id, action=Action.VIEW):
        selectors.subject_by_id(self.request.user, id, action)
        return self.get_queryset().get(public_id=id)  # with its session count

    def retrieve(self, request, id):
        subject = self._one(id)
        return Response(SubjectSerializer(subject, context=self.get_serializer_context()).data)

    def create(self, request):
        parsed = inputs.SubjectInput(data=request.data)
        parsed.is_valid(raise_exception=True)
        lab = labs.lab_by_id(request.user, parsed.validated_data["lab"])
        subject = services.create_subject(user=request.user, lab=lab, spec=parsed.spec())
        body = SubjectSerializer(
            self._one(subject.public_id), context=self.get_serializer_context()
        )
        return Response(body.data, status=status.HTTP_201_CREATED)

    def partial_update(self, request, id):
        subject = selectors.subject_by_id(request.user, id, Action.CONTRIBUTE)
        changes = _valid(inputs.SubjectUpdate, request.data)
        services.update_subject(user=request.user, subject=subject, **changes)
        return self.retrieve(request, id)

    def destroy(self, request, id):
        subject = selectors.subject_by_id(request.user, id, Action.DELETE)
        plan = deletion.delete_subject(user=request.user, subject=subject, via="api")
        return Response(deletion_body(plan))
