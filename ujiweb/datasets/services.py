"""Writing datasets: creating one, editing what it cites, freezing versions, withdrawing
deleted sessions, and queueing the build of a version's files (claimed and recorded by
``ujiweb.datasets.worker``).
"""

from __future__ import annotations

import dataclasses
from collections import Counter, defaultdict
from collections.abc import Sequence

from django.conf import settings
from django.db import models, transaction
from django.http import QueryDict
from django.utils import timezone

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.audit import services as audit
from ujiweb.audit.models import AuditAction
from ujiweb.cohort import filters, queries
from ujiweb.datasets import checks
from ujiweb.datasets.models import CITED, BuildStatus, Dataset, DatasetVersion, VersionPin
from ujiweb.datasets.tasks import build_version
from ujiweb.datasets.worker import drop_files, lease_expired_before
from ujiweb.labs.models import Lab
from ujiweb.problems import Problem, Refused


def create_dataset(*, user, lab: Lab, data: dict, via: str = "web") -> Dataset:
    """A dataset of ``lab`` (its managers) from ``data``: title, description, authors,
    licence, how_to_cite, funding, ethics, keywords, doi, query. Refused names each bad field."""
    policy.require(user, Action.PUBLISH, lab)
    problems: list[Problem] = []
    values = checks.cited_fields(data, problems)
    values["query"] = checks.clean_query(str(data.get("query") or ""), problems)
    if problems:
        raise Refused(problems)
    with transaction.atomic():
        dataset = Dataset.objects.create(lab=lab, created_by=user, **values)
        audit.record(
            actor=user,
            lab=lab,
            action=AuditAction.DATASET_CREATED,
            object_type="dataset",
            object_id=dataset.public_id,
            object_label=dataset.title,
            via=via,
            details={"query": dataset.query, "licence": dataset.licence},
        )
    return dataset


def update_dataset(*, user, dataset: Dataset, data: dict, via: str = "web") -> Dataset:
    """Change what ``dataset`` cites (its lab's managers): the fields of ``CITED`` given in
    ``data``; those left out keep their values, and the query cannot change. The dataset's
    page and the versions frozen from now on show the edit; a frozen version keeps what it
    was frozen with (``DatasetVersion.metadata``). Refused names each bad field."""
    policy.require(user, Action.PUBLISH, dataset)
    problems = [
        Problem(name, "", f"cannot be changed; the fields that can are {', '.join(CITED)}")
        for name in sorted(set(data) - set(CITED))
    ]
    before = dataclasses.asdict(dataset.cited)
    values = checks.cited_fields({**before, **data}, problems)
    if problems:
        raise Refused(problems)
    changed = [name for name in CITED if values[name] != before[name]]
    if changed:
        with transaction.atomic():
            Dataset.objects.filter(pk=dataset.pk).update(**{n: values[n] for n in changed})
            audit.record(
                actor=user,
                lab=dataset.lab,
                action=AuditAction.DATASET_EDITED,
                object_type="dataset",
                object_id=dataset.public_id,
                object_label=values["title"],
                via=via,
                details={"changed": changed, "before": {n: before[n] for n in changed}},
            )
    dataset.refresh_from_db()
    return dataset


def freeze(*, user, dataset: Dataset, via: str = "web") -> DatasetVersion:
    """The next version of ``dataset``: its query resolved now to exact trials and runs (those
    ``user`` reads), then its files queued for a worker."""
    policy.require(user, Action.PUBLISH, dataset)
    f = filters.parse(QueryDict(dataset.query))
    with transaction.atomic():
        # Numbers are given under the dataset's row lock: two freezes never share one, and
        # what it cites is read as it is now, never from a page's older copy.
        locked = Dataset.objects.select_for_update().get(pk=dataset.pk)
        results = list(
            queries.results_for(user, f)
            .select_related("run", "trial", "run__session__subject__lab")
            .order_by("pk")
        )
        if not results:
            raise Refused(
                [Problem("query", "", "the query matches no processed trial you may read")]
            )
        last = DatasetVersion.objects.filter(dataset=dataset).aggregate(n=models.Max("number"))
        version = DatasetVersion.objects.create(
            dataset=dataset,
            number=(last["n"] or 0) + 1,
            query=dataset.query,
            frozen_at=timezone.now(),
            frozen_by=user,
            code_version=", ".join(sorted({r.run.code_version for r in results})),
            # What the dataset cites now: its files and page keep it through later edits.
            metadata=dataclasses.asdict(locked.cited),
            build_status=BuildStatus.QUEUED,
            build_queued_at=timezone.now(),
        )
        VersionPin.objects.bulk_create(
            VersionPin(
                version=version,
                result=r,
                trial=r.trial,
                session=r.run.session,
                lab=r.run.session.subject.lab,
                trial_public_id=r.trial.public_id,
                run_public_id=r.run.public_id,
                session_public_id=r.run.session.public_id,
                lab_name=r.run.session.subject.lab.name,
            )
            for r in results
        )
        audit.record(
            actor=user,
            action=AuditAction.DATASET_FROZEN,
            **_about(version),
            via=via,
            details={"number": version.number, "trials": len(results), "query": version.query},
        )
        transaction.on_commit(lambda: enqueue_build(version.pk), robust=True)
    return version


