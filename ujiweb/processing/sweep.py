"""The sweep: every worker sends again the task of runs that no worker will otherwise take.

The run's row, not the broker message, is the durable record of work to do. A message can be
missing for good in three ways: the publish after the upload failed (the broker was down; the
upload was accepted anyway), the broker lost it (a crash before its append-only file was
written), or it sits unacknowledged with a worker whose main process was killed (the broker
gives it back only after its visibility timeout, an hour by default). So each worker's main
process runs a thread that, every ``UJIWEB_RUN_SWEEP_SECONDS``, publishes again:

- queued runs never published (``published_at`` empty) after one sweep interval;
- queued runs published longer than ``UJIWEB_RUN_REQUEUE_SECONDS`` ago, in case the broker
  lost the message (a message still waiting is then delivered twice: harmless);
- running runs whose lease expired (their worker is gone), once per lease, so that another
  worker takes them over within about a lease instead of a visibility timeout.

Why a thread in each worker rather than Celery beat: it needs no other process (the one
worker of ``scripts/run`` sweeps, on SQLite and its SQLite broker), it keeps sweeping while the
queue is long (a periodic task would wait behind the backlog it is meant to repair), and any
surviving worker sweeps for a dead one. Several workers sweeping at once publish a run once
per period: each publish is preceded by a conditional UPDATE of ``published_at`` that only one
of them wins. A second delivery is harmless anyway: the claim lets one worker run a run.
The same thread sweeps the builds of dataset versions (:mod:`ujiweb.datasets.sweep`) with
:func:`publish_due`.
"""

from __future__ import annotations

import datetime as dt
import logging
import threading
from collections.abc import Callable, Sequence

from django.conf import settings
from django.db import connection, models
from django.db.models import Q
from django.utils import timezone

from ujiweb.processing import scratch, services
from ujiweb.processing.models import ProcessingRun, RunStatus

log = logging.getLogger(__name__)


def due_runs(now: dt.datetime) -> list[tuple[int, dt.datetime | None]]:
    """``(pk, published_at)`` of the runs to publish again (see the module docstring)."""
    every = dt.timedelta(seconds=settings.UJIWEB_RUN_SWEEP_SECONDS)
    lease = dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS)
    requeue = dt.timedelta(seconds=settings.UJIWEB_RUN_REQUEUE_SECONDS)
    never_published = Q(published_at__isnull=True, created_at__lt=now - every)
    queued = Q(status=RunStatus.QUEUED) & (never_published | Q(published_at__lt=now - requeue))
    expired = Q(status=RunStatus.RUNNING, heartbeat_at__lt=now - lease) & (
        Q(published_at__isnull=True) | Q(published_at__lt=now - lease)
    )
    return list(ProcessingRun.objects.filter(queued | expired).values_list("pk", "published_at"))


def publish_due(
    rows: models.QuerySet,
    due: list[tuple[int, dt.datetime | None]],
    *,
    field: str,
    publish: Callable[[int], None],
    now: dt.datetime,
    what: str,
) -> list[int]:
    """Publish each due row (``(pk, when it was last published)``) that this worker wins:
    the first sweeper to move its ``field`` from that value to ``now``. A publish that fails
    (the broker is down) puts the value back for the next pass and ends this one. Returns the
    keys published."""
    sent: list[int] = []
    for pk, published_at in due:
        last = {field: published_at} if published_at is not None else {f"{field}__isnull": True}
        if not rows.filter(pk=pk, **last).update(**{field: now}):
            continue
        try:
            publish(pk)
        except Exception:  # the broker is down: put it back for the next pass
            log.warning("sweep: could not publish %s %s", what, pk, exc_info=True)
            rows.filter(pk=pk, **{field: now}).update(**{field: None})
            break  # the others would fail the same way
        sent.append(pk)
    if sent:
        log.info("sweep: published %d %s(s) again: %s", len(sent), what, sent)
    return sent


def sweep_once() -> list[int]:
    """One pass: publish each due run that this worker wins; returns their ids."""
    now = timezone.now()
    return publish_due(
        ProcessingRun.objects.all(),
        due_runs(now),
        field="published_at",
        publish=lambda pk: services.enqueue(pk, record=False),
        now=now,
        what="run",
    )


class Sweeper:
    """The thread of a worker's main process that calls each of ``passes`` (by default
    :func:`sweep_once`) periodically."""

    def __init__(self, passes: Sequence[Callable[[], object]] = (sweep_once,)) -> None:
        self._passes = tuple(passes)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="run-sweep", daemon=True)

    def start(self) -> Sweeper:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def _loop(self) -> None:
        while True:
            try:
                for one_pass in self._passes:
                    one_pass()
                scratch.tidy()
            except Exception:  # the database is unreachable: the next pass tries again
                log.warning("sweep failed; trying again in the next pass", exc_info=True)
            finally:
                # Closed after each pass: the pool forks from this process, and a child must
                # not inherit an open connection of this thread.
                connection.close()
            if self._stop.wait(settings.UJIWEB_RUN_SWEEP_SECONDS):
                return
