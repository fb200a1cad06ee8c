"""How long a run may take: soft and hard time limits derived from the size of its inputs.

A run that loops (a bug, a pathological file) would otherwise hold its worker, and renew its
lease, for ever. Its task is published with Celery's time limits: at the soft limit the task
gets ``SoftTimeLimitExceeded`` and the run ends as failed with :func:`message`; should it not
stop, the pool process is killed at the hard limit, and its lease is no longer renewed past
it (:class:`ujiweb.processing.runner.Lease`).

The limits grow with the bytes read: ``UJIWEB_RUN_TIME_LIMIT_BASE_SECONDS`` plus
``UJIWEB_RUN_TIME_LIMIT_SECONDS_PER_MB`` per megabyte of input, and the hard limit
``UJIWEB_RUN_TIME_LIMIT_GRACE_SECONDS`` later. The defaults (5 min + 10 s/MB) are far above the
measured speed (a 46 MB, 10-minute task is read, computed and written in about a quarter of a
second), so only a run that is stuck reaches them, on a loaded machine or a slow object store
too.
"""

from __future__ import annotations

from dataclasses import dataclass

from django.conf import settings
from django.db.models import Sum

from ujiweb.processing.models import ProcessingRun
from ujiweb.studies.models import StoredFile

MB = 1_000_000


@dataclass(frozen=True)
class TimeLimits:
    input_bytes: int
    soft_s: float
    hard_s: float


def time_limits(input_bytes: int) -> TimeLimits:
    soft = (
        settings.UJIWEB_RUN_TIME_LIMIT_BASE_SECONDS
        + settings.UJIWEB_RUN_TIME_LIMIT_SECONDS_PER_MB * input_bytes / MB
    )
    return TimeLimits(input_bytes, soft, soft + settings.UJIWEB_RUN_TIME_LIMIT_GRACE_SECONDS)


def limits_of(run: ProcessingRun) -> TimeLimits:
    """The limits of ``run``, from the stored sizes of the files it reads."""
    ids = [item["file"] for item in run.inputs]
    total = StoredFile.objects.filter(public_id__in=ids).aggregate(n=Sum("size"))["n"] or 0
    return time_limits(int(total))


def message(limits: TimeLimits) -> str:
    return (
        f"Processing stopped after {limits.soft_s:.0f} s, the time limit for a run reading "
        f"{limits.input_bytes / MB:.1f} MB: a run of this size normally takes seconds, so it "
        "was stuck. Re-running will not help; the administrators have the details."
    )
