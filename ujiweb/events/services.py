"""Setting a trial's named events (contributors of the owning lab), and computing the
stored angle values at them (:class:`EventValue` rows)."""

from __future__ import annotations

import numpy as np
from django.db import transaction

from kinematics import angles as dictionary
from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.events import selectors
from ujiweb.events.models import LEGACY, EventValue, TrialEvent
from ujiweb.problems import Problem, Refused
from ujiweb.processing import formats
from ujiweb.processing import services as processing
from ujiweb.processing.models import TrialResult
from ujiweb.studies.models import Trial


def set_events(*, user, trial: Trial, events: dict[str, int]) -> list[TrialEvent]:
    """Make ``events`` (name -> frame) the trial's whole set of events: names left out are
    removed, an empty mapping removes them all.

    Raises Refused naming each invalid event (a name that is no slug, a frame outside
    the capture, with the capture's range) and stores nothing then. The event ``event`` is
    also the trial's ``event_frame``, whose summary values are updated with it.
    """
    policy.require(user, Action.CONTRIBUTE, trial)
    wrong = selectors.problems(trial, events)
    if wrong:
        raise Refused([Problem(f"events.{name}", "", msg) for name, msg in wrong])
    with transaction.atomic():
        trial.events.exclude(name__in=list(events)).delete()
        for name, frame in events.items():
            TrialEvent.objects.update_or_create(trial=trial, name=name, defaults={"frame": frame})
        legacy = events.get(LEGACY)
        if legacy != trial.event_frame:
            trial.event_frame = legacy
            trial.save(update_fields=["event_frame"])
            processing.update_event_values(trial)
        refresh(trial)
    return list(trial.events.order_by("frame", "name"))


def refresh(trial: Trial, results=None) -> None:
    """Recompute the event values of ``trial`` for ``results`` (default: all its results);
    the caller holds the transaction."""
    events = list(TrialEvent.objects.filter(trial=trial))
    results = list(results if results is not None else TrialResult.objects.filter(trial=trial))
    EventValue.objects.filter(trial_result__in=results).delete()
    if not events:
        return
    rows: list[EventValue] = []
    for result in results:
        with result.angles.file.open("rb") as f:
            table = formats.read_angle_table(f.read(), markers=False)
        for event in events:
            hits = np.flatnonzero(np.asarray(table.frames) == event.frame)
            values = table.values[hits[0]] if hits.size else np.full(len(table.names), np.nan)
            for name, v in zip(table.names, values, strict=True):
                entry = dictionary.BY_NAME.get(name)
                rows.append(
                    EventValue(
                        event=event,
                        trial_result=result,
                        angle=name,
                        group=entry.group if entry else "",
                        value=None if np.isnan(v) else float(v),
                    )
                )
    EventValue.objects.bulk_create(rows, batch_size=5000)
