"""What a lab captures: subjects, sessions (one subject, one day), trials and their files.

A subject is pseudonymous: a code unique within its lab, never a name. A session holds the
two static references (Ref1, Ref2) and the processing options its runs start from; a trial
is one task capture of the session. Every uploaded or computed file is a :class:`StoredFile`,
kept byte for byte in the storage backend with its size and SHA-256.

Besides ``LAB_LOOKUP`` (the path to the owning lab), each model that lives under a session
names the path to it in ``SESSION_LOOKUP``: the access policy lets a user read an object of
another lab when the session it belongs to is shared with them.

Sharing
-------
Who besides its own lab may read a session: visibility, consortia and embargoes.

Every session has a *visibility*. ``private`` (the default): only the members of the lab that
owns it. ``labs``: also every member of the labs it is shared with. ``consortium``: also every
member of the labs of one named consortium. ``public``: every signed-in user of the database.

A private or lab-shared session may carry an *embargo*: from the embargo date on (the day
itself included, in the server's time zone) it is read as if its visibility were
``release_to`` (the consortium or the public), with nothing to do on that day. The fields
live on :class:`Session` and are set by ``sharing.services.set_visibility``; what they allow
is decided in :mod:`ujiweb.access.policy` only. Sharing only ever grants reading:
uploading, reprocessing, sharing and deleting stay with the owning lab's roles.
"""

from __future__ import annotations

import uuid
from pathlib import PurePath

from django.conf import settings
from django.db import models

from kinematics import options
from kinematics.options import ProcessOptions
from ujiweb.labs.models import Consortium, Lab


class Sex(models.TextChoices):
    FEMALE = "female", "Female"
    MALE = "male", "Male"
    OTHER = "other", "Other"
    UNSPECIFIED = "unspecified", "Not recorded"


class Handedness(models.TextChoices):
    RIGHT = "right", "Right-handed"
    LEFT = "left", "Left-handed"
    AMBIDEXTROUS = "ambidextrous", "Ambidextrous"
    UNSPECIFIED = "unspecified", "Not recorded"


class Visibility(models.TextChoices):
    PRIVATE = "private", "Private to its lab"
    LABS = "labs", "Shared with chosen labs"
    CONSORTIUM = "consortium", "Shared with a consortium"
    PUBLIC = "public", "Public (every signed-in user)"


class Release(models.TextChoices):
    """What an embargoed session becomes on its embargo date."""

    CONSORTIUM = "consortium", "The consortium"
    PUBLIC = "public", "The public"


class FileKind(models.TextChoices):
    UPLOAD = "upload", "Uploaded capture"
    ANGLES = "angles", "Angle table (binary)"
    ANGLES_CSV = "angles_csv", "Angle table (CSV)"
    MOT = "mot", "OpenSim motion (.mot)"
    TRC = "trc", "Markers (.trc)"
    MODEL = "model", "OpenSim model (.osim)"
    REPORT = "report", "QC report (JSON)"


#: The grasp types of the Feix et al. (2016) GRASP taxonomy, by number.
FEIX_GRASPS: dict[int, str] = {
    1: "Large diameter",
    2: "Small diameter",
    3: "Medium wrap",
    4: "Adducted thumb",
    5: "Light tool",
    6: "Prismatic 4 finger",
    7: "Prismatic 3 finger",
    8: "Prismatic 2 finger",
    9: "Palmar pinch",
    10: "Power disk",
    11: "Power sphere",
    12: "Precision disk",
    13: "Precision sphere",
    14: "Tripod",
    15: "Fixed hook",
    16: "Lateral",
    17: "Index finger extension",
    18: "Extension type",
    19: "Distal type",
    20: "Writing tripod",
    21: "Tripod variation",
    22: "Parallel extension",
    23: "Adduction grip",
    24: "Tip pinch",
    25: "Lateral tripod",
    26: "Sphere 4 finger",
    27: "Quadpod",
    28: "Sphere 3 finger",
    29: "Stick",
    30: "Palmar",
    31: "Ring",
    32: "Ventral",
    33: "Inferior pincer",
}
FEIX_CHOICES = [(n, f"{n}. {label}") for n, label in FEIX_GRASPS.items()]


