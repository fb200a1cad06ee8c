"""The sweep of dataset builds: publish again the builds no worker will otherwise take.

As for processing runs (:mod:`ujiweb.processing.sweep`, whose thread in every worker's main
process calls :func:`sweep_builds_once` after each pass over the runs), the version's row is
the durable record of the work; the broker's message can be lost (the publish failed, the
broker lost it, or it sits with a killed worker until its visibility timeout). Each pass
publishes again, once per period whichever worker wins the conditional UPDATE of
``build_published_at``:

- queued builds never published (``build_published_at`` empty) once a sweep interval has
  passed since they were queued;
- queued builds published longer than ``UJIWEB_RUN_REQUEUE_SECONDS`` ago;
- running builds whose lease (``UJIWEB_RUN_LEASE_SECONDS``) expired: their worker is gone,
  and another takes the build over within about a lease.

A second delivery is harmless: the claim lets one worker build a version.
"""

from __future__ import annotations

import datetime as dt

from django.conf import settings
from django.db.models import Q
from django.utils import timezone

from ujiweb.datasets import services
from ujiweb.datasets.models import BuildStatus, DatasetVersion
from ujiweb.processing.sweep import publish_due


def due_builds(now: dt.datetime) -> list[tuple[int, dt.datetime | None]]:
    """``(pk, build_published_at)`` of the builds to publish again (see the module docstring)."""
    every = dt.timedelta(seconds=settings.UJIWEB_RUN_SWEEP_SECONDS)
    lease = dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS)
    requeue = dt.timedelta(seconds=settings.UJIWEB_RUN_REQUEUE_SECONDS)
    never_published = Q(build_published_at__isnull=True) & (
        Q(build_queued_at__lt=now - every) | Q(build_queued_at__isnull=True)
    )
    queued = Q(build_status=BuildStatus.QUEUED) & (
        never_published | Q(build_published_at__lt=now - requeue)
    )
    expired = Q(build_status=BuildStatus.RUNNING, build_heartbeat_at__lt=now - lease) & (
        Q(build_published_at__isnull=True) | Q(build_published_at__lt=now - lease)
    )
    rows = DatasetVersion.objects.filter(queued | expired).order_by("pk")
    return list(rows.values_list("pk", "build_published_at"))


def sweep_builds_once() -> list[int]:
    """One pass: publish each due build that this worker wins; returns the versions' ids."""
    now = timezone.now()
    return publish_due(
        DatasetVersion.objects.all(),
        due_builds(now),
        field="build_published_at",
        publish=lambda pk: services.enqueue_build(pk, record=False),
        now=now,
        what="dataset build",
    )
