"""Labs (the caller's) and ``/me/``."""

from __future__ import annotations

from drf_spectacular.utils import extend_schema, extend_schema_view
from rest_framework import status
from rest_framework.exceptions import ValidationError
from rest_framework.response import Response
from rest_framework.views import APIView

from ujiweb.api import inputs
from ujiweb.api.serializers import LabSerializer, MeSerializer
from ujiweb.api.views.common import ApiViewSet, StrictQuery
from ujiweb.labs import selectors, services


@extend_schema_view(
    list=extend_schema(summary="The labs you belong to"),
    retrieve=extend_schema(summary="One of your labs"),
    create=extend_schema(
        summary="Create a lab (administrators); you become its manager",
        request={"application/json": inputs.LabInput},
        responses={201: LabSerializer},
    ),
    partial_update=extend_schema(
        summary="Rename a lab (its managers)",
        request={"application/json": inputs.LabUpdate},
        responses={200: LabSerializer},
    ),
)
class LabViewSet(ApiViewSet):
    """The labs you belong to, with your role in each. Labs are created by the
    administrators; a lab's managers rename it and manage its members in the browser."""

    serializer_class = LabSerializer

    def get_queryset(self):
        return selectors.labs_allowing(self.request.user)

    def list(self, request):
        return self.page(self.get_queryset(), LabSerializer)

    def retrieve(self, request, id):
        lab = selectors.lab_by_id(request.user, id)
        return Response(LabSerializer(lab, context=self.get_serializer_context()).data)

    def create(self, request):
        data = _valid(inputs.LabInput, request.data)
        try:
            lab = services.open_lab(user=request.user, name=data["name"], slug=data.get("slug"))
        except services.LabNameTaken as taken:
            raise ValidationError({"name": [str(taken)]}) from None
        body = LabSerializer(lab, context=self.get_serializer_context()).data
        return Response(body, status=status.HTTP_201_CREATED)

    def partial_update(self, request, id):
        lab = selectors.lab_by_id(request.user, id)
        data = _valid(inputs.LabUpdate, request.data)
        try:
            services.rename_lab(user=request.user, lab=lab, name=data["name"])
        except services.LabNameTaken as taken:
            raise ValidationError({"name": [str(taken)]}) from None
        return Response(LabSerializer(lab, context=self.get_serializer_context()).data)


def _valid(serializer_class, data, **kwargs) -> dict:
    serializer = serializer_class(data=data, **kwargs)
    serializer.is_valid(raise_exception=True)
    return serializer.validated_data


class MeView(StrictQuery, APIView):
    @extend_schema(summary="Who the token or login is, and their labs", responses=MeSerializer)
    def get(self, request):
        roles = selectors.roles_of(request.user)
        data = {
            "username": request.user.get_username(),
            "labs": selectors.labs_allowing(request.user),
        }
        return Response(MeSerializer(data, context={"request": request, "roles": roles}).data)
