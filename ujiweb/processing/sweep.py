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
"""

from __future__ import annotations

import datetime as dt
import logging
import threading

from django.conf import settings
from django.db import connection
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


def sweep_once() -> list[int]:
    """One pass: publish each due run that this worker wins; returns their ids."""
    now = timezone.now()
    sent: list[int] = []
    for pk, published_at in due_runs(now):
        # Only one sweeper wins a run per period: the first to move its published_at.
        won = (
            ProcessingRun.objects.filter(pk=pk, published_at=published_at)
            if published_at is not None
            else ProcessingRun.objects.filter(pk=pk, published_at__isnull=True)
        ).update(published_at=now)
        if not won:
            continue
        try:
            services.enqueue(pk, record=False)
        except Exception:  # the broker is down: put it back for the next pass
            log.warning("sweep: could not publish run %s", pk, exc_info=True)
            ProcessingRun.objects.filter(pk=pk, published_at=now).update(published_at=None)
            break  # the others would fail the same way
        sent.append(pk)
    if sent:
        log.info("sweep: published %d run(s) again: %s", len(sent), sent)
    return sent


class Sweeper:
    """The thread of a worker's main process that calls :func:`sweep_once` periodically."""

    def __init__(self) -> None:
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
                sweep_once()
                scratch.tidy()
            except Exception:  # the database is unreachable: the next pass tries again
                log.warning("sweep failed; trying again in the next pass", exc_info=True)
            finally:
                # Closed after each pass: the pool forks from this process, and a child must
                # not inherit an open connection of this thread.
                connection.close()
            if self._stop.wait(settings.UJIWEB_RUN_SWEEP_SECONDS):
                return
