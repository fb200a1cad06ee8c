"""What the API returns: labs, subjects, sessions, trials, runs, files, summaries, errors.

Objects are named by their public id (``id``, a UUID) everywhere; sequential keys never
leave the database. Lists are built from querysets the selectors scoped and annotated, so
these serializers read attributes only (no queries per row beyond what the view prefetched).
The requesting user's role in each object's lab comes from ``context["roles"]`` (lab pk ->
role), and what that role allows from the policy.
"""

from __future__ import annotations

from django.urls import reverse
from drf_spectacular.utils import extend_schema_field
from rest_framework import serializers

from kinematics.options import OPTIONS
from ujiweb.access import policy
from ujiweb.labs.models import Lab
from ujiweb.processing.models import AngleSummary, ProcessingRun, RunStatus, Verdict
from ujiweb.sharing import selectors as sharing
from ujiweb.studies.models import FEIX_GRASPS, Session, StoredFile, Subject, Trial


class Problem(serializers.Serializer):
    field = serializers.CharField(help_text="The request field, e.g. ref1, trials.0, date.")
    file = serializers.CharField(help_text="The uploaded file's name, when it is about a file.")
    message = serializers.CharField()
    overridable = serializers.BooleanField(
        required=False,
        help_text=(
            "An upload refusal of the quality checks: send override_reason to store anyway."
        ),
    )


class Error(serializers.Serializer):
    detail = serializers.CharField(help_text="What went wrong, in one sentence.")
    problems = Problem(many=True)


def _absolute(context, path: str) -> str:
    request = context.get("request")
    return request.build_absolute_uri(path) if request is not None else path


class Ref(serializers.Serializer):
    id = serializers.UUIDField(source="public_id")
    name = serializers.CharField()


class SubjectRef(serializers.Serializer):
    id = serializers.UUIDField(source="public_id")
    code = serializers.CharField()


class Permissions(serializers.Serializer):
    """What the requesting user may do to the object, by their role in its lab."""

    role = serializers.CharField(allow_null=True, help_text="Your role in the owning lab.")
    may = serializers.ListField(
        child=serializers.ChoiceField(choices=[a.value for a in policy.Action]),
        help_text="Actions allowed: view, contribute, share, delete, manage.",
    )


def _permissions(context, lab_id: int) -> dict:
    role = context.get("roles", {}).get(lab_id)
    return {"role": role, "may": policy.actions_of(role)}


class FileSerializer(serializers.ModelSerializer):
    id = serializers.UUIDField(source="public_id", read_only=True)
    name = serializers.CharField(source="original_name")
    download = serializers.SerializerMethodField()
    summary = serializers.JSONField(
        source="parse_summary", help_text="What the reader found in an upload (format, rate...)."
    )

    class Meta:
        model = StoredFile
        fields = ["id", "name", "kind", "size", "sha256", "content_type", "summary", "download"]

    def get_download(self, obj: StoredFile) -> str:
        return _absolute(self.context, reverse("api:file-detail", args=[obj.public_id]))


class LabSerializer(serializers.ModelSerializer):
    id = serializers.UUIDField(source="public_id", read_only=True)
    permissions = serializers.SerializerMethodField()

    class Meta:
        model = Lab
        fields = ["id", "name", "slug", "created_at", "permissions"]

    @extend_schema_field(Permissions)
    def get_permissions(self, obj: Lab) -> dict:
        return _permissions(self.context, obj.pk)


class SubjectSerializer(serializers.ModelSerializer):
    id = serializers.UUIDField(source="public_id", read_only=True)
    lab = Ref()
    n_sessions = serializers.IntegerField(help_text="Sessions you may read.")
    permissions = serializers.SerializerMethodField()

    class Meta:
        model = Subject
        fields = [
            "id",
            "lab",
            "code",
            "sex",
            "birth_year",
            "age_years",
            "handedness",
            "hand_length_mm",
            "hand_breadth_mm",
            "notes",
            "n_sessions",
            "created_at",
            "permissions",
        ]

    @extend_schema_field(Permissions)
    def get_permissions(self, obj: Subject) -> dict:
        return _permissions(self.context, obj.lab_id)


class Sharing(serializers.Serializer):
    visibility = serializers.CharField()
    shared_with = Ref(
        many=True, allow_null=True, help_text="Shown to the owning lab's members only."
    )
    consortium = Ref(allow_null=True)
    embargo_until = serializers.DateField(allow_null=True)
    release_to = serializers.CharField(allow_null=True)