class StoredFile(models.Model):
    """One file in the storage backend, exactly as received or as computed."""

    LAB_LOOKUP = "lab"
    SESSION_LOOKUP = "session"

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    lab = models.ForeignKey(Lab, on_delete=models.PROTECT, related_name="files")
    # The session the file was uploaded to or computed for: what sharing and deletion follow.
    # Every upload and result has one; SET_NULL only so that a session's rows can be deleted
    # before its files (the deletion service removes both).
    session = models.ForeignKey(
        "Session", null=True, blank=True, on_delete=models.SET_NULL, related_name="files"
    )
    kind = models.CharField(max_length=16, choices=FileKind.choices)
    file = models.FileField(max_length=500)
    original_name = models.CharField(max_length=255)
    size = models.BigIntegerField()
    sha256 = models.CharField(max_length=64)
    content_type = models.CharField(max_length=100, default="application/octet-stream")
    # What the kinematics reader found: format, rate, frames, units, marker names...
    parse_summary = models.JSONField(default=dict, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    created_by = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )

    class Meta:
        indexes = [models.Index(fields=["lab", "sha256"])]
        constraints = [
            models.CheckConstraint(condition=models.Q(size__gte=0), name="storedfile_size_gte_0"),
            models.CheckConstraint(
                condition=models.Q(kind__in=FileKind.values), name="storedfile_kind_valid"
            ),
        ]

    def __str__(self) -> str:
        return self.original_name


class Subject(models.Model):
    """A pseudonymous participant of one lab (the seed paper's Table 1 fields).

    Another lab's user reads a subject when they may read one of its sessions.
    """

    LAB_LOOKUP = "lab"
    SESSION_LOOKUP = "sessions"

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    lab = models.ForeignKey(Lab, on_delete=models.CASCADE, related_name="subjects")
    code = models.CharField(max_length=64, help_text="Pseudonymous code, unique in the lab.")
    sex = models.CharField(max_length=16, choices=Sex.choices, default=Sex.UNSPECIFIED)
    birth_year = models.PositiveSmallIntegerField(null=True, blank=True)
    age_years = models.PositiveSmallIntegerField(
        null=True,
        blank=True,
        help_text="Age at the first session, when the birth year is not kept.",
    )
    handedness = models.CharField(
        max_length=16, choices=Handedness.choices, default=Handedness.UNSPECIFIED
    )
    hand_length_mm = models.FloatField(null=True, blank=True)
    hand_breadth_mm = models.FloatField(null=True, blank=True)
    notes = models.TextField(blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    created_by = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )

    class Meta:
        ordering = ["code"]
        constraints = [
            models.UniqueConstraint(fields=["lab", "code"], name="subject_code_unique_in_lab"),
            models.CheckConstraint(
                condition=models.Q(hand_length_mm__isnull=True) | models.Q(hand_length_mm__gt=0),
                name="subject_hand_length_positive",
            ),
            models.CheckConstraint(
                condition=models.Q(hand_breadth_mm__isnull=True) | models.Q(hand_breadth_mm__gt=0),
                name="subject_hand_breadth_positive",
            ),
            models.CheckConstraint(
                condition=models.Q(birth_year__isnull=True)
                | models.Q(birth_year__gte=1900, birth_year__lte=2100),
                name="subject_birth_year_plausible",
            ),
            models.CheckConstraint(
                condition=models.Q(age_years__isnull=True) | models.Q(age_years__lte=130),
                name="subject_age_plausible",
            ),
        ]

    def __str__(self) -> str:
        return self.code


