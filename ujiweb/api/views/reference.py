"""What the cohort queries refer to: the angle dictionary and the caller's consortia."""

from __future__ import annotations

from drf_spectacular.utils import OpenApiParameter, extend_schema, extend_schema_view
from rest_framework import serializers
from rest_framework.response import Response

from kinematics import angles
from ujiweb.api.views.common import ApiViewSet
from ujiweb.cohort import dictionary
from ujiweb.sharing import selectors


class AngleSerializer(serializers.Serializer):
    name = serializers.CharField(help_text="Column name in every export, .mot and CSV.")
    label = serializers.CharField()
    group = serializers.ChoiceField(choices=list(angles.GROUPS))
    joint = serializers.CharField()
    axis = serializers.CharField(help_text="Z, X or Y (hand); Vicon output and component (arm).")
    units = serializers.CharField()
    positive = serializers.CharField(help_text="What a positive value means.")
    reference = serializers.ChoiceField(choices=["Ref1", "Ref2", "none"])
    uji25 = serializers.BooleanField(help_text="One of the model's 25 anatomical angles.")
    opensim_coordinate = serializers.CharField(
        allow_null=True, help_text="The coordinate of the OpenSim model; null if none."
    )


class LabBrief(serializers.Serializer):
    id = serializers.UUIDField(source="public_id")
    name = serializers.CharField()


class ConsortiumSerializer(serializers.Serializer):
    id = serializers.UUIDField(source="public_id")
    name = serializers.CharField()
    slug = serializers.CharField()
    labs = LabBrief(many=True, source="labs.all")


ANGLE_FILTERS = [
    OpenApiParameter("group", str, enum=list(angles.GROUPS)),
    OpenApiParameter("uji25", bool, description="true: the model's 25 anatomical angles."),
]


@extend_schema_view(list=extend_schema(summary="The angle dictionary"))
class AngleViewSet(ApiViewSet):
    """Every angle the exports name: label, group, joint, axis, units, what a positive value
    means, its reference posture, whether it is one of the model's 25 anatomical angles,
    and its OpenSim coordinate. One list, not paginated."""

    serializer_class = AngleSerializer
    http_method_names = ["get", "head", "options"]
    query = {"list": ANGLE_FILTERS}
    paginated = ()
    pagination_class = None

    def list(self, request):
        p = self.params()
        rows = list(dictionary.records())
        if (group := p.choice("group", list(angles.GROUPS))) is not None:
            rows = [r for r in rows if r["group"] == group]
        if (uji25 := p.boolean("uji25")) is not None:
            rows = [r for r in rows if r["uji25"] is uji25]
        return Response(AngleSerializer(rows, many=True).data)


@extend_schema_view(list=extend_schema(summary="The consortia of your labs"))
class ConsortiumViewSet(ApiViewSet):
    """The consortia one of your labs belongs to, with their labs: the id to give when
    sharing a session with a consortium."""

    serializer_class = ConsortiumSerializer
    http_method_names = ["get", "head", "options"]

    def get_queryset(self):
        return selectors.consortia_of(self.request.user)

    def list(self, request):
        return self.page(self.get_queryset(), ConsortiumSerializer)