_OPTION_OUTPUTS = {  # by kinematics.options.Option.kind
    "choice": lambda o: serializers.CharField(help_text=o.help),
    "frames": lambda o: serializers.IntegerField(help_text=o.help),
    "hertz": lambda o: serializers.FloatField(allow_null=True, help_text=o.help),
    "name": lambda o: serializers.CharField(help_text=o.help),
}
#: A session's processing options, named as the options are (kinematics.options).
Options = type(
    "Options", (serializers.Serializer,), {o.name: _OPTION_OUTPUTS[o.kind](o) for o in OPTIONS}
)


class RunBrief(serializers.Serializer):
    id = serializers.UUIDField()
    status = serializers.ChoiceField(choices=RunStatus.choices)
    progress = serializers.FloatField()
    stage = serializers.CharField()
    verdict = serializers.ChoiceField(choices=Verdict.choices, allow_null=True)


class Quality(serializers.Serializer):
    verdict = serializers.ChoiceField(
        choices=Verdict.choices, allow_null=True, help_text="pass, warn or fail (docs/quality.md)."
    )
    reasons = serializers.ListField(child=serializers.CharField())
    run = serializers.UUIDField(help_text="The run whose results are shown.")


class StoredAnyway(serializers.Serializer):
    reason = serializers.CharField()
    by = serializers.CharField(allow_null=True)
    at = serializers.DateTimeField()
    problems = Problem(many=True)


class TrialBrief(serializers.ModelSerializer):
    id = serializers.UUIDField(source="public_id", read_only=True)
    file = FileSerializer()

    class Meta:
        model = Trial
        fields = ["id", "position", "label", "grasp_type", "object_name", "repetition", "file"]


class SessionSerializer(serializers.ModelSerializer):
    id = serializers.UUIDField(source="public_id", read_only=True)
    lab = serializers.SerializerMethodField()
    subject = SubjectRef()
    options = serializers.SerializerMethodField()
    sharing = serializers.SerializerMethodField()
    n_trials = serializers.IntegerField()
    latest_run = serializers.SerializerMethodField()
    quality = serializers.SerializerMethodField()
    stored_anyway = serializers.SerializerMethodField()
    permissions = serializers.SerializerMethodField()

    class Meta:
        model = Session
        fields = [
            "id",
            "lab",
            "subject",
            "date",
            "protocol",
            "notes",
            "options",
            "sharing",
            "n_trials",
            "latest_run",
            "quality",
            "stored_anyway",
            "created_at",
            "permissions",
        ]

    @extend_schema_field(Ref)
    def get_lab(self, obj: Session) -> dict:
        return Ref(obj.subject.lab).data

    @extend_schema_field(Options)
    def get_options(self, obj: Session) -> dict:
        return {o.name: getattr(obj, o.name) for o in OPTIONS}

    @extend_schema_field(Sharing)
    def get_sharing(self, obj: Session) -> dict:
        shown = sharing.shared_with_shown(
            obj, self.context.get("roles", {}).get(obj.subject.lab_id)
        )
        return {
            "visibility": obj.visibility,
            "shared_with": None if shown is None else Ref(shown, many=True).data,
            "consortium": Ref(obj.consortium).data if obj.consortium_id else None,
            "embargo_until": obj.embargo_until,
            "release_to": obj.release_to or None,
        }

    @extend_schema_field(RunBrief(allow_null=True))
    def get_latest_run(self, obj: Session) -> dict | None:
        return obj.latest_run  # set by processing.selectors.attach_latest_runs

    @extend_schema_field(Quality(allow_null=True))
    def get_quality(self, obj: Session) -> dict | None:
        return obj.quality  # set by processing.selectors.attach_latest_runs

    @extend_schema_field(StoredAnyway(allow_null=True))
    def get_stored_anyway(self, obj: Session) -> dict | None:
        if not obj.override_reason:
            return None
        return {
            "reason": obj.override_reason,
            "by": obj.override_by.get_username() if obj.override_by_id else None,
            "at": obj.override_at,
            "problems": obj.override_problems,
        }

    @extend_schema_field(Permissions)
    def get_permissions(self, obj: Session) -> dict:
        return _permissions(self.context, obj.subject.lab_id)


class SessionDetailSerializer(SessionSerializer):
    ref1 = FileSerializer()
    ref2 = FileSerializer()
    trials = serializers.SerializerMethodField()

    class Meta(SessionSerializer.Meta):
        fields = SessionSerializer.Meta.fields + ["ref1", "ref2", "trials"]

    @extend_schema_field(TrialBrief(many=True))
    def get_trials(self, obj: Session) -> list:
        return TrialBrief(self.context["trials"], many=True, context=self.context).data


