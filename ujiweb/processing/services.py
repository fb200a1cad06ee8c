"""Writes on processing runs: queuing them (pages) and every state change a worker makes.

Run life cycle and who may write what
-------------------------------------
``queued`` -> ``running`` -> ``succeeded`` | ``failed``. A worker *claims* a run with one
conditional UPDATE that succeeds for a queued run, or for a running run whose lease expired
(its worker died: the broker redelivered the message). Each claim writes a fresh
``claim_token`` and increments ``attempts``; every later write of that worker (progress,
lease renewal, results, failure) is conditional on the token, so a worker that lost its claim
(it was presumed dead and another took over) can never overwrite the newer attempt.

A worker renews its lease (``heartbeat_at``) every third of ``UJIWEB_RUN_LEASE_SECONDS``.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import logging
import uuid
from collections.abc import Collection, Sequence
from dataclasses import dataclass

from django.conf import settings
from django.db import IntegrityError, transaction
from django.db.models import F, Q
from django.utils import timezone

from kinematics.pipeline import ProcessOptions
from ujiweb.labs import policy
from ujiweb.labs.models import Lab
from ujiweb.labs.policy import Action
from ujiweb.processing.models import (
    ACTIVE_STATUSES,
    AngleSummary,
    ProcessingRun,
    RunStatus,
    TrialResult,
)
from ujiweb.processing.version import code_version
from ujiweb.studies.models import Session, StoredFile, Trial

log = logging.getLogger(__name__)


ABANDONED = (
    "Processing stopped several times without finishing: the worker processing this run was "
    "lost each time (for example, it ran out of memory). It is not tried again; ask the "
    "administrators."
)


class RunInProgress(Exception):
    """The session already has a queued or running run."""


# --- Queuing (called from the pages) ----------------------------------------------------------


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
                parameters=_parameters(options),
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


def reprocess_session(
    *, user, session: Session, options: ProcessOptions | None = None
) -> ProcessingRun:
    """Queue a new run of ``session``; earlier runs and their results stay.

    With ``options`` the session's options change to them first (so the next run, and the
    pages, show them); without, the session's current options are used.
    """
    from ujiweb.studies.services import UploadRejected, options_problems

    policy.require(user, Action.CONTRIBUTE, session)
    with transaction.atomic():
        if options is not None:
            problems = options_problems(options)
            if problems:
                raise UploadRejected(problems)
            session.side = options.side
            session.cmc34 = options.cmc34
            session.max_gap = options.max_gap
            session.lowpass_hz = options.lowpass_hz
            session.profile = options.profile or ""
            session.save(update_fields=["side", "cmc34", "max_gap", "lowpass_hz", "profile"])
        return queue_run(session=session, options=session.process_options(), user=user)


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

    Earlier runs and their results stay, as with :func:`reprocess_session`. The runs have no
    user (``created_by`` None: an administrative command) and, until a worker takes them,
    the stage :data:`UPGRADE_STAGE`. Sessions whose pk is in ``skip`` and sessions that a
    user queued in the meantime are passed over.
    """
    from ujiweb.processing.selectors import outdated_sessions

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


def enqueue(run_id: int) -> None:
    """Send the task of a run (after the run's row is committed)."""
    from ujiweb.processing.tasks import process_run

    process_run.apply_async(args=[run_id], queue=settings.UJIWEB_PROCESSING_QUEUE)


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


def _parameters(options: ProcessOptions) -> dict:
    return {
        "side": options.side,
        "cmc34": options.cmc34,
        "max_gap": options.max_gap,
        "lowpass_hz": options.lowpass_hz,
        "profile": options.profile,
    }


def options_of(run: ProcessingRun) -> ProcessOptions:
    """The ProcessOptions a run was queued with."""
    known = {f.name for f in dataclasses.fields(ProcessOptions)}
    return ProcessOptions(**{k: v for k, v in run.parameters.items() if k in known})


# --- Worker side ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """A worker's hold on a run: every write it makes is conditional on ``token``."""

    run_id: int
    token: uuid.UUID
    attempt: int


@dataclass(frozen=True)
class Refusal:
    """Why a claim failed: the run is ``gone``, ``done``, ``busy`` (another live worker) or
    ``abandoned`` (its workers died too often; it was just marked failed)."""

    reason: str
    retry_in: float = 0.0


def claim_run(run_id: int, *, worker: str) -> Claim | Refusal:
    """Take ``run_id`` for this worker, or say why not.

    One conditional UPDATE: of two workers that got the same message only one matches
    ``status = 'queued'``; a running run matches only when its lease expired.
    """
    now = timezone.now()
    token = uuid.uuid4()
    expired = now - dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS)
    lease_expired = Q(heartbeat_at__lt=expired) | Q(heartbeat_at__isnull=True)
    # A run whose worker died this many times (say, out of memory on a huge file) would
    # kill every worker it is redelivered to: end it instead of claiming it again.
    abandoned = ProcessingRun.objects.filter(
        lease_expired,
        pk=run_id,
        status=RunStatus.RUNNING,
        attempts__gte=settings.UJIWEB_RUN_MAX_ATTEMPTS,
    ).update(
        status=RunStatus.FAILED,
        error=ABANDONED,
        stage="Failed",
        finished_at=now,
        claim_token=None,
    )
    if abandoned:
        return Refusal("abandoned")
    claimed = (
        ProcessingRun.objects.filter(pk=run_id)
        .filter(Q(status=RunStatus.QUEUED) | (Q(status=RunStatus.RUNNING) & lease_expired))
        .update(
            status=RunStatus.RUNNING,
            claim_token=token,
            attempts=F("attempts") + 1,
            worker=worker[:200],
            # The code that computes the run is the worker's, wherever it runs.
            code_version=code_version(),
            heartbeat_at=now,
            started_at=now,
            finished_at=None,
            progress=0.0,
            stage="Starting",
            error="",
            error_detail="",
        )
    )
    if claimed:
        attempt = ProcessingRun.objects.values_list("attempts", flat=True).get(
            pk=run_id, claim_token=token
        )
        return Claim(run_id=run_id, token=token, attempt=attempt)
    row = ProcessingRun.objects.filter(pk=run_id).values("status", "heartbeat_at").first()
    if row is None:
        return Refusal("gone")
    if row["status"] in (RunStatus.SUCCEEDED, RunStatus.FAILED):
        return Refusal("done")
    lease_end = row["heartbeat_at"] + dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS)
    return Refusal("busy", retry_in=max(1.0, (lease_end - now).total_seconds() + 1.0))


