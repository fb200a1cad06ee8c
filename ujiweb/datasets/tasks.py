"""The build of a dataset version's files, by a worker. Thin: claim the build, write the files
into a temporary folder (:mod:`ujiweb.datasets.files`), store them, record them.

The files of a build go to their own folder in the storage (named after the claim's token),
so a build that lost its claim leaves the current files alone; it removes its own.

Outages are handled as for a processing run (:func:`ujiweb.processing.tasks.process_run`): a
build struck by a database or storage error (unreachable, dropped connection, an error of
the file system or of S3) is released and retried ``UJIWEB_RUN_MAX_RETRIES`` times with
doubling delays, the retry carrying the claim's token so that it resumes a build the
database was too far gone to release; past the retries it fails with a message saying so,
and can be asked for again. The message is acknowledged only when the task returns
(``acks_late``); a message lost with a broker or a killed worker is published again by the
sweep (:mod:`ujiweb.datasets.sweep`).
"""

from __future__ import annotations

import functools
import logging
import traceback
import uuid

from celery import shared_task
from django.conf import settings

from ujiweb.datasets import files, worker
from ujiweb.datasets.models import DatasetVersion
from ujiweb.datasets.worker import BuildClaim
from ujiweb.processing.runner import ClaimLost, Lease
from ujiweb.processing.tasks import TRANSIENT, retry_delay
from ujiweb.processing.worker import Refusal
from ujiweb.studies import files as storage

log = logging.getLogger(__name__)

FAILED = (
    "Building the files stopped because of an internal error; it has been logged for the "
    "administrators. Ask for the files again later."
)


def _transient_errors() -> tuple[type[BaseException], ...]:
    """A run's transient errors, and any error of the file system (a full or unmounted
    disk) or of the S3 client: a build reads and writes nothing a retry would read again
    differently, so these are worth a bounded number of retries."""
    errors: list[type[BaseException]] = [*TRANSIENT, OSError]
    try:
        from botocore.exceptions import BotoCoreError, ClientError

        errors += [BotoCoreError, ClientError]
    except ImportError:  # storage without S3 support installed
        pass
    return tuple(errors)


BUILD_TRANSIENT = _transient_errors()


@shared_task(name="ujiweb.datasets.build_version", bind=True, max_retries=None)
def build_version(self, version_id: int, failures: int = 0, resume: str | None = None) -> str:
    """Build the files of version ``version_id``; returns what happened, for the worker log.

    ``failures`` counts the transient failures so far; ``resume`` is the claim token of the
    build the last one interrupted.
    """

    def again(exc: BaseException, token: str | None):
        return self.retry(
            exc=exc,
            countdown=retry_delay(failures),
            args=[version_id],
            kwargs={"failures": failures + 1, "resume": token},
        )

    try:
        claim = worker.claim_build(version_id, resume=uuid.UUID(resume) if resume else None)
    except BUILD_TRANSIENT as exc:
        # Not acknowledged as done, or the build would wait for ever: sent again later.
        # Should the outage outlast the retries, the build is still queued or its lease
        # expires, and the sweep publishes it again.
        if failures >= settings.UJIWEB_RUN_MAX_RETRIES:
            log.warning(
                "dataset version %s: unreachable at the claim; left to the sweep", version_id
            )
            return "unreachable"
        raise again(exc, resume) from exc
    if isinstance(claim, Refusal):
        return claim.reason
    try:
        return _build(claim)
    except ClaimLost:
        log.warning("dataset version %s: build overtaken; its files discarded", version_id)
        return "overtaken"
    except BUILD_TRANSIENT as exc:
        if failures >= settings.UJIWEB_RUN_MAX_RETRIES:
            log.error("dataset version %s: build failed\n%s", version_id, traceback.format_exc())
            _quietly(
                worker.record_build_failure, claim, worker.unreachable_message(failures + 1, exc)
            )
            raise
        # Released, the build is queued again; if the database is down even for that, the
        # retry carries this claim's token and resumes it.
        _quietly(worker.release_build_for_retry, claim, reason=type(exc).__name__)
        raise again(exc, str(claim.token)) from exc
    except storage.NotAsUploaded as wrong:  # a session's upload: the user can act on it
        _quietly(worker.record_build_failure, claim, f"Building the files stopped: {wrong}")
        raise
    except Exception:
        log.error("dataset version %s: build failed\n%s", version_id, traceback.format_exc())
        _quietly(worker.record_build_failure, claim, FAILED)
        raise


#: A build's time limit: this much per trial of the version on top of a run's base limit
#: (``UJIWEB_RUN_TIME_LIMIT_BASE_SECONDS``). A build of 100 one-minute trials takes about
#: 1.2 s per trial on 2 cores (``benchmarks/bench_dataset_build.py``). Past its limit a stuck
#: build no longer renews its lease, so the sweep hands it to another worker.
BUILD_SECONDS_PER_TRIAL = 10.0


def build_time_limit(version: DatasetVersion) -> float:
    """Seconds a build of ``version`` may hold its lease."""
    trials = version.pins.count()
    return settings.UJIWEB_RUN_TIME_LIMIT_BASE_SECONDS + BUILD_SECONDS_PER_TRIAL * trials


def _build(claim: BuildClaim) -> str:
    version = DatasetVersion.objects.select_related("dataset__lab").get(pk=claim.version_id)
    lab = version.dataset.lab
    folder_name = f"datasets/{version.dataset.public_id}/v{version.number}/{claim.token}"
    what = f"dataset version {claim.version_id}"
    saved: list[str] = []
    recorded = False
    renew = functools.partial(worker.renew_build_lease, claim)
    try:
        with (
            storage.staging_dir() as tmp,
            Lease(renew, what=what, until_s=build_time_limit(version)) as lease,
        ):

            def progress(fraction: float, stage: str) -> None:
                lease.check()
                if not worker.record_build_progress(claim, fraction, stage):
                    raise ClaimLost(f"{what}: claim lost")

            paths = files.write_version(version, tmp, progress)
            stored = []
            for path in paths:
                lease.check()
                size, digest = storage.digest_of(tmp / path)
                where, _, base = path.rpartition("/")
                folder = f"{folder_name}/{where}" if where else folder_name
                name = storage.put(tmp / path, lab=lab, folder=folder, name=base)
                saved.append(name)
                stored.append((path, name, size, digest))
            if not worker.record_build(claim, stored):
                raise ClaimLost(f"{what}: overtaken before its files were recorded")
            recorded = True
    except BaseException:
        if not recorded:  # once recorded, the files are the version's: never remove them
            storage.delete_quietly(saved)
        raise
    return "built"


def _quietly(fn, claim: BuildClaim, *args, **kwargs) -> None:
    """Best effort while the database may be down; the retry's token covers a failure."""
    try:
        fn(claim, *args, **kwargs)
    except BUILD_TRANSIENT:
        log.warning("could not update dataset version %s while recovering", claim.version_id,
                    exc_info=True)  # fmt: skip
