"""Computing the stored angle values at a trial's events (:class:`EventValue` rows)."""

from __future__ import annotations

import numpy as np

from kinematics import angles as dictionary
from ujiweb.events.models import EventValue, TrialEvent
from ujiweb.processing import formats
from ujiweb.processing.models import TrialResult
from ujiweb.studies.models import Trial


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
            table = formats.read_angle_columns(f.read())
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