def _held(claim: Claim):
    return ProcessingRun.objects.filter(
        pk=claim.run_id, claim_token=claim.token, status=RunStatus.RUNNING
    )


def renew_lease(claim: Claim) -> bool:
    """Extend the lease; False when the claim was lost."""
    return bool(_held(claim).update(heartbeat_at=timezone.now()))


def record_progress(claim: Claim, progress: float, stage: str) -> bool:
    """Show how far the run is (0 to 1) and what it does; False when the claim was lost."""
    progress = min(1.0, max(0.0, float(progress)))
    return bool(
        _held(claim).update(progress=progress, stage=stage[:200], heartbeat_at=timezone.now())
    )


def record_failure(claim: Claim, *, message: str, detail: str = "", timings=None) -> bool:
    """End the run as failed with ``message`` for the user (``detail`` for administrators)."""
    return bool(
        _held(claim).update(
            status=RunStatus.FAILED,
            error=message,
            error_detail=detail,
            stage="Failed",
            finished_at=timezone.now(),
            timings=timings or {},
        )
    )


def release_for_retry(claim: Claim, *, reason: str) -> bool:
    """Give the run back to the queue after a transient error (a retry will claim it)."""
    return bool(
        _held(claim).update(
            status=RunStatus.QUEUED,
            claim_token=None,
            heartbeat_at=None,
            stage=f"Waiting to retry: {reason}"[:200],
        )
    )


@dataclass(frozen=True)
class NewFile:
    """Bytes already in the storage backend, to be recorded as a StoredFile."""

    kind: str
    storage_name: str
    original_name: str
    size: int
    sha256: str
    content_type: str = "application/octet-stream"


@dataclass(frozen=True)
class TrialOutput:
    """Everything a worker computed for one trial."""

    trial_id: int
    name: str
    n_frames: int
    rate_hz: float
    first_frame: int
    angles: NewFile
    angles_csv: NewFile | None
    mot: NewFile | None
    trc: NewFile | None
    qc: dict
    summaries: Sequence[dict]  # AngleSummary fields


def record_success(
    claim: Claim,
    *,
    outputs: Sequence[TrialOutput],
    report: NewFile | None,
    model: NewFile | None,
    timings: dict,
) -> bool:
    """Store every result row of the run and mark it succeeded, in one transaction.

    Idempotent: results of an earlier attempt (there are none unless a previous attempt
    committed and then lost its claim, which the token prevents) are replaced, so writing
    twice gives the same state. Returns False, writing nothing, when the claim was lost.
    """
    with transaction.atomic():
        run = _held(claim).select_for_update().select_related("session__subject__lab").first()
        if run is None:
            return False
        lab = run.session.subject.lab

        def stored(f: NewFile | None) -> StoredFile | None:
            if f is None:
                return None
            return StoredFile.objects.create(
                lab=lab,
                session=run.session,
                kind=f.kind,
                file=f.storage_name,
                original_name=f.original_name,
                size=f.size,
                sha256=f.sha256,
                content_type=f.content_type,
            )

        run.trial_results.all().delete()
        summaries: list[AngleSummary] = []
        for out in outputs:
            result = TrialResult.objects.create(
                run=run,
                trial_id=out.trial_id,
                name=out.name,
                n_frames=out.n_frames,
                rate_hz=out.rate_hz,
                first_frame=out.first_frame,
                angles=stored(out.angles),
                angles_csv=stored(out.angles_csv),
                mot=stored(out.mot),
                trc=stored(out.trc),
                qc=out.qc,
            )
            summaries += [AngleSummary(trial_result=result, **row) for row in out.summaries]
        AngleSummary.objects.bulk_create(summaries)
        run.report = stored(report)
        run.model_file = stored(model)
        run.status = RunStatus.SUCCEEDED
        run.progress = 1.0
        run.stage = "Done"
        run.finished_at = timezone.now()
        run.timings = timings
        run.save(
            update_fields=[
                "report",
                "model_file",
                "status",
                "progress",
                "stage",
                "finished_at",
                "timings",
            ]
        )
    return True


def update_event_values(trial: Trial) -> None:
    """Recompute ``value_at_event`` of every summary of ``trial`` for its event frame."""
    from ujiweb.processing import formats

    for result in trial.results.select_related("angles"):
        with result.angles.file.open("rb") as f:
            table = formats.read_angle_table(f)
        values = formats.values_at_frame(table, trial.event_frame)
        rows = list(result.summaries.all())
        for row in rows:
            row.event_frame = trial.event_frame if values is not None else None
            row.value_at_event = values.get(row.angle) if values is not None else None
        AngleSummary.objects.bulk_update(rows, ["event_frame", "value_at_event"])
