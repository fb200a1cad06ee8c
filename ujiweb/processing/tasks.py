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

from celery import shared_task
from django.conf import settings
from django.db import InterfaceError, OperationalError

from kinematics.errors import KinematicsInputError
from ujiweb.processing import runner, worker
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
UNREACHABLE = (
    "Processing stopped because the database or the file storage could not be reached, "
    "several times; re-run the session later."
)


@shared_task(name="processing.process_run", bind=True, max_retries=None)
def process_run(self, run_id: int, failures: int = 0) -> str:
    """Compute run ``run_id``. Returns what happened, for the worker log.

    ``failures`` counts the transient failures so far (bounded by UJIWEB_RUN_MAX_RETRIES);
    waits for another worker's lease are bounded separately (UJIWEB_RUN_MAX_WAITS).
    """
    claim = worker.claim_run(run_id, worker=runner.worker_name())
    if isinstance(claim, Refusal):
        if claim.reason == "busy":
            # Another worker holds a live lease: maybe a duplicate message, maybe the message
            # came back because that worker died. Look again when the lease would expire.
            if self.request.retries - failures >= settings.UJIWEB_RUN_MAX_WAITS:
                log.warning("run %s still held by another worker; giving up", run_id)
                return "busy"
            raise self.retry(countdown=claim.retry_in)
        return claim.reason  # "done", "gone" or "abandoned": nothing to do
    return _run(self, claim, failures)


def _run(task, claim: Claim, failures: int) -> str:
    try:
        runner.execute(claim)
    except (KinematicsInputError, runner.RunFailed) as exc:
        # Bad input is an outcome, not a task failure: no retry, the message says what to fix.
        worker.record_failure(claim, message=str(exc))
        return "failed"
    except runner.ClaimLost:
        log.warning("run %s: claim lost to another worker; results discarded", claim.run_id)
        return "lost"
    except TRANSIENT as exc:
        if failures >= settings.UJIWEB_RUN_MAX_RETRIES:
            _quietly(worker.record_failure, claim, message=UNREACHABLE, detail=_tb())
            raise
        _quietly(worker.release_for_retry, claim, reason=type(exc).__name__)
        delay = settings.UJIWEB_RUN_RETRY_DELAY_SECONDS * 2**failures
        raise task.retry(
            exc=exc, countdown=delay, args=[claim.run_id], kwargs={"failures": failures + 1}
        ) from exc
    except Exception:
        worker.record_failure(claim, message=INTERNAL_ERROR, detail=_tb())
        raise
    return "succeeded"


def _tb() -> str:
    return traceback.format_exc()[-20000:]


def _quietly(fn, *args, **kwargs) -> None:
    """Best effort while the database may be down; the lease expiry covers a failure."""
    try:
        fn(*args, **kwargs)
    except TRANSIENT:
        log.warning("could not update run %s while recovering", args[0].run_id, exc_info=True)