class Session(models.Model):
    """One subject on one day: Ref1, Ref2 and the task trials, with processing options."""

    LAB_LOOKUP = "subject__lab"
    SESSION_LOOKUP = ""

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    subject = models.ForeignKey(Subject, on_delete=models.CASCADE, related_name="sessions")
    date = models.DateField()
    # The processing options (kinematics.options): what the next run uses (each run records
    # its own copy). The column sizes are the database's; names, choices and defaults are not.
    side = models.CharField(
        max_length=8,
        choices=options.SIDE.choices,
        default=options.SIDE.default,
        help_text=options.SIDE.help,
    )
    protocol = models.CharField(max_length=200, blank=True)
    cmc34 = models.CharField(
        max_length=16,
        choices=options.CMC34.choices,
        default=options.CMC34.default,
        help_text=options.CMC34.help,
    )
    max_gap = models.PositiveIntegerField(
        default=options.MAX_GAP.default, help_text=options.MAX_GAP.help
    )
    lowpass_hz = models.FloatField(null=True, blank=True, help_text=options.LOWPASS_HZ.help)
    profile = models.CharField(max_length=200, blank=True, help_text=options.PROFILE.help)
    ref1 = models.ForeignKey(StoredFile, on_delete=models.PROTECT, related_name="+")
    ref2 = models.ForeignKey(StoredFile, on_delete=models.PROTECT, related_name="+")
    notes = models.TextField(blank=True)
    # Sharing (the module docstring explains the rules; ujiweb.access.policy applies them).
    visibility = models.CharField(
        max_length=16, choices=Visibility.choices, default=Visibility.PRIVATE
    )
    shared_with = models.ManyToManyField(Lab, blank=True, related_name="shared_sessions")
    consortium = models.ForeignKey(
        Consortium, null=True, blank=True, on_delete=models.PROTECT, related_name="sessions"
    )
    embargo_until = models.DateField(
        null=True, blank=True, help_text="From this date on the session is read as release_to."
    )
    release_to = models.CharField(max_length=16, choices=Release.choices, blank=True)
    # Stored despite refusals of the upload checks ("store anyway"): why, by whom, when, and
    # what the checks said ([{"field", "file", "message"}]). Empty reason: stored normally.
    override_reason = models.TextField(blank=True)
    override_problems = models.JSONField(default=list, blank=True)
    override_by = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    override_at = models.DateTimeField(null=True, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    created_by = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )

    class Meta:
        ordering = ["-date", "-created_at"]
        indexes = [models.Index(fields=["visibility"]), models.Index(fields=["embargo_until"])]
        constraints = [
            models.CheckConstraint(
                condition=models.Q(lowpass_hz__isnull=True) | models.Q(lowpass_hz__gt=0),
                name="session_lowpass_positive",
            ),
            models.CheckConstraint(
                condition=models.Q(visibility__in=Visibility.values),
                name="session_visibility_valid",
            ),
            # An embargo names what the session becomes, and only an embargo does.
            models.CheckConstraint(
                condition=(
                    models.Q(embargo_until__isnull=True, release_to="")
                    | models.Q(embargo_until__isnull=False, release_to__in=Release.values)
                ),
                name="session_embargo_has_release",
            ),
            models.CheckConstraint(
                condition=models.Q(consortium__isnull=False)
                | ~(
                    models.Q(visibility=Visibility.CONSORTIUM)
                    | models.Q(release_to=Release.CONSORTIUM)
                ),
                name="session_consortium_named",
            ),
        ]

    def __str__(self) -> str:
        return f"{self.subject.code} {self.date:%Y-%m-%d}"

    @property
    def lab(self) -> Lab:
        return self.subject.lab

    def process_options(self) -> ProcessOptions:
        """The options the session's next run uses."""
        return ProcessOptions.from_values({o.name: getattr(self, o.name) for o in options.OPTIONS})

    def set_process_options(self, chosen: ProcessOptions) -> list[str]:
        """Take ``chosen`` as the session's options; returns the fields to save."""
        for name, value in chosen.values().items():
            setattr(self, name, "" if value is None and name == "profile" else value)
        return [o.name for o in options.OPTIONS]


class Trial(models.Model):
    """One task capture of a session."""

    LAB_LOOKUP = "session__subject__lab"
    SESSION_LOOKUP = "session"

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    session = models.ForeignKey(Session, on_delete=models.CASCADE, related_name="trials")
    position = models.PositiveSmallIntegerField(help_text="Order within the session, from 0.")
    file = models.ForeignKey(StoredFile, on_delete=models.PROTECT, related_name="+")
    label = models.CharField(max_length=200)
    grasp_type = models.PositiveSmallIntegerField(
        null=True, blank=True, choices=FEIX_CHOICES, help_text="Feix taxonomy number."
    )
    object_name = models.CharField(max_length=200, blank=True)
    repetition = models.PositiveSmallIntegerField(default=1)
    # Frame number (as in the file) at which the summaries take a value, e.g. the grasp.
    event_frame = models.IntegerField(null=True, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["session", "position"]
        constraints = [
            models.UniqueConstraint(fields=["session", "position"], name="trial_position_unique"),
            models.CheckConstraint(
                condition=models.Q(grasp_type__isnull=True)
                | models.Q(grasp_type__gte=1, grasp_type__lte=len(FEIX_GRASPS)),
                name="trial_grasp_type_feix",
            ),
            models.CheckConstraint(
                condition=models.Q(repetition__gte=1), name="trial_repetition_from_1"
            ),
        ]

    def __str__(self) -> str:
        return self.label

    @classmethod
    def label_for_file(cls, name: str) -> str:
        """The label of a trial sent without one: its file's name without the extension, cut
        to the column's length (file names may be longer)."""
        return PurePath(name).stem[: cls._meta.get_field("label").max_length]
