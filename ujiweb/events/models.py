"""A trial's named events: each a short slug and a frame number of its capture.

The one ``Trial.event_frame`` of earlier versions is the event named :data:`LEGACY` (the
migration copied it; setting either one sets the other, see :mod:`ujiweb.events.services`).
"""

from __future__ import annotations

from django.core.validators import RegexValidator
from django.db import models

from ujiweb.studies.models import Trial

#: The event that ``Trial.event_frame`` stands for.
LEGACY = "event"
NAME_PATTERN = r"^[a-z][a-z0-9_-]{0,31}$"
NAME_RULE = "a short slug: a lower-case letter, then up to 31 letters, digits, - or _"


class TrialEvent(models.Model):
    LAB_LOOKUP = "trial__session__subject__lab"
    SESSION_LOOKUP = "trial__session"

    trial = models.ForeignKey(Trial, on_delete=models.CASCADE, related_name="events")
    name = models.CharField(max_length=32, validators=[RegexValidator(NAME_PATTERN)])
    frame = models.IntegerField(help_text="Frame number as in the capture file.")

    class Meta:
        ordering = ["trial", "frame", "name"]
        constraints = [
            models.UniqueConstraint(fields=["trial", "name"], name="trialevent_one_per_name"),
        ]

    def __str__(self) -> str:
        return f"{self.name}@{self.frame}"


class EventValue(models.Model):
    """The value of one angle at one event in one trial result (for the cohort exports).

    Computed from the result's angle archive whenever the trial's events change or a run
    of its session succeeds; ``value`` is None where the angle is missing at that frame.
    """

    LAB_LOOKUP = "trial_result__run__session__subject__lab"
    SESSION_LOOKUP = "trial_result__run__session"

    event = models.ForeignKey(TrialEvent, on_delete=models.CASCADE, related_name="values")
    trial_result = models.ForeignKey(
        "processing.TrialResult", on_delete=models.CASCADE, related_name="event_values"
    )
    angle = models.CharField(max_length=64)
    group = models.CharField(max_length=16)
    value = models.FloatField(null=True)

    class Meta:
        ordering = ["trial_result", "event", "id"]
        constraints = [
            models.UniqueConstraint(
                fields=["event", "trial_result", "angle"], name="eventvalue_one_per_angle"
            ),
        ]
