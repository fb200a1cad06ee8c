"""Keeping events and their values in step with the writes of other apps, so that no writer
there has to know about events:

- ``Trial.event_frame`` and the event named ``event`` are one value: whichever path writes
  the field (uploads, label edits, the older API field), the event follows it;
- when a run succeeds, the values at the events of its trials are computed from its results
  (in the transaction that records the results).
"""

from __future__ import annotations

from django.db.models.signals import post_save
from django.dispatch import receiver

from ujiweb.events import services
from ujiweb.events.models import LEGACY, TrialEvent
from ujiweb.processing.models import ProcessingRun, RunStatus
from ujiweb.studies.models import Trial


@receiver(post_save, sender=Trial, dispatch_uid="events-follow-event-frame")
def follow_event_frame(sender, instance: Trial, created: bool, update_fields=None, **kwargs):
    if not created and update_fields is not None and "event_frame" not in update_fields:
        return
    if instance.event_frame is None:
        TrialEvent.objects.filter(trial=instance, name=LEGACY).delete()
    else:
        TrialEvent.objects.update_or_create(
            trial=instance, name=LEGACY, defaults={"frame": instance.event_frame}
        )
    if not created:
        services.refresh(instance)


@receiver(post_save, sender=ProcessingRun, dispatch_uid="events-values-of-a-new-run")
def compute_on_success(sender, instance: ProcessingRun, update_fields=None, **kwargs):
    if instance.status != RunStatus.SUCCEEDED:
        return
    if update_fields is not None and "status" not in update_fields:
        return
    results = instance.trial_results.filter(trial__events__isnull=False).distinct()
    for result in results.select_related("trial", "angles"):
        services.refresh(result.trial, [result])
