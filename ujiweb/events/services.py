"""Setting a trial's named events (contributors of the owning lab)."""

from __future__ import annotations

from django.db import transaction

from ujiweb.events import rules, values
from ujiweb.events.models import LEGACY, TrialEvent
from ujiweb.labs import policy
from ujiweb.labs.policy import Action
from ujiweb.processing import services as processing
from ujiweb.studies.models import Trial
from ujiweb.studies.services import UploadProblem, UploadRejected


def set_events(*, user, trial: Trial, events: dict[str, int]) -> list[TrialEvent]:
    """Make ``events`` (name -> frame) the trial's whole set of events: names left out are
    removed, an empty mapping removes them all.

    Raises UploadRejected naming each invalid event (a name that is no slug, a frame outside
    the capture, with the capture's range) and stores nothing then. The event ``event`` is
    also the trial's ``event_frame``, whose summary values are updated with it.
    """
    policy.require(user, Action.CONTRIBUTE, trial)
    wrong = rules.problems(trial, events)
    if wrong:
        raise UploadRejected([UploadProblem(f"events.{name}", "", msg) for name, msg in wrong])
    with transaction.atomic():
        trial.events.exclude(name__in=list(events)).delete()
        for name, frame in events.items():
            TrialEvent.objects.update_or_create(trial=trial, name=name, defaults={"frame": frame})
        legacy = events.get(LEGACY)
        if legacy != trial.event_frame:
            trial.event_frame = legacy
            trial.save(update_fields=["event_frame"])
            processing.update_event_values(trial)
        values.refresh(trial)
    return list(trial.events.order_by("frame", "name"))
