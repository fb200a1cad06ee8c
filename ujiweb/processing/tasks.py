"""Celery tasks. Thin: claim the run, hand it to the runner, map the outcome to its state.

Delivery guarantees (settings: ``acks_late``, ``reject_on_worker_lost``): a message is
acknowledged only when the task returns, and requeued when its worker process dies. So a
message can arrive twice; the claim (:func:`ujiweb.processing.worker.claim_run`) makes
the second delivery a no-op for a finished run, a wait for a run whose worker still renews
its lease, and a clean restart for a run whose worker died.
"""

from __future__ import annotations

import logging
import traceback
import uuid

from celery import shared_task
from celery.exceptions import SoftTimeLimitExceeded
from django.conf import settings
from django.db import InterfaceError, OperationalError

from kinematics.errors import KinematicsInputError
from ujiweb.processing import limits, runner, scratch, worker
from ujiweb.processing.models import ProcessingRun
from ujiweb.processing.worker import Claim, Refusal

log = logging.getLogger(__name__)


def _transient_errors() -> tuple[type[BaseException], ...]:
    """Errors that say "try again later": the database or the storage was unreachable."""
    errors: list[type[BaseException]] = [
        OperationalError,
        InterfaceError,
        ConnectionError,
        TimeoutError,
    ]
    try:
        from botocore.exceptions import ConnectionClosedError, EndpointConnectionError

        errors += [EndpointConnectionError, ConnectionClosedError]
    except ImportError:  # storage without S3 support installed
        pass
    return tuple(errors)


TRANSIENT = _transient_errors()

INTERNAL_ERROR = (
    "Processing stopped because of an internal error; it has been logged for the "
    "administrators. Re-running will not help until it is fixed."
)


def unreachable_message(failures: int, error: BaseException) -> str:
    return (
        f"Processing stopped because the database or the file storage could not be reached "
        f"{failures} times in a row ({type(error).__name__}); nothing of this run was kept. "
        "Re-run the session later."
    )


@shared_task(name="processing.process_run", bind=True, max_retries=None)
def process_run(self, run_id: int, failures: int = 0, resume: str | None = None) -> str:
    """Compute run ``run_id``. Returns what happened, for the worker log.

    ``failures`` counts the transient failures so far (bounded by UJIWEB_RUN_MAX_RETRIES);
    ``resume`` is the claim token of the attempt the last one interrupted. Waits for another
    worker's lease are bounded separately (UJIWEB_RUN_MAX_WAITS).
    """
    scratch.tidy()
    try:
        claim = worker.claim_run(
            run_id, worker=runner.worker_name(), resume=uuid.UUID(resume) if resume else None
        )
    except TRANSIENT as exc:
        # The database is unreachable before anything started: the message must not be
        # acknowledged as done (it would be lost); send it again later. Should the outage
        # outlast the retries, the run is still queued and the sweep publishes it again.
        if failures >= settings.UJIWEB_RUN_MAX_RETRIES:
            log.warning("run %s: database unreachable at the claim; left to the sweep", run_id)
            return "unreachable"
        raise self.retry(
            exc=exc,
            countdown=retry_delay(failures),
            args=[run_id],
            kwargs={"failures": failures + 1, "resume": resume},
        ) from exc
    if isinstance(claim, Refusal):
        if claim.reason == "busy":
            # Another worker holds a live lease: maybe a duplicate message, maybe the message
            # came back because that worker died. Look again when the lease would expire.
            if self.request.retries - failures >= settings.UJIWEB_RUN_MAX_WAITS:
                log.warning("run %s still held by another worker; giving up", run_id)
                return "busy"
            raise self.retry(countdown=claim.retry_in)
        if claim.reason == "abandoned":
            runner.remove_run_files(run_id)
        return claim.reason  # "done", "gone" or "abandoned": nothing to do
    try:
        return _run(self, claim, failures)
    finally:
        scratch.tidy()


def _run(task, claim: Claim, failures: int) -> str:
    try:
        runner.execute(claim)
    except (KinematicsInputError, runner.RunFailed) as exc:
        # Bad input is an outcome, not a task failure: no retry, the message says what to fix.
        _fail(claim, message=str(exc))
        return "failed"
    except SoftTimeLimitExceeded:
        limit = limits.limits_of(ProcessingRun.objects.get(pk=claim.run_id))
        log.error("run %s passed its time limit of %.0f s", claim.run_id, limit.soft_s)
        _fail(claim, message=limits.message(limit), detail=_tb())
        return "failed"
    except runner.ClaimLost:
        log.warning("run %s: claim lost to another worker; results discarded", claim.run_id)
        return "lost"
    except TRANSIENT as exc:
        if failures >= settings.UJIWEB_RUN_MAX_RETRIES:
            message = unreachable_message(failures + 1, exc)
            _quietly(_fail, claim, message=message, detail=_tb())
            raise
        # Released, the run is queued again; if the database is down even for that, the
        # retry carries this attempt's token and resumes it (no worker was lost).
        _quietly(worker.release_for_retry, claim, reason=type(exc).__name__)
        raise task.retry(
            exc=exc,
            countdown=retry_delay(failures),
            args=[claim.run_id],
            kwargs={"failures": failures + 1, "resume": str(claim.token)},
        ) from exc
    except Exception:
        _fail(claim, message=INTERNAL_ERROR, detail=_tb())
        raise
    return "succeeded"


def _fail(claim: Claim, **fields) -> None:
    """End the run as failed; a failed run keeps no result file of any attempt."""
    if worker.record_failure(claim, **fields):
        runner.remove_run_files(claim.run_id)


def retry_delay(failures: int) -> float:
    """Seconds before the retry after ``failures`` transient failures: doubling each time."""
    return settings.UJIWEB_RUN_RETRY_DELAY_SECONDS * 2**failures


def _tb() -> str:
    return traceback.format_exc()[-20000:]


def _quietly(fn, *args, **kwargs) -> None:
    """Best effort while the database may be down; the retry's token covers a failure."""
    try:
        fn(*args, **kwargs)
    except TRANSIENT:
        log.warning("could not update run %s while recovering", args[0].run_id, exc_info=True)
