"""Queuing processing runs: a new run of a session, the upgrade top-up, lost messages.

A run is created here and its task sent on commit; the worker side (claiming the run,
renewing its lease, recording its outcome) is :mod:`ujiweb.processing.worker`. Re-running a
session at a user's request is a session edit (``studies.services.reprocess_session``) that
calls :func:`queue_run`.
"""

from __future__ import annotations

import datetime as dt
import logging
from collections.abc import Collection

from django.conf import settings
from django.db import IntegrityError, transaction
from django.db.models import Q
from django.utils import timezone

from kinematics.options import ProcessOptions
from ujiweb.labs.models import Lab
from ujiweb.processing import formats, limits
from ujiweb.processing.models import ACTIVE_STATUSES, AngleSummary, ProcessingRun, RunStatus
from ujiweb.processing.selectors import outdated_sessions
from ujiweb.processing.tasks import process_run
from ujiweb.processing.version import code_version
from ujiweb.studies.models import Session, StoredFile, Trial

log = logging.getLogger(__name__)


class RunInProgress(Exception):
    """The session already has a queued or running run."""


def queue_run(
    *, session: Session, options: ProcessOptions, user=None, stage: str = "Waiting for a worker"
) -> ProcessingRun:
    """Create a queued run of ``session`` with ``options``; the task is sent on commit.

    The run records the session's current files (ids and SHA-256) as its inputs. Raises
    RunInProgress when the session already has a queued or running run. No access check:
    callers are services that made one.
    """
    trials = list(session.trials.select_related("file").order_by("position"))
    inputs = [_input("ref1", None, session.ref1), _input("ref2", None, session.ref2)]
    inputs += [_input("task", t, t.file) for t in trials]
    checksums: dict[str, str] = {}
    for item in inputs:
        name, k = item["name"], 2
        while name in checksums:
            name, k = f"{item['name']} ({k})", k + 1
        checksums[name] = item["sha256"]
    try:
        with transaction.atomic():
            run = ProcessingRun.objects.create(
                session=session,
                parameters=options.values(),
                code_version=code_version(),
                inputs=inputs,
                input_checksums=checksums,
                created_by=user,
                stage=stage,
            )
            transaction.on_commit(lambda: enqueue(run.pk), robust=True)
    except IntegrityError:
        raise RunInProgress(
            "This session is already queued or being processed; wait until it finishes."
        ) from None
    return run


UPGRADE_STAGE = "Waiting for a worker (reprocessing after an upgrade)"


def upgrade_runs_queued(*, lab: Lab | None = None) -> int:
    """How many runs queued by :func:`queue_outdated` wait for a worker.

    They are the queued runs without a user: every run queued from the pages or the API
    records its user, and only the upgrade command queues runs for no one.
    """
    qs = ProcessingRun.objects.filter(status=RunStatus.QUEUED, created_by__isnull=True)
    if lab is not None:
        qs = qs.filter(session__subject__lab=lab)
    return qs.count()


def queue_outdated(
    *, limit: int, lab: Lab | None = None, skip: Collection[int] = ()
) -> list[ProcessingRun]:
    """Queue a new run of up to ``limit`` outdated sessions (see
    ``selectors.outdated_sessions``), oldest first, with each session's current options.

    Earlier runs and their results stay, as with ``studies.services.reprocess_session``. The
    runs have no user (``created_by`` None: an administrative command) and, until a worker
    takes them, the stage :data:`UPGRADE_STAGE`. Sessions whose pk is in ``skip`` and
    sessions that a user queued in the meantime are passed over.
    """
    runs: list[ProcessingRun] = []
    if limit <= 0:
        return runs
    sessions = outdated_sessions(code_version(), lab=lab).exclude(pk__in=list(skip))
    for session in sessions[:limit]:
        try:
            run = queue_run(session=session, options=session.process_options(), stage=UPGRADE_STAGE)
        except RunInProgress:
            continue  # a user queued it meanwhile: the next top-up takes another
        log.info("queued run %s of session %s after an upgrade", run.public_id, session.pk)
        runs.append(run)
    return runs


def enqueue(run_id: int, *, record: bool = True) -> None:
    """Send the task of a run (after the run's row is committed), with its time limits.

    With ``record``, ``published_at`` says the broker has the message; a publish that fails
    leaves it empty, and the sweep (:mod:`ujiweb.processing.sweep`) sends the task again.
    """
    run = ProcessingRun.objects.filter(pk=run_id).first()
    if run is None:
        return  # deleted before its task went out
    limit = limits.limits_of(run)
    process_run.apply_async(
        args=[run_id],
        queue=settings.UJIWEB_PROCESSING_QUEUE,
        soft_time_limit=limit.soft_s,
        time_limit=limit.hard_s,
    )
    if record:
        ProcessingRun.objects.filter(pk=run_id).update(published_at=timezone.now())


def requeue_stale(*, queued_for: dt.timedelta) -> list[ProcessingRun]:
    """Send again the task of runs whose message may have been lost.

    Runs queued for longer than ``queued_for`` and running runs whose lease expired. A
    duplicate message is harmless: the claim lets only one worker run a run.
    """
    now = timezone.now()
    lease = dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS)
    stale = list(
        ProcessingRun.objects.filter(
            Q(status=RunStatus.QUEUED, created_at__lt=now - queued_for)
            | Q(status=RunStatus.RUNNING, heartbeat_at__lt=now - lease)
        )
    )
    for run in stale:
        enqueue(run.pk)
    return stale


def active_run(session: Session) -> ProcessingRun | None:
    """The queued or running run of ``session`` (internal: no access check)."""
    return session.runs.filter(status__in=ACTIVE_STATUSES).first()


def _input(role: str, trial: Trial | None, stored: StoredFile) -> dict:
    return {
        "role": role,
        "trial": str(trial.public_id) if trial else None,
        "file": str(stored.public_id),
        "name": stored.original_name,
        "sha256": stored.sha256,
    }


def update_event_values(trial: Trial) -> None:
    """Recompute ``value_at_event`` of every summary of ``trial`` for its event frame."""
    for result in trial.results.select_related("angles"):
        with result.angles.file.open("rb") as f:
            table = formats.read_angle_table(f, markers=False)
        values = formats.values_at_frame(table, trial.event_frame)
        rows = list(result.summaries.all())
        for row in rows:
            row.event_frame = trial.event_frame if values is not None else None
            row.value_at_event = values.get(row.angle) if values is not None else None
        AngleSummary.objects.bulk_update(rows, ["event_frame", "value_at_event"])
