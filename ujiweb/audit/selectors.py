"""Reading the audit log: a lab's managers read the lab's events."""

from __future__ import annotations

from django.db import models

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.audit.models import AuditEvent
from ujiweb.labs.models import Lab


def events_of(user, lab: Lab) -> models.QuerySet[AuditEvent]:
    """The events of ``lab``, newest first (403 for members who do not manage it)."""
    policy.require(user, Action.MANAGE, lab)
    return policy.scope(user, Action.MANAGE, AuditEvent.objects.filter(lab=lab)).order_by(
        "-at", "-id"
    )