class ResultBrief(serializers.Serializer):
    id = serializers.UUIDField()
    run = serializers.UUIDField()
    n_frames = serializers.IntegerField()
    rate_hz = serializers.FloatField()
    verdict = serializers.ChoiceField(
        choices=Verdict.choices, allow_null=True, help_text="pass, warn or fail (docs/quality.md)."
    )
    reasons = serializers.ListField(child=serializers.CharField())


class TrialSerializer(serializers.ModelSerializer):
    id = serializers.UUIDField(source="public_id", read_only=True)
    session = serializers.UUIDField(source="session.public_id")
    subject = SubjectRef(source="session.subject")
    lab = Ref(source="session.subject.lab")
    grasp_name = serializers.SerializerMethodField()
    file = FileSerializer()
    result = serializers.SerializerMethodField(help_text="The newest succeeded run's result.")

    class Meta:
        model = Trial
        fields = [
            "id",
            "session",
            "subject",
            "lab",
            "position",
            "label",
            "grasp_type",
            "grasp_name",
            "object_name",
            "repetition",
            "event_frame",
            "file",
            "result",
        ]

    def get_grasp_name(self, obj: Trial) -> str | None:
        return FEIX_GRASPS.get(obj.grasp_type)

    @extend_schema_field(ResultBrief(allow_null=True))
    def get_result(self, obj: Trial) -> dict | None:
        return obj.latest_result  # set by processing.selectors.attach_latest_results


class TrialResultBrief(serializers.Serializer):
    id = serializers.UUIDField(source="public_id")
    trial = serializers.UUIDField(source="trial.public_id")
    name = serializers.CharField()
    n_frames = serializers.IntegerField()
    rate_hz = serializers.FloatField()
    first_frame = serializers.IntegerField()
    verdict = serializers.CharField()


class RunSerializer(serializers.ModelSerializer):
    id = serializers.UUIDField(source="public_id", read_only=True)
    session = serializers.UUIDField(source="session.public_id")
    finished = serializers.SerializerMethodField()
    model = FileSerializer(source="model_file", allow_null=True)
    report = FileSerializer(allow_null=True)

    class Meta:
        model = ProcessingRun
        fields = [
            "id",
            "session",
            "status",
            "progress",
            "stage",
            "error",
            "verdict",
            "verdict_reasons",
            "attempts",
            "finished",
            "parameters",
            "code_version",
            "input_checksums",
            "timings",
            "created_at",
            "started_at",
            "finished_at",
            "model",
            "report",
        ]

    def get_finished(self, obj: ProcessingRun) -> bool:
        return obj.status in (RunStatus.SUCCEEDED, RunStatus.FAILED)


class RunDetailSerializer(RunSerializer):
    results = serializers.SerializerMethodField()

    class Meta(RunSerializer.Meta):
        fields = RunSerializer.Meta.fields + ["results"]

    @extend_schema_field(TrialResultBrief(many=True))
    def get_results(self, obj: ProcessingRun) -> list:
        return TrialResultBrief(self.context["results"], many=True).data


class SummarySerializer(serializers.ModelSerializer):
    class Meta:
        model = AngleSummary
        fields = list(AngleSummary.SHOWN_FIELDS)


class TrialSummary(serializers.Serializer):
    result = serializers.UUIDField()
    trial = serializers.UUIDField()
    run = serializers.UUIDField()
    n_frames = serializers.IntegerField()
    rate_hz = serializers.FloatField()
    angles = SummarySerializer(many=True)


class AngleSeries(serializers.Serializer):
    values = serializers.ListField(
        child=serializers.FloatField(allow_null=True), help_text="Degrees; null when missing."
    )
    filled = serializers.ListField(
        child=serializers.BooleanField(), help_text="True where a gap-filled marker was used."
    )


class AngleTimeSeries(serializers.Serializer):
    """The schema of the angle export (the body is built by ``processing.series.formats``)."""

    result = serializers.UUIDField()
    trial = serializers.UUIDField()
    run = serializers.UUIDField()
    rate_hz = serializers.FloatField()
    first_frame = serializers.IntegerField()
    n_frames = serializers.IntegerField()
    frames = serializers.ListField(child=serializers.IntegerField())
    time = serializers.ListField(child=serializers.FloatField(), help_text="Seconds.")
    angles = serializers.DictField(child=AngleSeries())


class DeletionSerializer(serializers.Serializer):
    detail = serializers.CharField()
    sessions = serializers.IntegerField()
    trials = serializers.IntegerField()
    runs = serializers.IntegerField()
    results = serializers.IntegerField()
    files = serializers.IntegerField()
    bytes = serializers.IntegerField()


class MeSerializer(serializers.Serializer):
    username = serializers.CharField()
    labs = LabSerializer(many=True)