def request_build(*, user, version: DatasetVersion) -> DatasetVersion:
    """Queue the build of ``version``'s files unless they are built or being built (the files
    are kept: a build is asked for once, then downloaded many times). A failed build is asked
    for again so. A queued build, or a running one whose worker stopped renewing its lease, is
    sent again (the message may have been lost with a broker or a worker; a second delivery
    finds nothing to claim)."""
    policy.require(user, Action.VIEW, version)
    now = timezone.now()
    with transaction.atomic():
        queued = DatasetVersion.objects.filter(
            pk=version.pk, build_status__in=[BuildStatus.NONE, BuildStatus.FAILED]
        ).update(**_queued(now))
        waiting = DatasetVersion.objects.filter(
            models.Q(build_status=BuildStatus.QUEUED)
            | models.Q(
                build_status=BuildStatus.RUNNING, build_heartbeat_at__lt=lease_expired_before(now)
            ),
            pk=version.pk,
        ).exists()
        if queued or waiting:
            transaction.on_commit(lambda: enqueue_build(version.pk), robust=True)
    return DatasetVersion.objects.get(pk=version.pk)


def _queued(now) -> dict:
    """The fields of a version whose build is queued at ``now``, nothing of a former attempt
    left (its progress, stage, error, publication and lost workers)."""
    return {
        "build_status": BuildStatus.QUEUED,
        "build_progress": 0.0,
        "build_stage": "",
        "build_error": "",
        "build_queued_at": now,
        "build_published_at": None,
        "build_lost_workers": 0,
    }


def enqueue_build(version_id: int, *, record: bool = True) -> None:
    """Send the build's task (after its row is committed). With ``record``,
    ``build_published_at`` says the broker has the message; a publish that fails leaves it
    empty, and the sweep (:mod:`ujiweb.datasets.sweep`) sends the task again."""
    build_version.apply_async(args=[version_id], queue=settings.UJIWEB_PROCESSING_QUEUE)
    if record:
        DatasetVersion.objects.filter(pk=version_id).update(build_published_at=timezone.now())


def withdraw_sessions(*, user, session_ids: Sequence[int], via: str) -> list[DatasetVersion]:
    """Take the deleted sessions out of every version that holds them: their pins keep only
    their ids and the date, the versions' files go now and are built again without them.
    Called in the deletion's transaction, before its rows go. The same few queries however
    many versions hold the sessions."""
    pins = VersionPin.objects.filter(session_id__in=session_ids, withdrawn_at__isnull=True)
    sessions: dict[int, set] = defaultdict(set)
    counts: Counter[int] = Counter()
    for version_id, session in pins.values_list("version_id", "session_public_id"):
        sessions[version_id].add(session)
        counts[version_id] += 1
    versions = list(
        DatasetVersion.objects.filter(pk__in=list(sessions))
        .select_related("dataset__lab")
        .order_by("pk")
    )
    if not versions:
        return []
    now = timezone.now()
    pins.update(withdrawn_at=now, result=None, trial=None, session=None)
    drop_files(*versions)
    DatasetVersion.objects.filter(pk__in=[v.pk for v in versions]).update(
        **_queued(now),
        build_token=None,
        built_at=None,
        generation=models.F("generation") + 1,
    )
    audit.record_all(
        [
            audit.event(
                actor=user,
                action=AuditAction.DATASET_WITHDRAWAL,
                **_about(version),
                via=via,
                details={
                    "sessions": sorted(str(s) for s in sessions[version.pk]),
                    "trials": counts[version.pk],
                    "withdrawn_at": now.isoformat(),
                },
            )
            for version in versions
        ]
    )
    for version in versions:
        transaction.on_commit(lambda pk=version.pk: enqueue_build(pk), robust=True)
    return versions


def downloaded(user, version: DatasetVersion, path: str, *, via: str) -> None:
    audit.record(
        actor=user,
        action=AuditAction.DATASET_DOWNLOADED,
        **_about(version),
        via=via,
        details={"file": path},
    )


def _about(version: DatasetVersion) -> dict:
    """The audit event's fields that name a dataset version (its dataset's lab keeps it)."""
    return {
        "lab": version.dataset.lab,
        "object_type": "dataset version",
        "object_id": version.public_id,
        "object_label": str(version),
    }
