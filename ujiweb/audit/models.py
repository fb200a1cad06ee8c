"""The audit log: who changed a session's visibility, deleted data or downloaded it, and when.

One row per event, written by the services that make the change (or serve the download) and
never changed afterwards. An event names its object by public id and a label copied at the
time, so it outlives the object (a deleted session's events stay). The lab is the lab that
owns the data: its managers read the events, including downloads by other labs' users of
what the lab shared.
"""

from __future__ import annotations

import uuid

from django.conf import settings
from django.db import models

from ujiweb.labs.models import Lab


class AuditAction(models.TextChoices):
    VISIBILITY_CHANGED = "visibility_changed", "Visibility changed"
    SUBJECT_DELETED = "subject_deleted", "Subject deleted"
    SESSION_DELETED = "session_deleted", "Session deleted"
    FILE_DOWNLOADED = "file_downloaded", "File downloaded"
    BUNDLE_DOWNLOADED = "bundle_downloaded", "Bundle downloaded"
    ANGLES_EXPORTED = "angles_exported", "Angles exported"
    MEMBER_ADDED = "member_added", "Member added"
    MEMBER_ROLE_CHANGED = "member_role_changed", "Member's role changed"
    MEMBER_REMOVED = "member_removed", "Member removed"
    STORED_ANYWAY = "stored_anyway", "Stored despite the checks"
    DATASET_CREATED = "dataset_created", "Dataset created"
    DATASET_EDITED = "dataset_edited", "Dataset edited"
    DATASET_FROZEN = "dataset_frozen", "Dataset version frozen"
    DATASET_WITHDRAWAL = "dataset_withdrawal", "Sessions withdrawn from a dataset"
    DATASET_DOWNLOADED = "dataset_downloaded", "Dataset file downloaded"


class AuditEvent(models.Model):
    LAB_LOOKUP = "lab"

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    at = models.DateTimeField(auto_now_add=True, db_index=True)
    actor = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    # Kept as text so the event still says who after the account is gone; "" = administration.
    actor_name = models.CharField(max_length=150, blank=True)
    lab = models.ForeignKey(Lab, on_delete=models.PROTECT, related_name="audit_events")
    action = models.CharField(max_length=32, choices=AuditAction.choices)
    via = models.CharField(max_length=8, blank=True, help_text="web, api or admin.")
    object_type = models.CharField(max_length=32)
    object_id = models.UUIDField(null=True, blank=True)
    object_label = models.CharField(max_length=300, blank=True)
    details = models.JSONField(default=dict, blank=True)

    class Meta:
        ordering = ["-at", "-id"]
        indexes = [models.Index(fields=["lab", "-at"])]
        constraints = [
            models.CheckConstraint(
                condition=models.Q(action__in=AuditAction.values), name="auditevent_action_valid"
            ),
        ]

    def __str__(self) -> str:
        return f"{self.at:%Y-%m-%d %H:%M} {self.actor_name or 'admin'} {self.action}"
